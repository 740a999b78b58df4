"""Hard equalities ``A x = b``: their independent part, a particular solution, a null space.

Shared by ``bayesian`` (which conditions on them exactly) and ``hqp`` (which hands the
independent rows to its backend). Rows may be redundant (four point contacts of one rigid
foot give 12 rows of rank 6): a QR of ``Aᵀ`` with column pivoting keeps the independent
directions, and the redundant rows are checked for consistency instead of being dropped
silently.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from wbc.errors import InfeasibleError
from wbc.solvers import _kernels
from wbc.solvers._types import Limits

#: A direction of ``Aᵀ`` whose pivot in the QR is below this fraction of the largest is taken
#: as a combination of the others (a redundant row).
RANK_RTOL = 1e-10

#: Largest residual of an equality row at the particular solution, relative to that row's own
#: scale ``‖A_i‖ ‖x_p‖ + |b_i|``, for the rows to count as consistent.
CONSISTENCY_TOL = 1e-9


class Equalities:
    """``A x = b`` (r, n) reduced: ``Q1`` (n, k) an orthonormal basis of the row space
    (``k`` the rank), ``Z`` (n, n − k) of the null space (computed on request), ``x_p`` (n,)
    the minimum-norm solution, and the equivalent independent rows ``Q1ᵀ x = Q1ᵀ x_p``."""

    __slots__ = ("A", "Q", "b", "rank", "x_p")

    def __init__(self, A: np.ndarray, b: np.ndarray, problem=None):
        self.A, self.b = A, b
        r, _n = A.shape
        Q, R, piv = scipy.linalg.qr(A.T, mode="full", pivoting=True, check_finite=False)
        d = np.abs(np.diag(R))
        k = int(np.count_nonzero(d > RANK_RTOL * d[0])) if d.size and d[0] > 0 else 0
        self.Q, self.rank = Q, k
        # A[piv[:k]] = R[:k, :k]ᵀ Q1ᵀ: the independent rows fix Q1ᵀ x = R11⁻ᵀ b[piv[:k]]
        y = (
            scipy.linalg.solve_triangular(R[:k, :k], b[piv[:k]], trans="T", check_finite=False)
            if k
            else np.zeros(0)
        )
        self.x_p = Q[:, :k] @ y
        worst = row_residual(A, b, self.x_p)
        if not worst <= CONSISTENCY_TOL:
            raise InfeasibleError(
                f"the equality limits A x = b are inconsistent: {r} rows of rank {k}, the "
                f"redundant ones miss by {worst:.3g} of their scale (tolerance "
                f"{CONSISTENCY_TOL:g})",
                problem=problem,
                status="infeasible",
            )

    @property
    def Q1(self) -> np.ndarray:
        return self.Q[:, : self.rank]

    @property
    def Z(self) -> np.ndarray:
        return self.Q[:, self.rank :]

    def independent_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q1ᵀ (k, n), Q1ᵀ x_p (k,))``: orthonormal rows equivalent to ``A x = b``."""
        Q1 = self.Q1
        return np.ascontiguousarray(Q1.T), Q1.T @ self.x_p


def row_residual(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> float:
    """Largest ``|A_i x − b_i| / (‖A_i‖ ‖x‖ + |b_i|)`` over the rows (inf for a violated row
    of zero scale, 0 when every row holds); the compiled row check of ``qp``."""
    if A.shape[0] == 0:
        return 0.0
    A = np.ascontiguousarray(A, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    x = np.ascontiguousarray(x, dtype=float)
    no_rows = np.zeros((0, A.shape[1]))
    return float(_kernels.limit_violation(_EMPTY, _EMPTY, no_rows, _EMPTY, A, b, x))


_EMPTY = np.zeros(0)


def has_inequalities(limits: Limits | None) -> bool:
    """Whether ``limits`` has a row ``G x <= h`` or a finite bound."""
    if limits is None:
        return False
    if limits.G is not None and limits.G.shape[0]:
        return True
    for bound in (limits.qdd_min, limits.qdd_max):
        if bound is not None and np.any(np.isfinite(bound)):
            return True
    return False
