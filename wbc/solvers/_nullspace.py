"""``nullspace``: the strict null-space hierarchy (Siciliano–Slotine; math.md §6)."""

from __future__ import annotations

import numpy as np

from wbc._validation import as_fraction
from wbc.errors import InvalidInputError, SolverError
from wbc.solvers._registry import Solver, check_no_limits, register_solver
from wbc.solvers._types import Problem, Solution

_WEIGHTINGS = ("prior", "identity")


@register_solver
class NullspaceSolver(Solver):
    """Each task exactly, each lower one only in the null space of those above it.

    Tasks are taken in the order of the problem (first = highest priority); the task
    covariances are ignored. Starting from the prior mean, task ``i`` adds the minimum-norm
    correction ``N_{i-1} J̄_i^{W#} (b_i − J_i qdd)`` with ``J̄_i = J_i N_{i-1}``, the weighted
    pseudo-inverse ``J^{W#} = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁺`` and ``N_i = N_{i-1} − J̄_i^{W#} J̄_i``.

    The weight is ``W⁻¹ = Σ_q``, the prior covariance: build the prior with ``Σ_q = I`` for
    the plain pseudo-inverse, ``Σ_q = M⁻¹`` for the dynamically consistent inverse (Gauss'
    principle). The pseudo-inverses are undamped, so near a singularity the command grows
    without bound: that is the behaviour this baseline exists to show; ``info`` reports
    the smallest singular value met at each level.

    Parameters
    ----------
    weighting : "prior" | "identity"
        ``prior`` (default) uses ``Σ_q`` of the problem's prior as ``W⁻¹``; ``identity``
        uses ``I`` whatever the prior covariance.
    rcond : float in (0, 1)
        Eigenvalues of ``J̄_i W⁻¹ J̄_iᵀ`` below ``rcond × trace(J_i W⁻¹ J_iᵀ)`` are treated as
        zero (rank used up by the levels above, or lost at a singularity). A value of 1 or
        more would drop every task, so it is refused.
    """

    name = "nullspace"

    def __init__(self, weighting: str = "prior", rcond: float = 1e-12):
        if not isinstance(weighting, str) or weighting not in _WEIGHTINGS:
            raise InvalidInputError(
                "weighting", f"expected one of {list(_WEIGHTINGS)}, got {weighting!r}"
            )
        self.weighting = weighting
        self.rcond = as_fraction("rcond", rcond)

    def solve(self, problem: Problem) -> Solution:
        check_no_limits(self, problem)
        n = problem.n
        Winv = problem.prior.cov if self.weighting == "prior" else np.eye(n)
        # overflow near a singularity is reported as a SolverError below, not a warning
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            qdd = problem.prior.mean.copy()
            N = np.eye(n)
            smin = {}
            for t, o0, o1 in zip(problem.tasks, problem.offsets[:-1], problem.offsets[1:]):
                J = problem.J[o0:o1]
                Jb = J @ N  # (m, n)
                A = Jb @ Winv @ Jb.T  # (m, m)
                try:
                    U, s, _ = np.linalg.svd(A, hermitian=True)
                except np.linalg.LinAlgError as exc:  # non-finite after an overflow
                    raise SolverError(
                        f"nullspace: no decomposition at task {t.name!r} ({exc})",
                        problem=problem,
                        status="non-finite",
                    ) from exc
                # Rank is judged against the task's own, unprojected scale: a direction that the
                # levels above have used up leaves only rounding noise in J̄ W⁻¹ J̄ᵀ.
                ref = max(float(np.trace(J @ Winv @ J.T)), 1e-300)
                keep = s > self.rcond * ref
                A_pinv = (U[:, keep] / s[keep]) @ U[:, keep].T
                Jpinv = Winv @ Jb.T @ A_pinv  # (n, m)
                qdd += N @ (Jpinv @ (problem.b[o0:o1] - J @ qdd))
                N = N - N @ Jpinv @ Jb
                smin[t.name] = float(np.sqrt(s[-1])) if s.size else 0.0
        if not np.all(np.isfinite(qdd)):
            raise SolverError(
                "nullspace: the command is not finite (overflow at a singularity)",
                problem=problem,
                status="non-finite",
            )
        return Solution(
            qdd, None, "optimal", {"min_singular_values": smin, "weighting": self.weighting}
        )
