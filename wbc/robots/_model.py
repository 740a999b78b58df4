"""The controller-side robot model: a thin, cached view of a Pinocchio model."""

from __future__ import annotations

import math

import numpy as np

from wbc._validation import as_vector
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.robots._pin import pin

#: Pinocchio's "no limit" is ``DBL_MAX``; anything at least this large is reported as inf.
_NO_LIMIT = 1e300

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_F8 = np.dtype(np.float64)


def _state(name: str, x, size: int) -> np.ndarray:
    """A validated copy of a state vector (size,): finite float64, else a typed error.

    A float64 ndarray of the right shape whose entries have a finite sum is accepted at once
    (≈ 0.5 µs; a NaN or ±inf entry makes the sum non-finite, and Python's float sum raises
    no floating-point warnings); everything else (lists, other dtypes, non-finite entries,
    huge entries whose sum overflows, wrong shapes) goes through
    :func:`wbc._validation.as_vector`, which converts or raises the same errors as before.
    """
    if type(x) is np.ndarray and x.dtype is _F8 and x.shape == (size,):
        if math.isfinite(sum(x.tolist())):
            return x.copy()
    return np.array(as_vector(name, x, size), dtype=np.float64)


def _limits(values: np.ndarray, sign: float) -> np.ndarray:
    """A copy of a Pinocchio limit vector with its "no limit" entries replaced by ``sign * inf``."""
    out = np.array(values, dtype=float, copy=True)
    out[np.abs(out) >= _NO_LIMIT] = sign * np.inf
    return out


class RobotModel:
    """Kinematics and rigid-body dynamics of a robot, evaluated once per control tick.

    Wraps a :class:`pinocchio.Model`. Call :meth:`update` with the measured state at the start
    of a tick; every query afterwards (frame positions, Jacobians, drifts, mass matrix,
    nonlinear effects, centre of mass) reads results computed by that one call, so a tick does
    not recompute kinematics however many tasks ask for them. Queries return fresh copies.

    All quantities are expressed in the world frame; translational Jacobians are those of the
    frame origin with the axes of the world (Pinocchio's ``LOCAL_WORLD_ALIGNED``).

    Units: lengths [m], angles [rad], joint velocities [rad/s] (revolute) or [m/s]
    (prismatic), torques [N m] or forces [N], masses [kg].

    Parameters
    ----------
    model
        The Pinocchio model. It is taken over (not copied): do not change it afterwards.
    name
        A label for messages and ``repr``.

    Notes
    -----
    Frames are looked up by name. Where several Pinocchio frames share a name (a joint frame
    and a body frame, say) the first one in ``model.frames`` is used, as in
    ``pinocchio.Model.getFrameId``.
    """

    def __init__(self, model: pin.Model, name: str = "robot"):
        if not isinstance(model, pin.Model):
            raise InvalidInputError(
                "model", f"expected a pinocchio.Model, got {type(model).__name__}"
            )
        self._model = model
        self._name = str(name)
        self._data = model.createData()  # kinematics: oMi, v, a (with qdd = 0), J, oMf
        self._dyn = model.createData()  # dynamics: M, h, centre of mass, rnea
        self._frame_ids: dict[str, int] = {}
        for i, frame in enumerate(model.frames):
            self._frame_ids.setdefault(frame.name, i)
        self._joint_names = tuple(model.names[1:])
        self._q_min = _limits(model.lowerPositionLimit, -1.0)  # (nq,)
        self._q_max = _limits(model.upperPositionLimit, +1.0)  # (nq,)
        self._qd_max = _limits(model.velocityLimit, +1.0)  # (nv,)
        self._tau_max = _limits(model.effortLimit, +1.0)  # (nv,)
        self._total_mass = float(pin.computeTotalMass(model))
        self._zero_v = np.zeros(model.nv)
        self._com_data = model.createData()  # centre of mass, computed on first query
        self._com_ready = False
        self._lower = np.tril(np.ones((model.nv, model.nv), dtype=bool), -1)
        # Pinocchio's Python ``crba`` fills the whole matrix in recent versions (3.x), only the
        # upper triangle in older ones: find out once, on a generic configuration.
        q_probe = self.random_configuration(np.random.default_rng(0))
        M_probe = np.asarray(pin.crba(model, self._dyn, q_probe), dtype=float)
        self._crba_full = bool(np.array_equal(M_probe, M_probe.T))
        self.update(pin.neutral(model), self._zero_v)

    # ------------------------------------------------------------------ description
    @property
    def name(self) -> str:
        """The robot's label."""
        return self._name

    @property
    def pin_model(self) -> pin.Model:
        """The underlying :class:`pinocchio.Model` (read it, do not change it)."""
        return self._model

    @property
    def pin_data(self) -> pin.Data:
        """The kinematics :class:`pinocchio.Data` filled by the last :meth:`update`."""
        return self._data

    @property
    def nq(self) -> int:
        """Size of the configuration vector ``q``."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Number of degrees of freedom: size of ``qd``, ``qdd`` and ``tau``."""
        return int(self._model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, in the order of ``q`` (universe excluded)."""
        return self._joint_names

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame that can be queried."""
        return tuple(self._frame_ids)

    @property
    def q_min(self) -> np.ndarray:
        """Lower position limits (nq,) [rad or m]; ``-inf`` where there is none."""
        return self._q_min.copy()

    @property
    def q_max(self) -> np.ndarray:
        """Upper position limits (nq,) [rad or m]; ``inf`` where there is none."""
        return self._q_max.copy()

    @property
    def qd_max(self) -> np.ndarray:
        """Velocity limits (nv,) [rad/s or m/s], symmetric; ``inf`` where there is none."""
        return self._qd_max.copy()

    @property
    def tau_max(self) -> np.ndarray:
        """Torque (force) limits (nv,) [N m or N], symmetric; ``inf`` where there is none."""
        return self._tau_max.copy()

    @property
    def total_mass(self) -> float:
        """Mass of every moving body [kg] (bodies fixed to the world are not counted)."""
        return self._total_mass

    @property
    def gravity(self) -> np.ndarray:
        """Gravitational acceleration in the world frame (3,) [m/s^2]."""
        return np.array(self._model.gravity.linear, dtype=float)

    def frame_id(self, frame: str) -> int:
        """The Pinocchio index of a frame; :class:`~wbc.errors.UnknownNameError` if unknown."""
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise UnknownNameError("frame", frame, list(self._frame_ids)) from None

    def neutral(self) -> np.ndarray:
        """The neutral configuration (nq,) (all joint angles zero for revolute chains)."""
        return np.array(pin.neutral(self._model), dtype=float)

    @property
    def is_floating(self) -> bool:
        """Whether the root is a free flyer (:class:`~wbc.robots.FloatingBaseModel`)."""
        return False

    def integrate(self, q, v) -> np.ndarray:
        """The configuration (nq,) reached from ``q`` (nq,) moving with the velocity ``v``
        (nv,) for one unit of time, on the configuration manifold (``pinocchio.integrate``;
        ``q + v`` for 1-DoF joints)."""
        q = as_vector("q", q, self.nq)
        v = as_vector("v", v, self.nv)
        return np.array(pin.integrate(self._model, q, v), dtype=float)

    def difference(self, q0, q1) -> np.ndarray:
        """The velocity (nv,) that :meth:`integrate` turns ``q0`` into ``q1`` with
        (``pinocchio.difference``; ``q1 - q0`` for 1-DoF joints)."""
        q0 = as_vector("q0", q0, self.nq)
        q1 = as_vector("q1", q1, self.nq)
        return np.array(pin.difference(self._model, q0, q1), dtype=float)

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration (nq,) drawn uniformly within the position limits.

        Joints without limits are drawn in [-pi, pi].
        """
        lo = np.where(np.isfinite(self._q_min), self._q_min, -np.pi)
        hi = np.where(np.isfinite(self._q_max), self._q_max, np.pi)
        return rng.uniform(lo, hi)

    # ------------------------------------------------------------------ the tick
    def update(self, q, qd) -> None:
        """Compute everything for the state ``(q, qd)``: the start of a control tick.

        Runs, once: forward kinematics with velocity and zero acceleration, the joint
        Jacobians, the frame placements, the joint-space mass matrix (CRBA) and the
        nonlinear effects. The centre of mass (position, Jacobian, drift) is computed for
        the same state on the first centre-of-mass query after the update (a tick without a
        centre-of-mass task does not pay for it).

        Parameters
        ----------
        q
            Configuration (nq,) [rad or m].
        qd
            Joint velocity (nv,) [rad/s or m/s]. Both are checked (finite, of the right
            sizes) and copied; the check of a float64 array is one sum (≈ 0.5 µs).

        Raises
        ------
        ShapeError, NonFiniteError
            ``q`` or ``qd`` has the wrong shape or is not finite.
        """
        m = self._model
        q = _state("q", q, m.nq)
        qd = _state("qd", qd, m.nv)
        d = self._data
        pin.forwardKinematics(m, d, q, qd, self._zero_v)
        pin.computeJointJacobians(m, d)
        pin.updateFramePlacements(m, d)

        dd = self._dyn
        # Pinocchio returns these by value (fresh arrays); were they views of ``dd``, only the
        # next update would overwrite them, and it replaces them anyway.
        M = np.asarray(pin.crba(m, dd, q), dtype=float)  # (nv, nv)
        if not self._crba_full:  # only the upper triangle is filled
            M = np.where(self._lower, M.T, M)
        self._M = M
        self._h = np.asarray(pin.nonLinearEffects(m, dd, q, qd), dtype=float)  # (nv,)
        self._q = q
        self._qd = qd
        self._com_ready = False

    def _update_com(self) -> None:
        """The centre-of-mass quantities at the state of the last :meth:`update`."""
        m, dc, q = self._model, self._com_data, self._q
        pin.centerOfMass(m, dc, q, self._qd, self._zero_v)
        self._com = np.array(dc.com[0], dtype=float)  # (3,)
        self._com_bias = np.array(dc.acom[0], dtype=float)  # (3,)
        self._com_jac = np.array(pin.jacobianCenterOfMass(m, dc, q), dtype=float)  # (3, nv)
        self._com_ready = True

    @property
    def q(self) -> np.ndarray:
        """Configuration (nq,) of the last :meth:`update`."""
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocity (nv,) of the last :meth:`update`."""
        return self._qd.copy()

    # ------------------------------------------------------------------ frames
    def frame_position(self, frame: str) -> np.ndarray:
        """Position of the frame's origin in the world (3,) [m]."""
        return np.array(self._data.oMf[self.frame_id(frame)].translation, dtype=float)

    def frame_rotation(self, frame: str) -> np.ndarray:
        """Orientation of the frame (3, 3): columns are its axes in world coordinates."""
        return np.array(self._data.oMf[self.frame_id(frame)].rotation, dtype=float)

    def frame_jacobian(self, frame: str) -> np.ndarray:
        """Translational Jacobian (3, nv) of the frame's origin, world axes.

        ``xd = J @ qd`` [m/s] is the world velocity of the origin.
        """
        J = pin.getFrameJacobian(self._model, self._data, self.frame_id(frame), _LWA)  # (6, nv)
        return J[:3]  # rows of a fresh array (Pinocchio returns J by value): no copy needed

    def frame_velocity(self, frame: str) -> np.ndarray:
        """World velocity of the frame's origin (3,) [m/s], ``J @ qd``."""
        v = pin.getFrameVelocity(self._model, self._data, self.frame_id(frame), _LWA)
        return np.array(v.linear, dtype=float)

    def frame_bias(self, frame: str) -> np.ndarray:
        """Acceleration drift of the frame's origin (3,) [m/s^2]: ``Jdot @ qd``.

        The classical (not spatial) acceleration of the origin in world axes when
        ``qdd = 0``, so that the origin's acceleration is ``xdd = J @ qdd + frame_bias``.
        """
        a = pin.getFrameClassicalAcceleration(self._model, self._data, self.frame_id(frame), _LWA)
        return np.array(a.linear, dtype=float)

    # ------------------------------------------------------------------ centre of mass
    def com(self) -> np.ndarray:
        """Centre of mass of the moving bodies in the world (3,) [m]."""
        if not self._com_ready:
            self._update_com()
        return self._com.copy()

    def com_jacobian(self) -> np.ndarray:
        """Jacobian of the centre of mass (3, nv) [m/rad]."""
        if not self._com_ready:
            self._update_com()
        return self._com_jac.copy()

    def com_bias(self) -> np.ndarray:
        """Acceleration drift of the centre of mass (3,) [m/s^2]: ``Jcom_dot @ qd``."""
        if not self._com_ready:
            self._update_com()
        return self._com_bias.copy()

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self) -> np.ndarray:
        """Joint-space inertia matrix M(q) (nv, nv) [kg m^2], full and symmetric."""
        return self._M.copy()

    def nonlinear_effects(self) -> np.ndarray:
        """h(q, qd) = C(q, qd) qd + g(q) (nv,) [N m]: Coriolis, centrifugal and gravity."""
        return self._h.copy()

    def inverse_dynamics(self, qdd) -> np.ndarray:
        """Torque (nv,) [N m] that produces the joint acceleration ``qdd`` (nv,) [rad/s^2].

        ``tau = M(q) qdd + h(q, qd)`` at the state of the last :meth:`update`, computed with
        the recursive Newton-Euler algorithm.
        """
        qdd = as_vector("qdd", qdd, self.nv)
        tau = pin.rnea(self._model, self._dyn, self._q, self._qd, qdd)
        return np.array(tau, dtype=float)

    def forward_dynamics(self, tau) -> np.ndarray:
        """Joint acceleration (nv,) [rad/s^2] that the torque ``tau`` (nv,) [N m] produces.

        ``qdd = M(q)^-1 (tau - h(q, qd))`` at the state of the last :meth:`update`.
        """
        tau = as_vector("tau", tau, self.nv)
        return np.linalg.solve(self._M, tau - self._h)

    def __repr__(self) -> str:
        return f"RobotModel({self._name!r}, nq={self.nq}, nv={self.nv})"
