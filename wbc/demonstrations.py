"""Demonstrations for simulated robots, by an expert that is not the controller under test.

The paper taught its robots kinesthetically. Here the "teacher" draws a smooth task-space
path through via-points (a clamped cubic spline: zero velocity at both ends), and turns it
into a joint trajectory by closed-loop inverse kinematics (damped least squares on the
Pinocchio model, with a posture in the null space). Nothing of the solvers or of the ProMP
controller is used, so a primitive learned from these demonstrations is tested against an
independent teacher. Variability comes from the via-points the caller samples (seeded).

    from wbc.demonstrations import smooth_path, inverse_kinematics_path

    t = np.linspace(0.0, 2.0, 201)                          # [s]
    x, xd, xdd = smooth_path([0.0, 1.0, 2.0], waypoints, t)  # (201, 3) [m], [m/s], [m/s²]
    q = inverse_kinematics_path(robot.model, "panda_hand_tcp", x, robot.q_home)  # (201, 7)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from wbc._validation import as_matrix, as_positive, as_vector
from wbc.errors import InvalidInputError, SolverError

__all__ = ["Demonstration", "inverse_kinematics_path", "smooth_path"]


@dataclass
class Demonstration:
    """One demonstration: times (T,) [s], joint positions (T, n) [rad], the task-space path
    of the demonstrated frame (T, 3) [m], and what it was demonstrated for (``context``)."""

    times: np.ndarray
    q: np.ndarray
    x: np.ndarray
    context: dict = field(default_factory=dict)

    def joint_demo(self) -> tuple[np.ndarray, np.ndarray]:
        """``(times, q)``, the form :meth:`wbc.promp.ProMP.fit` takes."""
        return self.times, self.q

    def task_demo(self, axes=(0, 1, 2)) -> tuple[np.ndarray, np.ndarray]:
        """``(times, x[:, axes])``, the form :meth:`wbc.promp.ProMP.fit` takes."""
        return self.times, self.x[:, list(axes)]


def smooth_path(knot_times, waypoints, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A C² path through ``waypoints`` at ``knot_times``, at rest at both ends.

    Parameters
    ----------
    knot_times : (K,) strictly increasing [s], K >= 2.
    waypoints : (K, d) positions at those times.
    t : (T,) times [s] within ``[knot_times[0], knot_times[-1]]``.

    Returns positions (T, d), velocities (T, d) and accelerations (T, d).
    """
    kt = as_vector("knot_times", knot_times)
    if kt.shape[0] < 2 or np.any(np.diff(kt) <= 0):
        raise InvalidInputError("knot_times", "expected at least 2 strictly increasing times")
    wp = as_matrix("waypoints", waypoints, rows=kt.shape[0])
    t = as_vector("t", t)
    if t.min() < kt[0] - 1e-12 or t.max() > kt[-1] + 1e-12:
        raise InvalidInputError("t", f"times must lie in [{kt[0]}, {kt[-1]}] s")
    spline = CubicSpline(kt, wp, bc_type="clamped", axis=0)
    return spline(t), spline(t, 1), spline(t, 2)


def inverse_kinematics_path(
    model,
    frame: str,
    positions,
    q0,
    *,
    posture=None,
    damping: float = 1e-3,
    posture_gain: float = 0.1,
    tol: float = 1e-5,
    max_iter: int = 100,
) -> np.ndarray:
    """Joint positions that put ``frame`` on ``positions``, sample by sample.

    Each sample starts from the previous solution and iterates
    ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e + (I − J⁺ J) k (q_posture − q)`` until ``|e| < tol`` [m].

    Parameters
    ----------
    model : wbc.robots.RobotModel
    frame : the frame whose origin follows the path.
    positions : (T, 3) [m] the path (world coordinates).
    q0 : (nq,) [rad] where to start (need not be on the path: the first sample converges).
    posture : (nq,) [rad] null-space posture (default ``q0``).
    damping : λ [m]; posture_gain : k per iteration; tol : [m]; max_iter : per sample.

    Raises
    ------
    SolverError
        A sample is not reached within ``tol``, or a joint leaves its limits: the path is
        not one this robot can demonstrate.
    """
    X = as_matrix("positions", positions, cols=3)
    q = as_vector("q0", q0, model.nq).copy()
    post = q.copy() if posture is None else as_vector("posture", posture, model.nq)
    lam2 = as_positive("damping", damping) ** 2
    k = as_positive("posture_gain", posture_gain, allow_zero=True)
    tol = as_positive("tol", tol)
    zeros = np.zeros(model.nv)
    out = np.empty((X.shape[0], model.nq))
    for i, x_des in enumerate(X):
        for _ in range(max_iter):
            model.update(q, zeros)
            e = x_des - model.frame_position(frame)
            if np.linalg.norm(e) < tol:
                break
            J = model.frame_jacobian(frame)  # (3, nv)
            JJt = J @ J.T
            dq = J.T @ np.linalg.solve(JJt + lam2 * np.eye(3), e)
            Jpinv = J.T @ np.linalg.pinv(JJt)
            dq += (np.eye(model.nv) - Jpinv @ J) @ (k * (post - q))
            q = q + dq
        else:
            raise SolverError(
                f"inverse kinematics: sample {i} at {np.round(x_des, 4).tolist()} m not reached "
                f"(error {np.linalg.norm(e):.3g} m after {max_iter} iterations)",
                status="unreachable",
            )
        bad = np.flatnonzero((q < model.q_min) | (q > model.q_max))
        if bad.size:
            names = [model.joint_names[j] for j in bad]
            raise SolverError(
                f"inverse kinematics: sample {i} needs joints {names} outside their limits",
                status="joint limits",
            )
        out[i] = q
    return out
