"""``bayesian``: the closed-form Bayesian combination of tasks (paper Sec. III-B/C, math.md §4)."""

from __future__ import annotations

import numpy as np

from wbc._validation import as_positive
from wbc.errors import InvalidInputError, SolverError
from wbc.solvers import _kernels
from wbc.solvers._registry import Solver, check_no_limits, register_solver
from wbc.solvers._types import Problem, Solution

_FORMS = ("one_step", "recursive")
_COVARIANCES = {None: 0, "posterior": 1, "sampled": 2}


@register_solver
class BayesianSolver(Solver):
    """Condition the prior ``N(μ_q, Σ_q)`` over ``qdd`` on every task's ``N(μ_i, Σ_i)``.

    The mean does not depend on the order of the tasks; the priority of a task at an
    instant is carried by its covariance (a task demonstrated consistently dominates).

    Parameters
    ----------
    form : "one_step" | "recursive"
        ``one_step`` (default) conditions on all tasks at once: one Cholesky solve of size
        ``M = Σ m_i``. ``recursive`` conditions on the tasks in priority order, each with the
        posterior of the previous ones as prior (paper Eq. 7–9) and reports the per-task
        condition numbers of ``Σ_i + J_i Σ J_iᵀ`` in ``info["condition_numbers"]``.
    covariance : "posterior" | "sampled" | None
        ``posterior`` (default): ``(Σ_q⁻¹ + Σ J_iᵀ Σ_i⁻¹ J_i)⁻¹``. ``sampled``: the spread of
        the command when every task controller is sampled (posterior + ``K S Kᵀ``, math.md §4).
        None: no covariance. In the one-step form the covariance is computed on first
        access of ``Solution.cov``, so a loop that reads only ``qdd`` does not pay for it.
    max_condition : float, optional
        Stop adding tasks, in priority order, at the first whose condition number exceeds it
        (implies ``form="recursive"``); ``info["tasks_used"]`` names the tasks that were added.
    """

    name = "bayesian"

    def __init__(
        self,
        form: str = "one_step",
        covariance: str | None = "posterior",
        max_condition: float | None = None,
    ):
        if not isinstance(form, str) or form not in _FORMS:
            raise InvalidInputError("form", f"expected one of {list(_FORMS)}, got {form!r}")
        if (
            not (covariance is None or isinstance(covariance, str))
            or covariance not in _COVARIANCES
        ):
            raise InvalidInputError(
                "covariance", f"expected one of {list(_COVARIANCES)}, got {covariance!r}"
            )
        if max_condition is not None:
            max_condition = as_positive("max_condition", max_condition)
            if max_condition < 1.0:
                raise InvalidInputError("max_condition", f"must be >= 1, got {max_condition}")
        self.form = form
        self.covariance = covariance
        self.max_condition = max_condition
        self._mode = _COVARIANCES[covariance]
        self._recursive = form == "recursive" or max_condition is not None

    def solve(self, problem: Problem) -> Solution:
        p = problem
        if p.limits is not None:
            check_no_limits(self, p)
        if not self._recursive:
            status, qdd, L, JS = _kernels.bayes_one_step(p.mu_q, p.Sq, p.J, p.b, p.S)
            if status == _kernels.NON_FINITE:
                raise _non_finite(p, "one_step")
            if status:
                raise SolverError(
                    "bayesian: S + J Σ_q Jᵀ is not positive definite (the tasks and the prior "
                    "leave some task direction with no spread at all); make Σ_i or Σ_q "
                    "positive definite",
                    problem=p,
                    status="singular",
                    backend="one_step",
                )
            if self._mode:
                sampled = self._mode == 2

                def cov():
                    return _kernels.posterior_cov(p.Sq, JS, L, p.S, sampled)
            else:
                cov = None
            return Solution(qdd, cov, "optimal", {"form": "one_step"})
        status, n_used, qdd, cov, cond = _kernels.bayes_recursive(
            p.mu_q,
            p.Sq,
            p.J,
            p.b,
            p.S,
            p.offsets,
            float(self.max_condition or 0.0),
            self._mode == 2,
            True,
        )
        names = p.task_names
        if status == _kernels.NON_FINITE:
            raise _non_finite(p, "recursive")
        if status:
            raise SolverError(
                f"bayesian: Σ_i + J_i Σ J_iᵀ of task {names[n_used]!r} is not positive definite",
                problem=p,
                status="singular",
                backend="recursive",
            )
        info = {
            "form": "recursive",
            "condition_numbers": dict(zip(names, cond.tolist())),
            "tasks_used": names[:n_used],
            "tasks_skipped": names[n_used:],
        }
        return Solution(qdd, cov if self._mode else None, "optimal", info)


def _non_finite(problem: Problem, form: str) -> SolverError:
    return SolverError(
        "bayesian: the command is not finite (overflow: covariances or targets out of scale)",
        problem=problem,
        status="non-finite",
        backend=form,
    )


def bayesian_reference(problem: Problem) -> np.ndarray:
    """The information form ``Λ⁻¹ (Σ_q⁻¹ μ_q + Σ J_iᵀ Σ_i⁻¹ b_i)`` in plain numpy (tests)."""
    Sq_inv = np.linalg.inv(problem.prior.cov)
    S_inv = np.linalg.inv(problem.S) if problem.S.size else problem.S
    Lam = Sq_inv + problem.J.T @ S_inv @ problem.J
    return np.linalg.solve(Lam, Sq_inv @ problem.prior.mean + problem.J.T @ S_inv @ problem.b)
