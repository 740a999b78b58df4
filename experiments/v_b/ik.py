"""A small multi-frame inverse-kinematics expert for the planar two-arm robot.

``wbc.demonstrations.inverse_kinematics_path`` follows one frame; the two-arm experiments
need several frames at once (both hands, or the hip and both hands). This is the same damped
least-squares iteration on the stacked planar Jacobians of the frames, with a posture in
the null space, sample by sample, each sample starting from the previous solution. It uses
nothing of the solvers or of the ProMP controller, so it is an independent teacher.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from wbc.errors import SolverError

AXES = (0, 1)  # the planar robots move in the x-y plane


def frame_positions(model, q: np.ndarray, frames: Sequence[str]) -> np.ndarray:
    """Planar positions (len(frames), 2) [m] of ``frames`` at ``q``."""
    model.update(np.asarray(q, dtype=float), np.zeros(model.nv))
    return np.array([model.frame_position(f)[list(AXES)] for f in frames])


def solve_ik(
    model,
    targets: Mapping[str, np.ndarray],
    q0,
    *,
    posture=None,
    damping: float = 1e-2,
    posture_gain: float = 0.05,
    tol: float = 1e-6,
    max_iter: int = 200,
) -> np.ndarray:
    """Joint positions (nq,) [rad] that put every frame of ``targets`` on its (2,) [m] target."""
    frames = list(targets)
    x_des = np.concatenate([np.asarray(targets[f], dtype=float)[:2] for f in frames])
    q = np.asarray(q0, dtype=float).copy()
    post = q.copy() if posture is None else np.asarray(posture, dtype=float)
    zeros = np.zeros(model.nv)
    lam2 = damping**2
    m = x_des.shape[0]
    for it in range(max_iter):
        model.update(q, zeros)
        x = np.concatenate([model.frame_position(f)[list(AXES)] for f in frames])
        e = x_des - x
        if np.linalg.norm(e) < tol:
            return q
        J = np.vstack([model.frame_jacobian(f)[list(AXES)] for f in frames])  # (m, nv)
        JJt = J @ J.T
        dq = J.T @ np.linalg.solve(JJt + lam2 * np.eye(m), e)
        N = np.eye(model.nv) - np.linalg.pinv(J) @ J
        k = posture_gain if it < max_iter // 2 else 0.0  # then converge on the task alone
        q = q + dq + N @ (k * (post - q))
    raise SolverError(
        f"inverse kinematics: targets {np.round(x_des, 3).tolist()} m not reached "
        f"(error {np.linalg.norm(e):.3g} m after {max_iter} iterations)",
        status="unreachable",
    )


def ik_path(model, paths: Mapping[str, np.ndarray], q0, *, posture=None, **kw) -> np.ndarray:
    """Joint path (T, nq) [rad] that puts each frame on its path (T, 2) [m], sample by sample."""
    frames = list(paths)
    T = np.asarray(paths[frames[0]]).shape[0]
    out = np.empty((T, model.nq))
    q = np.asarray(q0, dtype=float)
    post = q.copy() if posture is None else posture
    for i in range(T):
        q = solve_ik(model, {f: paths[f][i] for f in frames}, q, posture=post, **kw)
        out[i] = q
    return out
