"""The optimal-control teacher of Sec. V-A: minimum-effort joint trajectories through
task-space via-points.

The paper generated its demonstrations "in joint space with optimal control" without
saying which cost. Here the cost is the kinematic effort, the summed squared joint
acceleration, on a uniform time grid ``t_k = k h``, ``k = 0 … K``:

    min over q_1 … q_K   Σ_k ‖(q_{k+1} − 2 q_k + q_{k−1}) / h²‖² h
    subject to            ee(q_{k_j}) = p_j    for every via-point j (x, y of frame ``ee``),

with ``q_0`` given and the arm at rest at both ends (ghost points ``q_{−1} = q_1``,
``q_{K+1} = q_{K−1}``). The cost is quadratic in the trajectory and the constraints are
linearised about the current iterate (sequential least squares: each iteration solves
one equality-constrained least-squares problem, a KKT system), until the via-point
residual is below ``tol``. Only the robot's forward kinematics and Jacobian (Pinocchio)
are used; nothing of the solvers, tasks or ProMP controller.

Variability: each demonstration draws its start configuration and its via-points from
Gaussians (seeded). A via-point with a small standard deviation is a point through which
every demonstration passes (low variability there); elsewhere the spread is what the
minimum-effort motion between the noisy via-points makes of it.
"""

from __future__ import annotations

import numpy as np

from wbc.errors import InvalidInputError, SolverError

__all__ = ["demonstrations", "min_effort_trajectory"]


def _second_difference(K: int, n: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``a = D z + E q0``: accelerations (K+1 samples × n) of ``z = [q_1; …; q_K]``."""
    # one joint: rows k = 0..K, columns q_0..q_K
    A = np.zeros((K + 1, K + 1))
    for k in range(K + 1):
        lo = 1 if k == 0 else k - 1  # ghost q_{-1} = q_1
        hi = K - 1 if k == K else k + 1  # ghost q_{K+1} = q_{K-1}
        A[k, lo] += 1.0
        A[k, k] -= 2.0
        A[k, hi] += 1.0
    A /= h * h
    I = np.eye(n)
    return np.kron(A[:, 1:], I), np.kron(A[:, :1], I)  # (n(K+1), nK), (n(K+1), n)


def min_effort_trajectory(
    model,
    q0,
    via_times,
    via_points,
    *,
    duration: float = 1.0,
    n_steps: int = 100,
    frame: str = "ee",
    axes=(0, 1),
    tol: float = 1e-9,
    max_iter: int = 50,
) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-squared-acceleration joint trajectory from ``q0`` through the via-points.

    Parameters
    ----------
    model : wbc.robots.RobotModel
    q0 : (n,) [rad] start configuration (at rest).
    via_times : (J,) [s] in ``(0, duration]``, rounded to the grid.
    via_points : (J, len(axes)) [m] positions of ``frame`` (world axes ``axes``).
    duration : [s]; n_steps : K, grid intervals.

    Returns
    -------
    times (K+1,) [s], q (K+1, n) [rad].

    Raises
    ------
    InvalidInputError for via-times off ``(0, duration]``; SolverError if the iteration does
    not meet the via-points within ``tol`` [m].
    """
    n = model.nv
    K = int(n_steps)
    h = float(duration) / K
    q0 = np.asarray(q0, dtype=float)
    vt = np.atleast_1d(np.asarray(via_times, dtype=float))
    P = np.asarray(via_points, dtype=float).reshape(vt.shape[0], len(axes))
    idx = np.rint(vt / h).astype(int)
    if np.any(idx < 1) or np.any(idx > K):
        raise InvalidInputError("via_times", f"expected times in (0, {duration}] s, got {vt}")
    D, E = _second_difference(K, n, h)
    H = D.T @ D  # (nK, nK) Hessian of the cost (× h, a constant factor, dropped)
    g0 = D.T @ (E @ q0)
    z = np.tile(q0, K)  # start: at rest at q0
    zeros = np.zeros(n)
    m = P.size
    for _ in range(max_iter):
        C = np.zeros((m, n * K))
        r = np.zeros(m)
        for j, (k, p) in enumerate(zip(idx, P)):
            q = z[(k - 1) * n : k * n]
            model.update(q, zeros)
            rows = slice(j * len(axes), (j + 1) * len(axes))
            C[rows, (k - 1) * n : k * n] = model.frame_jacobian(frame)[list(axes)]
            r[rows] = p - model.frame_position(frame)[list(axes)]
        if np.max(np.abs(r)) < tol:
            return np.linspace(0.0, duration, K + 1), np.vstack([q0, z.reshape(K, n)])
        # min ½ zᵀ H z + g0ᵀ z  s.t.  C (z_new − z) = r   (KKT)
        kkt = np.block([[H, C.T], [C, np.zeros((m, m))]])
        rhs = np.concatenate([-g0, r + C @ z])
        z = np.linalg.solve(kkt, rhs)[: n * K]
    raise SolverError(
        f"minimum-effort teacher: via-points missed by {np.max(np.abs(r)):.3g} m after "
        f"{max_iter} iterations",
        status="not converged",
    )


def demonstrations(
    model,
    q_start,
    via_times,
    via_means,
    via_stds,
    *,
    n_demos: int,
    q_start_std: float,
    duration: float,
    n_steps: int,
    seed: int,
    frame: str = "ee",
) -> list[dict]:
    """``n_demos`` noisy minimum-effort demonstrations (seeded).

    Demonstration ``i`` starts at ``q_start + N(0, q_start_std² I)`` and passes through
    ``via_means[j] + N(0, via_stds[j]² I)`` at ``via_times[j]``. Returns dicts with
    ``times`` (K+1,), ``q`` (K+1, n), ``x`` (K+1, 2) (the frame's x, y) and the drawn
    ``via`` (J, 2).
    """
    rng = np.random.default_rng(seed)
    means = np.asarray(via_means, dtype=float)
    stds = np.asarray(via_stds, dtype=float)
    out = []
    for _ in range(int(n_demos)):
        q0 = np.asarray(q_start, dtype=float) + q_start_std * rng.standard_normal(model.nv)
        via = means + stds[:, None] * rng.standard_normal(means.shape)
        t, q = min_effort_trajectory(
            model, q0, via_times, via, duration=duration, n_steps=n_steps, frame=frame
        )
        x = np.empty((q.shape[0], 2))
        zeros = np.zeros(model.nv)
        for k, qk in enumerate(q):
            model.update(qk, zeros)
            x[k] = model.frame_position(frame)[:2]
        out.append({"times": t, "q": q, "x": x, "via": via})
    return out
