"""Hand-designed tasks: PD attractors and a joint posture (paper Sec. V-B, "expert" laws)."""

from __future__ import annotations

import numpy as np

from wbc.solvers import Gaussian
from wbc.tasks import _kernels
from wbc.tasks._base import CovarianceSpec, VectorSpec, damping, gains
from wbc.tasks._geometry import ComTask, FrameTask, JointTask

__all__ = ["Attractor", "ComAttractor", "Posture"]


class _PDLaw:
    """``ẍ* = kp (x* − x) − kd ẋ`` with covariance ``cov(t)``."""

    __slots__ = (
        "_cov",
        "_kd_raw",
        "_kd_v",
        "_kp_raw",
        "_kp_v",
        "_m",
        "_name",
        "_target",
        "_template",
        "kd",
        "kp",
    )

    def __init__(self, name: str, target, kp, kd, cov, target_param: str = "target"):
        self._name = f"{name}.target"
        self._target = VectorSpec(target_param, target, label=f"{name}.{target_param}")
        self._kp_raw, self._kd_raw = kp, kd
        self.kp = gains("kp", kp, None)
        self.kd = damping(self.kp, kd, "kd", None)
        self._cov = CovarianceSpec("cov", cov, label=f"{name}.cov")
        self._m = None
        self._template = None

    def bind(self, m: int) -> None:
        self._target.bind(m)
        self.kp = gains("kp", self._kp_raw, m)
        self.kd = damping(self.kp, self._kd_raw, "kd", m)
        self._cov.bind(m)
        # the gains as float64 vectors (m,), for the compiled law
        self._kp_v = np.ascontiguousarray(np.broadcast_to(self.kp, (m,)), dtype=np.float64)
        self._kd_v = np.ascontiguousarray(np.broadcast_to(self.kd, (m,)), dtype=np.float64)
        self._m = m
        # a fixed covariance (read only) is checked once, here: each tick's Gaussian is this
        # one with the tick's mean (Gaussian.with_mean checks the mean)
        self._template = (
            None
            if self._cov.is_callable
            else Gaussian(np.zeros(m), self._cov(0.0), name=self._name)
        )

    def target(self, t: float) -> np.ndarray:
        return self._target(t)

    def cov(self, t: float) -> np.ndarray:
        return self._cov(t)

    def __call__(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        target = self._target(t)  # (m,) float64, checked
        m = (self._m,)
        if (
            type(x) is np.ndarray
            and type(xd) is np.ndarray
            and x.dtype == np.float64
            and xd.dtype == np.float64
            and x.shape == m
            and xd.shape == m
        ):
            mean = np.empty(m)  # (m,)
            _kernels.pd_mean(self._kp_v, self._kd_v, target, x, xd, mean)
        else:  # another geometry's output: numpy's rules (the Gaussian checks the result)
            mean = self.kp * (target - x) - self.kd * xd
        if self._template is not None:
            return self._template.with_mean(mean, name=self._name)
        return Gaussian(mean, self._cov(t), name=self._name)


class Attractor(FrameTask):
    """A PD attractor of a frame's origin: ``ẍ* = kp (x* − x) − kd ẋ``, ``ẍ ~ N(ẍ*, cov)``.

    The paper's "expert" controllers of Sec. V-B (high gains, covariance 1e-3 I): a law that
    was not learned, combined with the learned ones by its covariance.

    Parameters
    ----------
    name : str
    frame : str
        A frame of the robot model.
    target : (m,) or callable ``t -> (m,)``
        The attracting point [m] in the task axes (a callable's output is checked each tick:
        a NaN raises ``NonFiniteError`` naming ``"<name>.target(<t>)"``).
    kp : float or (m,)
        Stiffness [1/s²], ≥ 0.
    kd : float or (m,), optional
        Damping [1/s], ≥ 0; default ``2 sqrt(kp)`` (critical damping).
    cov : float, (m,), (m, m) or callable ``t -> float | (m, m)``
        Covariance of the target [m²/s⁴]: ``c I``, ``diag(v)``, a PSD matrix, or a function of
        time for a time-varying importance (small: important).
    axes : sequence of int
        World axes (0=x, 1=y, 2=z) of the task.
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(
        self,
        name: str,
        frame: str,
        target,
        kp,
        kd=None,
        cov=1e-3,
        axes=(0, 1, 2),
        *,
        active=None,
    ):
        super().__init__(name, frame, axes, active=active)
        self._law = _PDLaw(name, target, kp, kd, cov)
        self._law.bind(self.dim)  # sizes are known: fail at construction

    @property
    def kp(self):
        """Stiffness [1/s²] (float or (m,))."""
        return self._law.kp

    @property
    def kd(self):
        """Damping [1/s] (float or (m,))."""
        return self._law.kd

    def target(self, t: float) -> np.ndarray:
        """The attracting point (m,) [m] at time ``t`` [s]."""
        return self._law.target(t)

    def cov(self, t: float) -> np.ndarray:
        """The target covariance (m, m) at time ``t`` [s]."""
        return self._law.cov(t)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        return self._law(t, x, xd)


class ComAttractor(ComTask):
    """A PD attractor of the centre of mass; parameters as :class:`Attractor` (no frame)."""

    def __init__(self, name: str, target, kp, kd=None, cov=1e-3, axes=(0, 1, 2), *, active=None):
        super().__init__(name, axes, active=active)
        self._law = _PDLaw(name, target, kp, kd, cov)
        self._law.bind(self.dim)

    @property
    def kp(self):
        return self._law.kp

    @property
    def kd(self):
        return self._law.kd

    def target(self, t: float) -> np.ndarray:
        """The attracting point (m,) [m] at time ``t`` [s]."""
        return self._law.target(t)

    def cov(self, t: float) -> np.ndarray:
        return self._law.cov(t)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        return self._law(t, x, xd)


class Posture(JointTask):
    """A joint PD task: ``q̈* = kp (q_ref − q) − kd q̇`` on some joints, ``q̈ ~ N(q̈*, cov)``.

    Parameters
    ----------
    name : str
    q_ref : (k,) or callable ``t -> (k,)``
        Reference [rad] of the task's joints.
    kp : float or (k,)
        Stiffness [1/s²], ≥ 0.
    kd : float or (k,), optional
        Damping [1/s], ≥ 0; default ``2 sqrt(kp)``.
    cov : float, (k,), (k, k) or callable
        Covariance [rad²/s⁴] (default 1: a weak, low-priority task).
    joints : sequence of str or int, optional
        The joints (names or indices into ``q``); None: every joint.
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(self, name: str, q_ref, kp, kd=None, cov=1.0, joints=None, *, active=None):
        super().__init__(name, joints, active=active)
        self._law = _PDLaw(name, q_ref, kp, kd, cov, target_param="q_ref")

    @property
    def kp(self):
        return self._law.kp

    @property
    def kd(self):
        return self._law.kd

    def _bind(self, model) -> None:
        super()._bind(model)
        self._law.bind(self.dim)

    def target(self, t: float) -> np.ndarray:
        """The reference (k,) [rad] at time ``t`` [s]."""
        return self._law.target(t)

    def cov(self, t: float) -> np.ndarray:
        return self._law.cov(t)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        return self._law(t, x, xd)
