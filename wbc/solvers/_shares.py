"""How the weight of a problem is shared between its tasks and its prior (math.md §4.1)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from wbc.errors import NotPSDError
from wbc.solvers._types import Problem

__all__ = ["weight_shares"]


def weight_shares(problem: Problem) -> dict[str, float]:
    """The share of each task (and of the prior) in the combined command, at one instant.

    With ``Λ = Σ_q⁻¹ + Σ_j J_jᵀ Σ_j⁻¹ J_j`` the information of the combination, task ``i``
    claims ``s_i = tr(Λ⁻¹ J_iᵀ Σ_i⁻¹ J_i) / n`` and the prior ``s_0 = tr(Λ⁻¹ Σ_q⁻¹) / n``:
    how many of the ``n`` joint-acceleration directions each term sets (the trace of its
    share of the hat matrix), so that the shares sum to 1. A task of dimension ``m`` claims
    at most ``m / n``. Returns ``{task name: s_i, ..., "prior": s_0}``.

    Raises NotPSDError when a covariance is not positive definite (they are inverted).
    """
    p = problem
    n = p.n

    def chol(name, cov):
        try:
            return scipy.linalg.cho_factor(cov, lower=True)
        except np.linalg.LinAlgError:
            raise NotPSDError(name, "must be positive definite for weight_shares") from None

    # Whitened rows: Λ = AᵀA with A = [L_q⁻¹; L_i⁻¹ J_i ...].
    Lq = chol("problem.prior.cov", p.Sq)[0]
    blocks = [("prior", scipy.linalg.solve_triangular(Lq, np.eye(n), lower=True))]
    for i, task in enumerate(p.tasks):
        o0, o1 = p.offsets[i], p.offsets[i + 1]
        Li = chol(f"problem.tasks[{i}].target.cov", p.S[o0:o1, o0:o1])[0]
        blocks.append((task.name, scipy.linalg.solve_triangular(Li, p.J[o0:o1], lower=True)))
    A = np.vstack([b for _, b in blocks])
    # Λ⁻¹ through the QR of A (accurate when one term dominates by many orders).
    R = np.linalg.qr(A, mode="r")
    Rinv_T = scipy.linalg.solve_triangular(R, np.eye(n), trans="T")  # R⁻ᵀ
    out = {}
    for name, B in blocks:
        X = B @ Rinv_T.T  # B R⁻¹: tr(Λ⁻¹ BᵀB) = ‖B R⁻¹‖²_F
        out[name] = float(np.sum(X * X)) / n
    prior = out.pop("prior")
    out["prior"] = prior
    return out
