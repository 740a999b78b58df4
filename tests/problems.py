"""Seeded random problems for the solver tests."""

from __future__ import annotations

import numpy as np

from wbc.solvers import Gaussian, Problem, TaskTerm


def random_cov(rng: np.random.Generator, k: int, floor: float = 0.1) -> np.ndarray:
    """A random symmetric positive definite (k, k) matrix with eigenvalues >= floor."""
    A = rng.standard_normal((k, k))
    return A @ A.T / k + floor * np.eye(k)


def random_problem(
    rng: np.random.Generator,
    n: int | None = None,
    dims: list[int] | None = None,
    limits=None,
) -> Problem:
    """n in [2, 40] joints, one to five tasks of dimension 1..6 (unless given)."""
    n = int(rng.integers(2, 41)) if n is None else n
    if dims is None:
        dims = [int(rng.integers(1, 7)) for _ in range(int(rng.integers(1, 6)))]
    prior = Gaussian(rng.standard_normal(n), random_cov(rng, n))
    tasks = [
        TaskTerm(
            f"task{i}",
            rng.standard_normal((m, n)),
            rng.standard_normal(m),
            Gaussian(rng.standard_normal(m), random_cov(rng, m)),
        )
        for i, m in enumerate(dims)
    ]
    return Problem(prior, tasks, limits)


def with_covariances(problem: Problem, prior_cov, task_covs, limits=None) -> Problem:
    """The same problem with other covariances."""
    tasks = [
        TaskTerm(t.name, t.J, t.bias, Gaussian(t.target.mean, c))
        for t, c in zip(problem.tasks, task_covs)
    ]
    return Problem(Gaussian(problem.prior.mean, prior_cov), tasks, limits)
