"""Franka Emika Panda from example-robot-data, for Pinocchio and MuJoCo.

Both models are read from the same URDF (``panda_description/urdf/panda.urdf``). The two
finger joints are locked closed (q = 0): Pinocchio's ``buildReducedModel`` merges the fingers
into ``panda_joint7``'s body; in MuJoCo the finger joints (and the mimic equality that couples
them) are deleted, which welds the finger bodies to the hand. The robot's base
(``panda_link0``) is at the world origin, standing on a table whose top is the plane z = 0.
"""

from __future__ import annotations

import math
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np

from wbc.errors import FileFormatError
from wbc.robots._pin import pin
from wbc.robots._recipe import add_motors, add_site, keep_frames, look_at, set_joint_dynamics

FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
EE_FRAME = "panda_hand_tcp"
TASK_FRAMES = ("panda_hand_tcp", "panda_hand", "panda_link8")
Q_HOME = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])

TABLE_HEIGHT = 0.8  # [m], the floor is at z = -TABLE_HEIGHT
TABLE_HALF_SIZE = (0.6, 0.7)  # [m], half extents in x and y of the table top
TABLE_CENTER = (0.35, 0.0)  # [m], the robot base is at the origin, near the back edge
TIMESTEP = 0.002  # [s], MuJoCo integration step

_PACKAGE = "package://example-robot-data/robots/"
_URDF = "panda_description/urdf/panda.urdf"


def robots_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data package."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise FileFormatError(
            "example-robot-data", "the package is not installed (pip install example-robot-data)"
        ) from exc
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def urdf_path() -> Path:
    """Path of the Panda URDF; :class:`~wbc.errors.FileFormatError` if it is missing."""
    path = robots_dir() / _URDF
    if not path.is_file():
        raise FileFormatError(path, "the Panda URDF of example-robot-data is missing")
    return path


def build_pinocchio() -> pin.Model:
    """The 7-DoF Pinocchio model (fingers locked closed)."""
    path = urdf_path()
    try:
        full = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(path, f"Pinocchio cannot read the URDF: {exc}") from exc
    lock = [full.getJointId(name) for name in FINGER_JOINTS]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    model.name = "panda"
    return model


def build_spec(joint_names: tuple[str, ...], tau_max: np.ndarray) -> mujoco.MjSpec:
    """The MuJoCo scene: the Panda from its URDF on a table, torque motors, task sites.

    ``joint_names`` and ``tau_max`` [N m] (the controller model's) give the motors and
    their ``ctrlrange``.
    """
    path = urdf_path()
    text = path.read_text()
    # MuJoCo does not resolve package:// URIs; point them at the installed files. The visual
    # meshes (.dae) are discarded (MuJoCo cannot read COLLADA); the collision meshes (.stl)
    # are used for both collision and display.
    text = text.replace(_PACKAGE, str(robots_dir()) + "/")
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise FileFormatError(path, f"MuJoCo cannot read the URDF: {exc}") from exc
    spec.modelname = "panda"
    spec.compiler.discardvisual = True
    # Keep the URDF's fixed links (panda_link8, panda_hand, panda_hand_tcp, the fingers) as
    # bodies, so that their frames exist in MuJoCo independently of Pinocchio.
    keep_frames(spec)
    spec.option.timestep = TIMESTEP
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080

    # Lock the fingers: without their joints (and the mimic equality) they are welded to
    # the hand at q = 0, as in Pinocchio's reduced model.
    for name in FINGER_JOINTS:
        spec.delete(spec.joint(name))
    for eq in list(spec.equalities):
        spec.delete(eq)
    # Rigid-body parity with Pinocchio: no joint damping (the URDF's 0.003 N m s/rad),
    # friction loss or armature.
    set_joint_dynamics(spec)

    # Robot geoms collide with the environment, not with each other.
    for body in spec.bodies:
        for k, geom in enumerate(body.geoms):
            geom.name = f"{body.name}_geom{k}"
            geom.contype = 1
            geom.conaffinity = 0
            finger = "finger" in body.name
            geom.rgba = [0.25, 0.25, 0.25, 1.0] if finger else [0.92, 0.92, 0.92, 1.0]
    for frame in TASK_FRAMES:
        add_site(spec.body(frame), frame)
    add_motors(spec, joint_names, tau_max)

    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[4.0, 4.0, 0.1],
        pos=[0.0, 0.0, -TABLE_HEIGHT],
        rgba=[0.55, 0.6, 0.65, 1.0],
        contype=0,
        conaffinity=1,
    )
    hx, hy = TABLE_HALF_SIZE
    cx, cy = TABLE_CENTER
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, 0.5 * TABLE_HEIGHT],
        pos=[cx, cy, -0.5 * TABLE_HEIGHT],
        rgba=[0.6, 0.45, 0.3, 1.0],
        contype=0,
        conaffinity=1,
    )
    world.add_light(name="top", pos=[0.5, 0.0, 3.0], dir=[0.0, 0.0, -1.0])
    for name, pos in (("front", [2.0, 0.6, 0.9]), ("side", [0.4, 2.2, 0.7])):
        p = np.array(pos)
        world.add_camera(name=name, pos=p, quat=look_at(p, np.array([0.3, 0.0, 0.35])), fovy=45)
    return spec
