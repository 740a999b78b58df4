"""Sampled commands: every controller's Gaussian is drawn from, then the solver combines.

``wbc.control.Controller`` applies the solver's *mean* command. The ProMP controller's
closed loop reproduces the demonstrated distribution only with its command noise,
``ε_u ~ N(0, Σ_u / dt)`` per step (math.md §3). :class:`SampledCommands` wraps any solver:
each tick it draws the prior's mean from ``N(μ_q, Σ_q)`` and each task's target mean from
``N(μ_i, Σ_i)`` (the covariances the controllers hand on, ``Σ_u / dt``), and solves the
problem with those means and the unchanged covariances. For ``bayesian`` the command is
then distributed as the posterior ``N(μ, (Σ_q⁻¹ + Σ Jᵀ Σ_i⁻¹ J)⁻¹)`` (linear in the means;
the cross terms sum to the posterior); for the other solvers it is their own linear map of
the same samples. Nothing in ``wbc`` changes.
"""

from __future__ import annotations

import numpy as np

from wbc.solvers import Gaussian, Problem, Solver, TaskTerm


def _draw(rng: np.random.Generator, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    lam, vec = np.linalg.eigh(0.5 * (cov + cov.T))
    return mean + vec @ (np.sqrt(np.clip(lam, 0.0, None)) * rng.standard_normal(mean.shape[0]))


class SampledCommands(Solver):
    """``base`` solving a problem whose target and prior means are sampled (seeded)."""

    name = "sampled"

    def __init__(self, base: Solver, seed=0):
        self.base = base
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.supports_limits = base.supports_limits

    def reseed(self, seed) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def solve(self, problem: Problem):
        rng = self.rng
        prior = Gaussian.trusted(_draw(rng, problem.mu_q, problem.Sq), problem.Sq)
        tasks = [
            TaskTerm(
                t.name,
                t.J,
                t.bias,
                Gaussian.trusted(_draw(rng, t.target.mean, t.target.cov), t.target.cov),
            )
            for t in problem.tasks
        ]
        return self.base.solve(Problem(prior, tasks, problem.limits))
