"""``damped``: the λI-regularised "standard approach" (paper Sec. V-E, math.md §6)."""

from __future__ import annotations

from wbc._validation import as_positive
from wbc.errors import SolverError
from wbc.solvers import _kernels
from wbc.solvers._registry import Solver, check_no_limits, register_solver
from wbc.solvers._types import Problem, Solution


@register_solver
class DampedSolver(Solver):
    """Damped least squares on the task *means*: ``Σ_q = I``, ``Σ_i = λ I`` for every task.

    ``qdd = μ_q + (JᵀJ + λI)⁻¹ Jᵀ (b − J μ_q)`` with all tasks stacked; the learned
    covariances of the problem are ignored (that is the point of this baseline). One λ for the
    whole run; the paper tunes it by a sweep to minimise the final Cartesian error.

    Parameters
    ----------
    lam : float
        Damping λ > 0 [(task units / s²)² per (rad / s²)²]; default 1e-2. A real number:
        booleans and strings (``True``, ``"0.1"``) are refused, not converted.
    """

    name = "damped"

    def __init__(self, lam: float = 1e-2):
        self.lam = as_positive("lam", lam)

    def solve(self, problem: Problem) -> Solution:
        check_no_limits(self, problem)
        status, qdd = _kernels.damped_least_squares(problem.mu_q, problem.J, problem.b, self.lam)
        if status == _kernels.NON_FINITE:
            raise SolverError(
                "damped: the command is not finite (overflow)",
                problem=problem,
                status="non-finite",
            )
        if status:  # JᵀJ + λI with λ > 0 is positive definite unless λ is lost in rounding
            raise SolverError(
                "damped: JᵀJ + λI is not positive definite", problem=problem, status="singular"
            )
        return Solution(qdd, None, "optimal", {"lam": self.lam})
