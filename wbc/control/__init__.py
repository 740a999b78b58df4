"""The control loop: a task-priority controller, the closed-loop simulation, its record.

::

    from wbc.control import Controller, RobotLimits, simulate, Rollout
    from wbc.robots import get_robot
    from wbc.tasks import Attractor, DefaultPrior

    robot = get_robot("planar", n_links=7)
    reach = Attractor("reach", "ee", target=[2.0, 4.0], kp=50.0, cov=1e-3, axes=(0, 1))
    ctrl = Controller(robot.model, DefaultPrior(kd=2.0), [reach], "bayesian", dt=0.01)
    qdd, tau, sol = ctrl.step(0.0, robot.q_home, np.zeros(7))   # one tick
    roll = simulate(robot, ctrl, duration=3.0)                   # MuJoCo closed loop
    roll.task_positions["reach"][-1]                             # (2,) [m]
    roll.save("run.npz"); Rollout.load("run.npz")

Reference
---------
``Controller(model, prior, tasks=(), solver="bayesian", limits=None, *, dt=None,
solver_options=None)``
    ``step(t, q, qd) -> Command(qdd, tau, solution)``: ``model.update(q, qd)``; the prior
    and the terms of the tasks active at ``t`` (``task.is_active(t)``, in priority order);
    ``limits`` (a :class:`~wbc.solvers.Limits`, or a callable ``(model, t, dt) -> Limits``,
    only with a solver that supports them: ``qp``); solve; ``tau = M q̈ + h`` with the
    controller's model (math.md §7). ``solver`` is a :class:`~wbc.solvers.Solver` or a name
    with ``solver_options``. ``dt`` [s] defaults to the ProMP controllers' step.
    ``problem(t, q, qd) -> Problem`` builds without solving. ``last_timing`` /
    ``timing``: seconds per phase of the last step (:data:`TIMING_FIELDS`: update, terms,
    solve, dynamics). A non-finite term raises ``NonFiniteError`` naming the task and field
    (``"reach.target.mean"``); a solver failure raises its ``SolverError`` (same type) with
    the time in the message.
``WholeBodyController(model, prior, tasks=(), solver="qp", limits=None, *, contacts, dt=None,
torque_limits=True, joint_limits=False, tau_max=None, force_sigma=None, solver_options=None)``
    A floating base in contact (a :class:`~wbc.robots.ContactSet`): one Problem over
    ``x = (q̈, f)`` (the prior with ``N(f_static, σ_f² I)`` on the forces, the tasks padded
    with zero columns, the floating-base dynamics and the contact rows as equalities, the
    friction pyramids and torque limits as inequalities where the solver takes them);
    ``step`` returns ``(qdd (nv,), tau (na,), solution)``, ``solution.info["forces"]``
    (nc, 3) [N], ``"cone_violated"``; ``n_cone_violations`` counts the ticks whose forces
    leave a friction cone. ``simulate`` records the forces (``Rollout.forces``).
``PlacoController(robot, tasks=(), *, contacts, dt, urdf=None, torque_limits=True,
tau_max=None, torque_cost=1e-3, mirror_model=True)``
    The peer: PlaCo's ``DynamicsSolver`` on the same robot (URDF), contacts (a
    ``ContactSet``: a sole's four corners as one planar contact, a hand as a point contact)
    and targets (``PlacoPositionTask``, ``PlacoComTask``, ``PlacoPostureTask``: constants or
    functions of time, e.g. ``promp_target(promp)``, soft with hand-set weights);
    ``step`` returns ``(qdd (nv,), tau (na,), solution)``, ``solution.info["wrenches"]``,
    ``"forces"``, ``"cone_violated"``. docs/tasks.md "PlaCo as the peer".
``RobotLimits(position=True, velocity=True, torque=True, tau_max=None, qdd_max=None)``
    A ``limits`` callable from the model's joint, velocity and torque limits over one step.
``simulate(robot_or_plant, controller, duration, *, q0=None, qd0=None,
record=("tasks", "contacts", "timing"), progress=False) -> Rollout``
    The MuJoCo closed loop at the controller's ``dt``; ``SimulationError`` (tick and time in
    the message) when a command or the state turns non-finite or unstable.
``Rollout``
    One row per tick ``k`` (``times[k] = k dt``): ``times`` (N,), ``q``, ``qd`` (N, n) measured,
    ``qdd``, ``tau`` (N, n) commanded; ``tau_applied`` (N, n) what MuJoCo applied (clipped
    to the limits), ``tau_max``, ``qd_max`` (n,) the limits; ``saturated``,
    ``velocity_exceeded`` (N,) bool, ``n_saturated``, ``n_velocity_exceeded``,
    ``limits_summary()`` (the dict for an experiment's row); ``task_positions``
    {name: (N, m)}, ``task_active`` (N, k); contacts as a table ``contact_tick`` (K,),
    ``contact_geoms``, ``contact_bodies`` (K, 2), ``contact_distance`` (K,),
    ``contact_position`` (K, 3); ``timing`` (N, 5) [s] (:data:`ROLLOUT_TIMING`),
    ``solve_time``, ``control_time``; ``meta``.
    ``to_dict()``, ``save(path)`` (``.npz``, no pickle, versioned, atomic),
    ``Rollout.load(path)`` (``FileFormatError`` for a corrupt or foreign file).

See docs/tasks.md.
"""

from wbc.control._controller import TIMING_FIELDS, Command, Controller, RobotLimits
from wbc.control._placo import (
    PlacoComTask,
    PlacoController,
    PlacoPositionTask,
    PlacoPostureTask,
    placo_urdf,
    promp_target,
)
from wbc.control._rollout import (
    LIMITS_SUMMARY_KEYS,
    ROLLOUT_FORMAT,
    ROLLOUT_TIMING,
    ROLLOUT_VERSION,
    SATURATION_RTOL,
    Rollout,
)
from wbc.control._simulate import simulate
from wbc.control._wholebody import WholeBodyController

__all__ = [
    "LIMITS_SUMMARY_KEYS",
    "ROLLOUT_FORMAT",
    "ROLLOUT_TIMING",
    "ROLLOUT_VERSION",
    "SATURATION_RTOL",
    "TIMING_FIELDS",
    "Command",
    "Controller",
    "PlacoComTask",
    "PlacoController",
    "PlacoPositionTask",
    "PlacoPostureTask",
    "RobotLimits",
    "Rollout",
    "WholeBodyController",
    "placo_urdf",
    "promp_target",
    "simulate",
]
