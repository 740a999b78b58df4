"""The joints' position and velocity limits of the standing V-D as velocity dampers.

The one-step acceleration form (:func:`wbc.solvers.joint_limits`: ``q' = q + q̇ dt + ½ q̈ dt²``
within the limits) lets a joint run at full speed until one control step before its limit
and then asks for the whole stop in that step, ``q̈ ≈ −q̇ / dt`` (at dt = 4 ms, 250 × the
velocity): with the iCub's wrists limited to 0.4–0.6 N m, the left hand anchored on the
table and the torso still leaning, no torque does that once the left wrist reaches its
limits, and the QP is infeasible (docs/results.md, the standing V-D).

The damper form bounds the velocity reached after the step by the distance still left,
``q̇' ≤ (q_max − margin − q) / horizon`` (and symmetrically below, and ``|q̇'| ≤ q̇_max``): a
joint slows down exponentially as it nears its limit, with decelerations of order
``q̇ / horizon`` instead of ``q̇ / dt``. The bounds are consistent by construction: ``lo ≤ hi``
for every state (a state beyond a limit gets a bound that drives it back), so they never
make the problem infeasible by themselves.
"""

from __future__ import annotations

import numpy as np

from wbc._validation import as_positive
from wbc.errors import InvalidInputError
from wbc.solvers import Gaussian, Limits
from wbc.tasks import JointTask


def damper_velocity_bounds(q, qd, q_min, q_max, qd_max, *, horizon: float, margin: float):
    """``(v_lo, v_hi)`` (n,) [rad/s]: the velocity allowed after the step, ``v_lo ≤ v_hi``.

    ``v_hi = (q_max − margin − q) / horizon``, ``v_lo = (q_min + margin − q) / horizon``, both
    clipped to ``[−qd_max, qd_max]`` (a joint more than ``qd_max · horizon`` beyond a limit:
    both ``∓qd_max``, back inside at full speed). ``q, qd, q_min, q_max, qd_max`` (n,);
    ``horizon`` [s] > 0; ``margin`` [rad] ≥ 0, less than half of every joint's range.
    """
    q, q_min, q_max = (np.asarray(a, dtype=float) for a in (q, q_min, q_max))
    qd_max = np.asarray(qd_max, dtype=float)
    horizon = as_positive("horizon", horizon)
    if not margin >= 0.0 or np.any(2.0 * margin >= q_max - q_min):
        raise InvalidInputError(
            "margin", f"expected 0 <= margin < half of every joint's range [rad], got {margin}"
        )
    d_hi = (q_max - margin - q) / horizon
    d_lo = (q_min + margin - q) / horizon  # d_lo < d_hi always, so after clipping v_lo <= v_hi
    return np.clip(d_lo, -qd_max, qd_max), np.clip(d_hi, -qd_max, qd_max)


def damper_limits(nx: int, nu: int, *, horizon: float, margin: float, free=None):
    """A ``limits`` callable for :class:`~wbc.control.WholeBodyController`:
    ``(model, t, dt) -> Limits`` over ``x = (q̈, f)`` (nx,) bounding the actuated joints'
    ``q̈`` (entries ``nu .. nv``) so that ``q̇ + q̈ dt`` lies within
    :func:`damper_velocity_bounds` (the model's ``q_min``, ``q_max``, ``qd_max``); ``free``
    (na,) bool, optional: the actuated joints left unbounded."""

    def limits(model, t, dt) -> Limits:
        nv = int(model.nv)
        nq0 = nu + 1 if nu else 0
        q, qd = np.asarray(model.q)[nq0:], np.asarray(model.qd)[nu:]
        v_lo, v_hi = damper_velocity_bounds(
            q,
            qd,
            np.asarray(model.q_min)[nq0:],
            np.asarray(model.q_max)[nq0:],
            np.asarray(model.qd_max)[nu:],
            horizon=horizon,
            margin=margin,
        )
        lo, hi = np.full(nx, -np.inf), np.full(nx, np.inf)
        lo[nu:nv] = (v_lo - qd) / dt
        hi[nu:nv] = (v_hi - qd) / dt
        if free is not None:
            lo[nu:nv][free], hi[nu:nv][free] = -np.inf, np.inf
        return Limits(qdd_min=lo, qdd_max=hi)

    return limits


class LimitDamper(JointTask):
    """The velocity dampers as a task, for a solver without inequalities (``bayesian``).

    Every tick, a joint whose velocity ``q̇`` is beyond its damper bounds
    (:func:`damper_velocity_bounds`, ``v_lo ≤ q̇ ≤ v_hi``) gets the target
    ``q̈* = (v − q̇) / dt`` (``v`` the bound it passes: back onto it in one step) with the
    variance ``cov``; the others get ``q̈* = 0`` with the variance ``idle_cov`` (no say). A
    Gaussian term cannot be one-sided: what it cannot express is the inequality itself
    (between the bounds the joint is free, past one it is pulled back as hard as ``cov``
    says, never exactly), and a joint can overshoot a bound by one tick's acceleration.

    Parameters
    ----------
    name : str
    joints : sequence of str
        Actuated joints (names).
    q_min, q_max, qd_max : (k,) [rad], [rad/s]
        Their limits.
    dt : float
        Control step [s].
    horizon, margin : float
        [s], [rad]: see :func:`damper_velocity_bounds`.
    cov : float
        [rad²/s⁴] variance of a row past its bound.
    idle_cov : float
        [rad²/s⁴] variance of the other rows (default 1e8).
    """

    def __init__(
        self,
        name: str,
        joints,
        q_min,
        q_max,
        qd_max,
        *,
        dt: float,
        horizon: float,
        margin: float,
        cov: float,
        idle_cov: float = 1e8,
        active=None,
    ):
        super().__init__(name, list(joints), active=active)
        k = len(self.joints)
        self._lim = [np.asarray(a, dtype=float).reshape(-1) for a in (q_min, q_max, qd_max)]
        for key, a in zip(("q_min", "q_max", "qd_max"), self._lim, strict=True):
            if a.shape != (k,):
                raise InvalidInputError(key, f"expected ({k},) for {k} joints, got {a.shape}")
        self._dt = as_positive("dt", dt)
        self._horizon = as_positive("horizon", horizon)
        self._margin = float(margin)
        self._cov = as_positive("cov", cov)
        self._idle = as_positive("idle_cov", idle_cov)
        damper_velocity_bounds(self._lim[0], 0.0, *self._lim, horizon=horizon, margin=margin)
        self.n_binding = 0  # ticks with at least one row past its bound

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        v_lo, v_hi = damper_velocity_bounds(
            x, xd, *self._lim, horizon=self._horizon, margin=self._margin
        )
        mean = np.zeros(x.shape[0])
        var = np.full(x.shape[0], self._idle)
        hi, lo = xd > v_hi, xd < v_lo
        mean[hi] = (v_hi[hi] - xd[hi]) / self._dt
        mean[lo] = (v_lo[lo] - xd[lo]) / self._dt
        var[hi | lo] = self._cov
        self.n_binding += bool((hi | lo).any())
        return Gaussian(mean, np.diag(var), name=self.name)
