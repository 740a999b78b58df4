"""Orientation and pose (SE(3)) tasks of a frame.

The task acceleration of an orientation is the angular acceleration ``ω̇`` of the frame
(world axes): ``ω̇ = J_ω q̈ + J̇_ω q̇`` with ``J_ω`` the angular rows of the frame's
``LOCAL_WORLD_ALIGNED`` Jacobian, and a pose stacks the linear rows of the origin on top:
``[p̈; ω̇] = [J_v; J_ω] q̈ + [J̇_v q̇; J̇_ω q̇]`` (6 rows). The orientation error is the log map
of SO(3) (``pinocchio.log3``), the pose error optionally that of SE(3) (``pinocchio.log6``).

So that the tasks fit :class:`~wbc.tasks.Task` (``compute_target(t, x, xd)`` with vectors),
the "position" handed to the law is the rotation vector ``r = log3(R)`` (world), from which
the law recovers ``R = exp3(r)`` exactly; the "velocity" is ``J q̇ = [v; ω]``. Note that the
rotation rows of ``J`` map ``q̇`` to ``ω``, not to ``ṙ`` (they differ by the Jacobian of the
log map): the geometry is tested on ``ω`` (``tests/test_pose_tasks.py``).
"""

from __future__ import annotations

import numpy as np

from wbc._validation import as_matrix
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.robots._pin import pin
from wbc.solvers import Gaussian
from wbc.tasks._base import CovarianceSpec, Task, damping, gains

__all__ = [
    "OrientationAttractor",
    "OrientationTask",
    "PoseAttractor",
    "PoseTask",
    "orientation_error",
    "pose_error",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Tolerance on ``RᵀR = I`` and ``det R = 1`` for a target rotation.
ROTATION_TOL = 1e-6
POSE_ERRORS = ("decoupled", "se3")


def orientation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) [rad], world axes, that turns ``R`` into ``R_target``:
    ``log3(R_target Rᵀ)``, so that ``exp3(e) R = R_target``; its norm is the angle (≤ π)."""
    return np.asarray(pin.log3(R_target @ R.T), dtype=float)


def pose_error(T_target: np.ndarray, T: np.ndarray, kind: str = "decoupled") -> np.ndarray:
    """The error (6,) ``[linear; angular]`` [m, rad] from the pose ``T`` (4, 4) to
    ``T_target`` (4, 4), in world axes at the frame's origin.

    ``"decoupled"``: ``[p* − p; log3(R* Rᵀ)]`` (the origin heads straight for the target).
    ``"se3"``: the SE(3) log ``ξ = log6(T⁻¹ T*)`` (the screw motion taking ``T`` to ``T*``
    in the frame's own axes, ``T* = T exp6(ξ)``) rotated into world axes, ``[R ξ_v; R ξ_ω]``.
    """
    if kind == "decoupled":
        return np.concatenate(
            (T_target[:3, 3] - T[:3, 3], orientation_error(T_target[:3, :3], T[:3, :3]))
        )
    if kind == "se3":
        xi = pin.log6(pin.SE3(T).actInv(pin.SE3(T_target)))
        R = T[:3, :3]
        return np.concatenate((R @ xi.linear, R @ xi.angular))
    raise UnknownNameError("error", str(kind), list(POSE_ERRORS))


def _rotation(param: str, value) -> np.ndarray:
    """A rotation matrix (3, 3): orthonormal and right-handed within :data:`ROTATION_TOL`."""
    R = as_matrix(param, value, 3, 3)
    if (
        np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOL
        or abs(np.linalg.det(R) - 1.0) > ROTATION_TOL
    ):
        raise InvalidInputError(param, f"expected a rotation matrix (RᵀR = I, det R = 1), got {R}")
    return R.copy()


def _pose(param: str, value) -> np.ndarray:
    """A homogeneous transform (4, 4) from a ``pinocchio.SE3``, a (4, 4) matrix or a pair
    ``(position (3,), rotation (3, 3))``."""
    if isinstance(value, pin.SE3):
        value = value.homogeneous
    elif isinstance(value, tuple | list) and len(value) == 2:
        p = np.asarray(value[0], dtype=float)
        T = np.eye(4)
        T[:3, :3] = _rotation(param, value[1])
        T[:3, 3] = as_matrix(param, p.reshape(1, -1), 1, 3)[0]
        return T
    T = as_matrix(param, value, 4, 4)
    if np.abs(T[3] - [0.0, 0.0, 0.0, 1.0]).max() > 0.0:
        raise InvalidInputError(param, f"expected a homogeneous transform (last row 0 0 0 1): {T}")
    out = T.copy()
    out[:3, :3] = _rotation(param, T[:3, :3])
    return out


class _TargetSpec:
    """A fixed target, or a callable ``t -> target`` validated at every call."""

    __slots__ = ("_fixed", "_fn", "_label", "_parse")

    def __init__(self, param: str, value, parse, label: str):
        self._parse, self._label = parse, label
        self._fn = value if callable(value) and not isinstance(value, pin.SE3) else None
        self._fixed = None if self._fn is not None else parse(param, value)

    def __call__(self, t: float) -> np.ndarray:
        if self._fixed is not None:
            return self._fixed
        return self._parse(f"{self._label}({t:.6g})", self._fn(t))


class _FrameGeometry(Task):
    """The frame, its 6-D Jacobian and drift in world axes (rows chosen by subclasses)."""

    _rows: slice

    def __init__(self, name: str, frame: str, *, active=None):
        super().__init__(name, active=active)
        if not isinstance(frame, str) or not frame:
            raise InvalidInputError("frame", f"expected a frame name, got {frame!r}")
        self.frame = frame
        self._fid = None

    @property
    def dim(self) -> int:
        return self._rows.stop - self._rows.start

    def _bind(self, model) -> None:
        self._fid = model.frame_id(self.frame)  # UnknownNameError naming the known frames

    def _frame_id(self, model) -> int:
        if self._model is not model:
            self.bind(model)
        return self._fid

    def placement(self, model) -> np.ndarray:
        """The frame's pose (4, 4) in the world (of the last ``model.update``)."""
        return np.array(model.pin_data.oMf[self._frame_id(model)].homogeneous, dtype=float)

    def compute_jacobian(self, model) -> np.ndarray:
        """``[J_v; J_ω]`` rows (m, n): origin velocity and angular velocity, world axes."""
        J = pin.getFrameJacobian(model.pin_model, model.pin_data, self._frame_id(model), _LWA)
        return np.array(J[self._rows], dtype=float)

    def compute_bias(self, model) -> np.ndarray:
        """``[J̇_v q̇; J̇_ω q̇]`` rows (m,): the origin's classical acceleration and the angular
        acceleration at ``q̈ = 0`` [m/s², rad/s²]."""
        a = pin.getFrameClassicalAcceleration(
            model.pin_model, model.pin_data, self._frame_id(model), _LWA
        )
        return np.array(a.vector[self._rows], dtype=float)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, frame={self.frame!r})"


class OrientationTask(_FrameGeometry):
    """A task on a frame's orientation: ``J`` (3, n) the angular rows (``ω = J q̇``, world
    axes), ``bias`` (3,) ``= J̇ q̇`` [rad/s²]; ``compute_position`` the rotation vector
    ``log3(R)`` (3,) [rad] that carries ``R`` to the law (module docstring).

    Subclass it and implement ``compute_target(t, r, ω)``; ``exp3(r)`` is the rotation.
    """

    _rows = slice(3, 6)

    def compute_position(self, model) -> np.ndarray:
        R = model.pin_data.oMf[self._frame_id(model)].rotation
        return np.asarray(pin.log3(R), dtype=float)


class PoseTask(_FrameGeometry):
    """A task on a frame's pose: ``J`` (6, n) ``[J_v; J_ω]`` (the origin's velocity and the
    angular velocity, world axes), ``bias`` (6,); ``compute_position`` ``[p; log3(R)]`` (6,)
    [m, rad] (module docstring).

    Subclass it and implement ``compute_target(t, [p; r], [v; ω])``.
    """

    _rows = slice(0, 6)

    def compute_position(self, model) -> np.ndarray:
        oMf = model.pin_data.oMf[self._frame_id(model)]
        return np.concatenate((oMf.translation, pin.log3(oMf.rotation)))


class OrientationAttractor(OrientationTask):
    """A PD attractor of a frame's orientation: ``ω̇* = kp log3(R* Rᵀ) − kd ω``,
    ``ω̇ ~ N(ω̇*, cov)``.

    Parameters
    ----------
    name : str
    frame : str
        A frame of the robot model.
    target : (3, 3) or callable ``t -> (3, 3)``
        The target rotation ``R*`` (columns: the frame's axes in world coordinates); a
        callable's output is checked each tick.
    kp : float or (3,)
        Stiffness [1/s²], ≥ 0.
    kd : float or (3,), optional
        Damping [1/s], ≥ 0; default ``2 sqrt(kp)``.
    cov : float, (3,), (3, 3) or callable
        Covariance of the target [rad²/s⁴] (small: important).
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(self, name: str, frame: str, target, kp, kd=None, cov=1e-3, *, active=None):
        super().__init__(name, frame, active=active)
        self._target = _TargetSpec("target", target, _rotation, f"{name}.target")
        self.kp = gains("kp", kp, 3)
        self.kd = damping(self.kp, kd, "kd", 3)
        self._cov = CovarianceSpec("cov", cov, label=f"{name}.cov")
        self._cov.bind(3)

    def target(self, t: float) -> np.ndarray:
        """The target rotation (3, 3) at time ``t`` [s]."""
        return self._target(t)

    def cov(self, t: float) -> np.ndarray:
        """The target covariance (3, 3) at time ``t`` [s]."""
        return self._cov(t)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        e = orientation_error(self._target(t), pin.exp3(x))
        return Gaussian(self.kp * e - self.kd * xd, self._cov(t), name=f"{self.name}.target")


class PoseAttractor(PoseTask):
    """A PD attractor of a frame's pose: ``[p̈*; ω̇*] = kp e(T*, T) − kd [v; ω]``,
    ``[p̈; ω̇] ~ N(·, cov)``, with the error ``e`` of :func:`pose_error`.

    Parameters
    ----------
    name : str
    frame : str
    target : pinocchio.SE3, (4, 4), (position (3,), rotation (3, 3)) or a callable ``t ->`` one
        of those: the target pose ``T*`` in the world.
    kp : float or (6,)
        Stiffness [1/s²] (per row: 3 linear, 3 angular), ≥ 0.
    kd : float or (6,), optional
        Damping [1/s]; default ``2 sqrt(kp)``.
    cov : float, (6,), (6, 6) or callable
        Covariance [m²/s⁴ | rad²/s⁴].
    error : {"decoupled", "se3"}
        ``"decoupled"`` (default): position and orientation errors separately, the origin
        moves on a straight line; ``"se3"``: the log of SE(3), the frame moves on a screw.
    active : keyword-only.
    """

    def __init__(
        self,
        name: str,
        frame: str,
        target,
        kp,
        kd=None,
        cov=1e-3,
        *,
        error: str = "decoupled",
        active=None,
    ):
        super().__init__(name, frame, active=active)
        if error not in POSE_ERRORS:
            raise UnknownNameError("error", str(error), list(POSE_ERRORS))
        self.error = error
        self._target = _TargetSpec("target", target, _pose, f"{name}.target")
        self.kp = gains("kp", kp, 6)
        self.kd = damping(self.kp, kd, "kd", 6)
        self._cov = CovarianceSpec("cov", cov, label=f"{name}.cov")
        self._cov.bind(6)

    def target(self, t: float) -> np.ndarray:
        """The target pose (4, 4) at time ``t`` [s]."""
        return self._target(t)

    def cov(self, t: float) -> np.ndarray:
        """The target covariance (6, 6) at time ``t`` [s]."""
        return self._cov(t)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        T = np.eye(4)
        T[:3, :3] = pin.exp3(x[3:])
        T[:3, 3] = x[:3]
        e = pose_error(self._target(t), T, self.error)
        return Gaussian(self.kp * e - self.kd * xd, self._cov(t), name=f"{self.name}.target")
