"""Tasks: what each controller contributes to one control tick.

A *task* turns the robot model (already ``update``-d with the tick's state), the time ``t``
[s] and the state into a :class:`wbc.solvers.TaskTerm`: ``ẍ = J q̈ + bias`` with a Gaussian
target over the task acceleration ``ẍ``. A *prior* turns them into the Gaussian over ``q̈``
that the tasks are combined with (paper Sec. III-B). ``wbc.control.Controller`` calls them
every tick and hands the :class:`~wbc.solvers.Problem` to a solver::

    from wbc.robots import get_robot
    from wbc.tasks import Attractor, DefaultPrior, FrameProMPTask, JointPrior

    robot = get_robot("planar", n_links=7)
    model = robot.model
    prior = DefaultPrior(kd=2.0)                          # or JointPrior(joint_promp_ctrl)
    reach = Attractor("reach", "ee", target=[2.0, 4.0], kp=100.0, cov=1e-3, axes=(0, 1))
    track = FrameProMPTask("ee", "ee", ee_promp_ctrl, axes=(0, 1))
    model.update(q, qd)
    term = reach.compute_term(model, t)                   # TaskTerm: J (2, 7), bias, target
    g = prior.compute_prior(model, t)                     # Gaussian over qdd (7,)

Priors
------
``JointPrior(controller, *, t_start=0.0)``
    The joint-space ProMP as prior: ``q̈ ~ controller.acceleration(t − t_start, [q; q̇])``.
``DefaultPrior(kd=1.0, sigma=1.0, weighting="identity", *, kp=0.0, q_ref=None)``
    When there is no joint ProMP: ``N(kp (q_ref − q) − kd q̇, σ² W)``, ``W = I`` or ``M(q)⁻¹``
    (``weighting="inertia"``). ``kd`` [1/s], ``kp`` [1/s²], σ [rad/s²] (identity).

Tasks
-----
Every task takes a unique ``name`` and, keyword-only, ``active``: None (always), a window
``(t_on, t_off)`` [s] or a callable ``t -> bool``.

``FrameProMPTask(name, frame, controller, axes=(0, 1, 2), *, t_start=0.0, active=None)``
    A task-space ProMP on a frame position: state ``y = [x; ẋ]`` of the axes, target
    ``controller.acceleration(t, y)`` (``N(K y + k, Σ_u / dt)``).
``ComProMPTask(name, controller, axes=(0, 1, 2), *, t_start=0.0, active=None)``
    The same on the centre of mass.
``JointProMPTask(name, controller, joints=None, *, t_start=0.0, active=None)``
    A joint-space ProMP on some joints, as an ordinary task (``J`` a selection matrix).
``Attractor(name, frame, target, kp, kd=None, cov=1e-3, axes=(0, 1, 2), *, active=None)``
    PD law ``ẍ* = kp (x* − x) − kd ẋ`` (``kd`` default ``2 √kp``) with covariance ``cov``;
    ``target`` (m,) [m] or ``t -> (m,)``; ``cov`` a scalar (``c I``), variances (m,), a
    matrix (m, m), or ``t -> scalar | (m, m)`` for a time-varying importance (Sec. V-B).
``ComAttractor(name, target, kp, kd=None, cov=1e-3, axes=(0, 1, 2), *, active=None)``
    The same on the centre of mass.
``Posture(name, q_ref, kp, kd=None, cov=1.0, joints=None, *, active=None)``
    Joint PD law ``q̈* = kp (q_ref − q) − kd q̇``.
``OrientationAttractor(name, frame, target, kp, kd=None, cov=1e-3, *, active=None)``
    ``ω̇* = kp log3(R* Rᵀ) − kd ω`` on a frame's angular acceleration (3 rows, world axes);
    ``target`` a rotation (3, 3) or ``t -> (3, 3)``.
``PoseAttractor(name, frame, target, kp, kd=None, cov=1e-3, *, error="decoupled", active=None)``
    ``[p̈*; ω̇*] = kp e(T*, T) − kd [v; ω]`` (6 rows), ``e`` = :func:`pose_error`
    (``"decoupled"``: ``[p* − p; log3(R* Rᵀ)]``; ``"se3"``: ``log6(T⁻¹ T*)`` in world axes);
    ``target`` a ``pinocchio.SE3``, a (4, 4) transform, ``(p, R)`` or a callable.
    For a ProMP on the position and an attractor on the orientation, use a
    ``FrameProMPTask`` and an ``OrientationAttractor`` on the same frame.

Writing a task
--------------
Subclass :class:`FrameTask`, :class:`ComTask`, :class:`JointTask`, :class:`OrientationTask`
or :class:`PoseTask` (the geometry is done)
and implement ``compute_target(t, x, xd) -> Gaussian``; or subclass :class:`Task` and
implement ``compute_position(model)`` (m,), ``compute_jacobian(model)`` (m, n),
``compute_bias(model)`` (m,) ``= J̇ q̇`` and ``compute_target``. :meth:`Task.compute_term`
combines them (``ẋ = J q̇``). Optionally ``_bind(model)`` checks the task against a model
once (frame names, sizes); :meth:`Task.bind` calls it.

Conventions: world axes, [m], [rad], [s]; ``J`` of a frame is the translational Jacobian of
its origin (``LOCAL_WORLD_ALIGNED``), ``bias`` its classical acceleration at ``q̈ = 0``.
Inputs are checked when a task is built and bound (``UnknownNameError`` for a frame or
joint the model lacks, ``ShapeError``, ``NotPSDError`` for a covariance that is not
symmetric PSD, ``InvalidInputError`` for negative gains, each naming the parameter); per
tick only user callables are checked (``target``, ``cov``, ``q_ref``). See docs/tasks.md.
"""

from wbc.tasks._base import Prior, Task
from wbc.tasks._geometry import ComTask, FrameTask, JointTask
from wbc.tasks._pd import Attractor, ComAttractor, Posture
from wbc.tasks._pose import (
    OrientationAttractor,
    OrientationTask,
    PoseAttractor,
    PoseTask,
    orientation_error,
    pose_error,
)
from wbc.tasks._priors import DefaultPrior, JointPrior
from wbc.tasks._promp_tasks import ComProMPTask, FrameProMPTask, JointProMPTask

__all__ = [
    "Attractor",
    "ComAttractor",
    "ComProMPTask",
    "ComTask",
    "DefaultPrior",
    "FrameProMPTask",
    "FrameTask",
    "JointPrior",
    "JointProMPTask",
    "JointTask",
    "OrientationAttractor",
    "OrientationTask",
    "PoseAttractor",
    "PoseTask",
    "Posture",
    "Prior",
    "Task",
    "orientation_error",
    "pose_error",
]
