"""Tasks whose control law is a ProMP stochastic feedback controller (paper Sec. III-A/B)."""

from __future__ import annotations

import numpy as np

from wbc._validation import as_positive
from wbc.errors import ShapeError
from wbc.solvers import Gaussian
from wbc.tasks._base import check_controller
from wbc.tasks._geometry import ComTask, FrameTask, JointTask

__all__ = ["ComProMPTask", "FrameProMPTask", "JointProMPTask"]


class _ProMPLaw:
    """``ẍ ~ controller.acceleration(max(t − t_start, 0), [x; ẋ])``."""

    __slots__ = ("controller", "t_start")

    def __init__(self, controller, t_start: float):
        check_controller("controller", controller)
        self.controller = controller
        self.t_start = float(as_positive("t_start", t_start, allow_zero=True))

    def bind(self, task_name: str, m: int) -> None:
        d = int(self.controller.n_dims)
        if d != m:
            raise ShapeError(
                "controller", f"task {task_name!r} has {m} dimensions, its ProMP has {d}"
            )

    def __call__(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        tau = float(t) - self.t_start
        return self.controller.acceleration(tau if tau > 0.0 else 0.0, np.concatenate((x, xd)))


class FrameProMPTask(FrameTask):
    """A task-space ProMP on a frame's position (paper Sec. III-A, V-A).

    Task state ``y = [x; ẋ]`` of the chosen axes (``x`` rows of ``frame_position``, ``ẋ = J q̇``);
    the target is ``controller.acceleration(t, y)``: ``N(K_t y + k_t, Σ_u / dt)`` over ``ẍ``.
    The ProMP's covariance carries the task's time-varying priority.

    Parameters
    ----------
    name : str
    frame : str
        A frame of the robot model.
    controller
        A :class:`wbc.promp.ProMPController` with ``n_dims == len(axes)`` (the ProMP learned on
        the frame's positions in those axes, in that order, [m]), or anything with ``n_dims``
        and ``acceleration(t, y) -> Gaussian``.
    axes : sequence of int
        World axes (0=x, 1=y, 2=z) of the task, e.g. ``(0, 1)`` on the planar robots.
    t_start : float, keyword-only
        Controller time [s] at which the primitive starts (it is evaluated at
        ``max(t − t_start, 0)``; after its duration the ProMP controller holds its last gains).
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(
        self, name: str, frame: str, controller, axes=(0, 1, 2), *, t_start=0.0, active=None
    ):
        super().__init__(name, frame, axes, active=active)
        self._law = _ProMPLaw(controller, t_start)

    @property
    def controller(self):
        """The ProMP controller."""
        return self._law.controller

    def _bind(self, model) -> None:
        super()._bind(model)
        self._law.bind(self.name, self.dim)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        return self._law(t, x, xd)


class ComProMPTask(ComTask):
    """A task-space ProMP on the centre of mass (rows ``axes``) [m]; otherwise as
    :class:`FrameProMPTask`."""

    def __init__(self, name: str, controller, axes=(0, 1, 2), *, t_start=0.0, active=None):
        super().__init__(name, axes, active=active)
        self._law = _ProMPLaw(controller, t_start)

    @property
    def controller(self):
        """The ProMP controller."""
        return self._law.controller

    def _bind(self, model) -> None:
        super()._bind(model)
        self._law.bind(self.name, self.dim)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        return self._law(t, x, xd)


class JointProMPTask(JointTask):
    """A joint-space ProMP on some joints, as an ordinary task (``J`` the selection matrix).

    Use :class:`~wbc.tasks.JointPrior` for a ProMP over all joints that serves as the prior;
    this class puts one among the tasks (e.g. a ProMP of the torso joints only).

    Parameters
    ----------
    name : str
    controller
        A :class:`wbc.promp.ProMPController` with ``n_dims == len(joints)`` [rad].
    joints : sequence of str or int, optional
        The joints, in the ProMP's order; None: every joint.
    t_start, active : keyword-only, see :class:`FrameProMPTask`.
    """

    def __init__(self, name: str, controller, joints=None, *, t_start=0.0, active=None):
        super().__init__(name, joints, active=active)
        self._law = _ProMPLaw(controller, t_start)

    @property
    def controller(self):
        """The ProMP controller."""
        return self._law.controller

    def _bind(self, model) -> None:
        super()._bind(model)
        self._law.bind(self.name, self.dim)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        return self._law(t, x, xd)
