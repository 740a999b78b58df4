"""Base classes of the task layer: :class:`Task` (a TaskTerm per tick), :class:`Prior`.

A task is split the way mink splits its tasks: small methods that each compute one quantity
(``compute_position``, ``compute_jacobian``, ``compute_bias``: the geometry, testable by
finite differences; ``compute_target``: the control law on the task state), and a base class
that turns them into the :class:`wbc.solvers.TaskTerm` of one tick.

The helpers here parse the user-facing forms of gains, targets, covariances and activity
windows once, at construction or at :meth:`Task.bind`; what a tick produces (the target
Gaussian, the term) goes through the checked constructors of :mod:`wbc.solvers`, which are
cheap enough for the loop (one compiled pass over the arrays).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from wbc._validation import as_array, as_covariance, as_matrix, as_positive, as_vector
from wbc.errors import (
    InvalidInputError,
    NonFiniteError,
    NotPSDError,
    ShapeError,
    UnknownNameError,
)
from wbc.solvers import Gaussian, TaskTerm

__all__ = ["Prior", "Task"]

# ---------------------------------------------------------------------------------- parsing


def check_name(name: Any) -> str:
    if not isinstance(name, str) or not name:
        raise InvalidInputError("name", f"expected a non-empty string, got {name!r}")
    return name


def active_window(param: str, active) -> Callable[[float], bool] | None:
    """``None`` (always active), a window ``(t_on, t_off)`` [s] (active for
    ``t_on <= t < t_off``; ``t_off`` may be ``inf``) or a callable ``t -> bool``."""
    if active is None:
        return None
    if callable(active):
        return lambda t: bool(active(t))
    try:
        lo, hi = (float(v) for v in active)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            param, f"expected None, a window (t_on, t_off) [s] or a callable, got {active!r}"
        ) from exc
    if np.isnan(lo) or np.isnan(hi) or not lo < hi:
        raise InvalidInputError(param, f"expected t_on < t_off, got ({lo}, {hi})")
    return lambda t: lo <= t < hi


def gains(param: str, value, m: int | None) -> np.ndarray | float:
    """A non-negative finite gain: a scalar (kept a float) or a vector (m,) (one per row)."""
    a = as_array(param, value)
    if a.ndim == 0:
        return as_positive(param, float(a), allow_zero=True)
    a = as_vector(param, a, m)
    if np.any(a < 0.0):
        raise InvalidInputError(param, f"gains must be non-negative, got {a}")
    return a.copy()


def damping(kp, kd, param: str = "kd", m: int | None = None) -> np.ndarray | float:
    """``kd`` parsed, or the critical damping ``2 sqrt(kp)`` when it is None."""
    if kd is None:
        return 2.0 * np.sqrt(kp)
    return gains(param, kd, m)


def covariance(param: str, value, m: int) -> np.ndarray:
    """A task covariance (m, m) [task units² / s⁴] from a scalar ``c`` (``c I``), a vector
    of variances (``diag``) or a symmetric positive semi-definite matrix."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(param, f"expected a number or an array, got {value!r}") from exc
    if a.ndim == 0:
        return _variance(param, float(a)) * np.eye(m)
    if a.ndim == 1:
        a = as_vector(param, a, m)
        if np.any(a < 0.0):
            raise NotPSDError(param, f"variances must be non-negative, got {a}")
        return np.diag(a)
    return np.ascontiguousarray(as_covariance(param, a, m))


def _variance(param: str, c: float) -> float:
    if not np.isfinite(c):
        raise NonFiniteError(param, f"expected a finite variance, got {c}")
    if c < 0.0:
        raise NotPSDError(param, f"a variance must be non-negative, got {c}")
    return c


class CovarianceSpec:
    """A fixed covariance, or a callable ``t -> covariance`` validated at every call."""

    __slots__ = ("_eye", "_fixed", "_fn", "_label", "_m", "_param", "_raw")

    def __init__(self, param: str, value, label: str | None = None):
        self._param = param
        self._label = param if label is None else label
        self._raw = value
        self._fn = value if callable(value) else None
        self._fixed = None
        self._m = None
        if self._fn is None:
            covariance(param, value, _probe_dim(value))  # fail early on bad input

    def bind(self, m: int) -> None:
        self._m = m
        self._eye = np.eye(m)
        if self._fn is None:
            self._fixed = covariance(self._param, self._raw, m)
            self._fixed.setflags(write=False)  # checked once: the tasks' laws rely on it

    @property
    def is_callable(self) -> bool:
        return self._fn is not None

    def __call__(self, t: float) -> np.ndarray:
        if self._fixed is not None:
            return self._fixed
        v = self._fn(t)
        if isinstance(v, float | int) and not isinstance(v, bool):
            return _variance(f"{self._label}({t:.6g})", float(v)) * self._eye
        return covariance(f"{self._label}({t:.6g})", v, self._m)


def _probe_dim(value) -> int:
    """A dimension that a fixed covariance value is consistent with (for an early check)."""
    a = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if a is None:
        raise InvalidInputError("cov", f"expected a number or an array, got {value!r}")
    return 1 if a.ndim == 0 else a.shape[0]


class VectorSpec:
    """A fixed vector (m,), or a callable ``t -> (m,)`` validated at every call."""

    __slots__ = ("_fixed", "_fn", "_label", "_m", "_param", "_raw")

    def __init__(self, param: str, value, label: str | None = None):
        self._param = param
        self._label = param if label is None else label
        self._raw = value
        self._fn = value if callable(value) else None
        self._fixed = None if self._fn is not None else as_vector(param, value).copy()
        self._m = None

    @property
    def size(self) -> int | None:
        """Length of a fixed vector (None for a callable)."""
        return None if self._fixed is None else self._fixed.shape[0]

    def bind(self, m: int) -> None:
        if self._fixed is not None and self._fixed.shape[0] != m:
            raise ShapeError(self._param, f"expected shape ({m},), got {self._fixed.shape}")
        self._m = m

    def __call__(self, t: float) -> np.ndarray:
        if self._fixed is not None:
            return self._fixed
        return as_vector(f"{self._label}({t:.6g})", self._fn(t), self._m)


def axes_rows(param: str, axes) -> tuple[tuple[int, ...], slice | np.ndarray | None]:
    """Validated axes (distinct entries of 0, 1, 2) and a row selector: None for all three
    in order (no selection), a slice where the axes are contiguous and increasing (a view),
    else an index array."""
    try:
        ax = tuple(int(a) for a in axes)
    except (TypeError, ValueError) as exc:
        msg = f"expected a sequence of axes in (0, 1, 2), got {axes!r}"
        raise InvalidInputError(param, msg) from exc
    if not ax or len(set(ax)) != len(ax) or any(a not in (0, 1, 2) for a in ax):
        raise InvalidInputError(param, f"expected distinct axes among (0, 1, 2), got {axes!r}")
    if ax == (0, 1, 2):
        return ax, None
    if list(ax) == list(range(ax[0], ax[0] + len(ax))):
        return ax, slice(ax[0], ax[0] + len(ax))
    return ax, np.array(ax, dtype=np.intp)


def joint_indices(param: str, joints, model) -> np.ndarray:
    """Indices (k,) into ``q`` of ``joints`` (names or indices; None = all joints)."""
    names = tuple(model.joint_names)
    nv = int(model.nv)
    if joints is None:
        return np.arange(nv)
    if isinstance(joints, str | int | np.integer):
        joints = [joints]
    idx = []
    for j in joints:
        if isinstance(j, str):
            if j not in names:
                raise UnknownNameError(param, j, list(names))
            idx.append(names.index(j))
        elif isinstance(j, int | np.integer) and not isinstance(j, bool):
            if not 0 <= int(j) < nv:
                raise InvalidInputError(param, f"joint index {j} out of range [0, {nv})")
            idx.append(int(j))
        else:
            raise InvalidInputError(param, f"expected joint names or indices, got {j!r}")
    if not idx or len(set(idx)) != len(idx):
        raise InvalidInputError(param, f"expected distinct joints, got {joints!r}")
    return np.array(idx, dtype=np.intp)


def check_controller(param: str, controller) -> None:
    """A ProMP-style controller: ``n_dims`` and ``acceleration(t, y) -> Gaussian``."""
    if not callable(getattr(controller, "acceleration", None)) or not isinstance(
        getattr(controller, "n_dims", None), int | np.integer
    ):
        raise InvalidInputError(
            param,
            "expected a controller with n_dims and acceleration(t, y) -> Gaussian "
            f"(a wbc.promp.ProMPController), got {type(controller).__name__}",
        )


# ---------------------------------------------------------------------------------- bases


class Task:
    """What a task contributes to one tick: a :class:`~wbc.solvers.TaskTerm`.

    A task quantity ``x`` (m,) of the robot (a frame position, the centre of mass, some
    joints) with Jacobian ``J = ∂x/∂q`` (m, n) and drift ``bias = J̇ q̇`` (m,), so that
    ``ẍ = J q̈ + bias``; and a control law giving a Gaussian over ``ẍ`` from the time and the
    task state ``(x, ẋ = J q̇)``. Subclasses implement the four ``compute_*`` methods;
    :meth:`compute_term` combines them.

    Parameters
    ----------
    name : str
        Unique among the tasks of a controller (it names the term, and the task in errors).
    active : None | (t_on, t_off) | callable, keyword-only
        When the task takes part: always (None), for ``t_on <= t < t_off`` [s], or where
        ``active(t)`` is true.
    """

    def __init__(self, name: str, *, active=None):
        self._name = check_name(name)
        self._active = active_window(f"{name}.active", active)
        self._model = None

    @property
    def name(self) -> str:
        """The task's name."""
        return self._name

    @property
    def dim(self) -> int:
        """Task dimension m (known once bound for tasks whose size depends on the robot)."""
        raise NotImplementedError

    def is_active(self, t: float) -> bool:
        """Whether the task takes part at time ``t`` [s]."""
        return self._active is None or self._active(t)

    def bind(self, model) -> Task:
        """Check the task against a robot model and prepare it (done once; the controller
        does it at construction, :meth:`compute_term` on first use). Returns ``self``.

        Raises
        ------
        UnknownNameError
            A frame or joint name the model does not have.
        ShapeError, InvalidInputError
            A reference, gain or covariance whose size does not fit, a controller of another
            dimension.
        """
        self._bind(model)
        self._nv = int(model.nv)
        self._model = model
        return self

    def _bind(self, model) -> None:
        pass

    # The geometry: evaluated on a model that was ``update``-d for the tick.
    def compute_position(self, model) -> np.ndarray:
        """The task quantity ``x`` (m,) [m or rad]."""
        raise NotImplementedError

    def compute_jacobian(self, model) -> np.ndarray:
        """``J = ∂x/∂q`` (m, n)."""
        raise NotImplementedError

    def compute_bias(self, model) -> np.ndarray:
        """``J̇ q̇`` (m,) [m/s² or rad/s²]: ``ẍ`` at ``q̈ = 0``."""
        raise NotImplementedError

    def _velocity(self, model, J: np.ndarray) -> np.ndarray:
        """``ẋ = J q̇`` (m,) for the ``J`` of this tick (a task whose ``J`` selects joints
        reads them instead of multiplying). Reads the model's own velocity array (a
        RobotModel's ``_qd``, set by its ``update``) without the copy of ``model.qd``: the
        product is a fresh array."""
        return J.dot(model._qd)

    # The control law.
    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        """The Gaussian over ``ẍ`` (m,) the task asks for at time ``t`` [s] and task state
        ``x`` (m,), ``xd`` (m,)."""
        raise NotImplementedError

    def compute_term(self, model, t: float) -> TaskTerm:
        """The term of this tick: ``TaskTerm(name, J, J̇ q̇, target)``, checked.

        ``model`` must have been ``update``-d with the tick's state. ``J`` (``nv`` columns),
        ``bias`` and the target (a :class:`~wbc.solvers.Gaussian` of the task's dimension)
        are checked, whoever computed them (the library's geometry or a user's).

        Raises
        ------
        InvalidInputError, ShapeError, NonFiniteError, NotPSDError
            The target is not a Gaussian of the task's dimension, or is not finite or PSD
            (``param`` ``"<name>.target"``, ``"<name>.target.mean"``, ...), or the geometry
            returned a bad ``J`` or ``bias`` (``"<name>.J"``, ``"<name>.bias"``).
        """
        if self._model is not model:
            self.bind(model)
        name = self._name
        J = self.compute_jacobian(model)  # (m, n)
        nv = self._nv
        if not (type(J) is np.ndarray and J.ndim == 2 and J.shape[1] == nv):
            J = as_matrix(f"{name}.J", J, cols=nv)  # a typed error, not numpy's
        x = self.compute_position(model)  # (m,)
        xd = self._velocity(model, J)  # (m,)
        try:
            target = self.compute_target(t, x, xd)
        except InvalidInputError as exc:
            # a law fed a non-finite task state: name the geometry that produced it
            as_matrix(f"{name}.J", J, cols=nv)
            as_vector(f"{name}.position", x)
            raise _named(exc, name) from exc
        bias = self.compute_bias(model)  # (m,)
        try:
            return TaskTerm(name, J, bias, target)  # checks the target's type, J, bias
        except ShapeError as exc:
            m = J.shape[0]
            if isinstance(target, Gaussian) and target.mean.shape != (m,):
                raise ShapeError(
                    f"{name}.target",
                    f"has mean {target.mean.shape} and cov {target.cov.shape}, the task has "
                    f"{m} rows",
                ) from exc
            raise

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._name!r})"


def _named(exc: InvalidInputError, task: str) -> InvalidInputError:
    """``exc`` raised by a Gaussian of a task's control law built under a generic name
    (``"gaussian.mean"``, a ProMP controller's ``"acceleration.cov"``), renamed
    ``"<task>.target.mean"``; any other error as it is."""
    head, _, field = exc.param.rpartition(".")
    if not head or "." in head or field not in ("mean", "cov"):
        return exc
    detail = str(exc)[len(exc.param) + 2 :]
    try:
        return type(exc)(f"{task}.target.{field}", detail)
    except TypeError:  # a subclass with another signature
        return exc


class Prior:
    """The prior over the joint accelerations of one tick: a Gaussian over ``q̈`` (n,)."""

    def __init__(self):
        self._model = None

    def bind(self, model) -> Prior:
        """Check the prior against a robot model and prepare it. Returns ``self``."""
        self._bind(model)
        self._model = model
        return self

    def _bind(self, model) -> None:  # pragma: no cover - overridden
        pass

    def compute_prior(self, model, t: float) -> Gaussian:
        """``N(μ_q, Σ_q)`` over ``q̈`` (n,) [rad/s²] at time ``t`` [s] (``model`` updated)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
