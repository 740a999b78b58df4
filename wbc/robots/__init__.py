"""Robot models: Pinocchio for the controller, MuJoCo for the simulation.

A robot is chosen by name and comes as two models of the same machine, checked against each
other in ``tests/test_robots.py``: the controller's :class:`RobotModel` (kinematics and
rigid-body dynamics, Pinocchio) and the simulated :class:`Plant` (torque-driven MuJoCo).

Example::

    from wbc.robots import get_robot

    robot = get_robot("planar", n_links=7)
    model = robot.model                          # RobotModel (Pinocchio)
    plant = robot.plant(dt=0.01)                 # Plant (MuJoCo), at q_home, at rest
    for _ in range(100):
        model.update(plant.q, plant.qd)          # once per control tick
        J = model.frame_jacobian(robot.ee_frame)  # (3, nv)
        qdd = ...                                # e.g. a wbc.solvers solution
        plant.step(model.inverse_dynamics(qdd))  # tau (nv,) [N m]

Robots
------
``get_robot(name, **options) -> Robot`` and ``available_robots() -> list[str]``:

* ``planar`` (option ``n_links=7``; nv = n_links): serial arm, end effector ``ee``.
* ``planar_two_arm`` (nv = 13): frames ``left_hand``, ``right_hand`` (the end effectors)
  and ``hip``.
* ``panda`` (nv = 7): Franka Emika Panda, end effector ``panda_hand_tcp``; also
  ``panda_hand`` and ``panda_link8``.

The planar robots move in the vertical x-y plane (y up, gravity -9.81 m/s^2 along y); links
are 1 m long uniform cylinders of 1 kg (radius 0.05 m) with revolute z joints; the base is
fixed at the origin; the z rows of their Jacobians are zero, so planar tasks use rows x, y.
``planar_two_arm``'s ``hip`` is the top of its 3-link torso (3 m high
at q = 0), where the two 5-link arms attach. The Panda comes from example-robot-data with
its fingers locked closed, its base at the origin on a table top (z = 0; floor at z = -0.8 m).
``icub`` (nv = 17): the iCub humanoid (paper Sec. V-B, V-D) with its base fixed at the hip:
torso (3) and both arms (7 each), legs and neck locked; end effectors ``l_gripper``,
``r_gripper`` (palm frames), also ``l_hand``, ``r_hand``, ``chest``, ``hip``; a table in
front (top at z = 0.55 m). Its MuJoCo model has repaired inertias and primitive geometry.
See ``docs/robots.md``.

Floating bases: ``icub_standing`` (nq = 36, nv = 35: the iCub on its feet, 29 actuated
joints, box soles on the floor, the V-D table) and ``g1`` (Unitree G1, 29 actuated joints);
their model is a :class:`FloatingBaseModel` (``q`` = base position, quaternion (x, y, z, w),
joints; ``qd`` = base linear and angular velocity in the base frame, joints; ``na``,
``actuated_joint_names``, ``selection`` (na, nv), ``integrate``, ``difference``), their
plant a :class:`FloatingPlant` (``step(tau)`` with the actuated torques (na,));
``robot.contact_frames`` names their contact points. :class:`ContactSet` of
:class:`PointContact` builds the :class:`WholeBodyRows` over ``x = (q̈, f)`` (floating-base
dynamics, stabilised contact constraints, friction pyramids, torque map);
``floating_robot_from_urdf`` builds one from a URDF. See ``docs/robots.md``, "Floating base".

Your own robot: ``robot_from_urdf(path, *, ee_frames=None, task_frames=(),
locked_joints=None, q_home=None, package_dirs=(), geometry="collision", timestep=0.002,
dt=None, damping=0.0, floor=0.0, ...) -> Robot`` and ``robot_from_mjcf(path, ...)`` build
both models with the shipped robots' recipe (mesh paths resolved, every link a frame, a
site per task frame, no armature or friction, one torque motor per joint, a timestep that
divides ``dt``); ``register_robot(name, builder, *, replace=False)`` makes
``get_robot(name, **options)`` call ``builder(**options)``; ``example_robot_data_dir()`` is
the folder of example-robot-data's robots (URDFs to start from).

``Robot``
    ``.name``, ``.model: RobotModel``, ``.ee_frame`` (default end effector),
    ``.ee_frames``, ``.task_frames`` (each also a MuJoCo site of the same name),
    ``.joint_names``, ``.q_home`` (nq,) [rad], ``.description``;
    ``.mj_spec() -> mujoco.MjSpec`` (an editable scene: add obstacles here),
    ``.mj_model(timestep=None) -> mujoco.MjModel``,
    ``.plant(dt=None, *, timestep=None, spec=None) -> Plant``.

``RobotModel(pin_model, name="robot")``
    ``nq``, ``nv``, ``joint_names``, ``frame_names``, ``total_mass`` [kg] (moving bodies),
    ``gravity`` (3,) [m/s^2], limits ``q_min``, ``q_max`` (nq,) [rad],
    ``qd_max`` (nv,) [rad/s], ``tau_max`` (nv,) [N m] (``inf`` where the model has none).
    ``update(q, qd)`` computes, once per tick, the forward kinematics (with velocity and
    zero acceleration), the joint Jacobians, the frame placements, the centre of mass, the
    mass matrix and the nonlinear effects; then, without recomputation:
    ``frame_position(f)`` (3,) [m], ``frame_rotation(f)`` (3, 3),
    ``frame_jacobian(f)`` (3, nv) translational, world axes (LOCAL_WORLD_ALIGNED),
    ``frame_velocity(f)`` (3,) [m/s] ``= J qd``,
    ``frame_bias(f)`` (3,) [m/s^2] ``= Jdot qd`` (classical acceleration of the origin at
    ``qdd = 0``, so ``xdd = J qdd + frame_bias``),
    ``com()`` (3,), ``com_jacobian()`` (3, nv), ``com_bias()`` (3,),
    ``mass_matrix()`` (nv, nv) full symmetric, ``nonlinear_effects()`` (nv,)
    ``h = C qd + g`` [N m], ``inverse_dynamics(qdd)`` (nv,) ``= M qdd + h`` (RNEA),
    ``forward_dynamics(tau)`` (nv,) ``= M^-1 (tau - h)``.
    Also ``frame_id(f)``, ``neutral()``, ``random_configuration(rng)``, ``q``, ``qd``,
    ``pin_model``, ``pin_data``. Unknown frames raise
    :class:`~wbc.errors.UnknownNameError` listing the known ones.

``Plant(mj_model, joint_names, *, dt=None)``
    Torque control of the listed joints (mapped by name onto MuJoCo's ``qpos``/``qvel``),
    one unit-gain motor per joint, command held over ``n_substeps`` MuJoCo steps of one
    control step ``dt`` [s]. ``reset(q=None, qd=None)``, ``step(tau)``, ``q``, ``qd``,
    ``qdd`` (last MuJoCo acceleration), ``time`` [s], ``dt``, ``n_substeps``, ``tau_max``
    (the tightest of ctrlrange, forcerange, actuatorfrcrange), ``tau_applied`` (the torque
    MuJoCo applied in the last step: the command clipped to ``tau_max``),
    ``contacts() -> list[Contact]`` (``geom1``, ``geom2``, ``body1``, ``body2``,
    ``distance`` [m], ``position`` (3,) [m]), ``site_position(name)`` (3,) [m],
    ``render(camera=None, width=640, height=480) -> (height, width, 3) uint8``,
    ``close()``, ``model``, ``data``. ``step`` raises :class:`~wbc.errors.SimulationError`
    when the torque or the resulting state is not finite.

Offscreen rendering needs an OpenGL backend; importing this package sets ``MUJOCO_GL=egl``
unless it is already set, which takes effect only if mujoco has not been imported before.
"""

import os

# The OpenGL backend is fixed when mujoco is first imported: choose EGL (headless) first.
os.environ.setdefault("MUJOCO_GL", "egl")

from wbc.robots import _catalog  # noqa: F401  (registers the robots)
from wbc.robots._builder import (
    example_robot_data_dir,
    register_robot,
    robot_from_mjcf,
    robot_from_urdf,
)
from wbc.robots._contacts import ContactSet, PointContact, WholeBodyRows, friction_pyramid
from wbc.robots._floating import FloatingBaseModel, FloatingPlant
from wbc.robots._floating_builder import floating_robot_from_urdf
from wbc.robots._model import RobotModel
from wbc.robots._plant import Contact, Plant
from wbc.robots._robot import Robot, available_robots, get_robot

__all__ = [
    "Contact",
    "ContactSet",
    "FloatingBaseModel",
    "FloatingPlant",
    "Plant",
    "PointContact",
    "Robot",
    "RobotModel",
    "WholeBodyRows",
    "available_robots",
    "example_robot_data_dir",
    "floating_robot_from_urdf",
    "friction_pyramid",
    "get_robot",
    "register_robot",
    "robot_from_mjcf",
    "robot_from_urdf",
]
