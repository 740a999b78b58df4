"""The iCub humanoid from example-robot-data, for Pinocchio and MuJoCo.

Both models are read from the same, rewritten URDF text
(``icub_description/robots/icub.urdf``, see :func:`urdf_text`):

* the mesh elements (``<visual>``, ``<collision>``: COLLADA files MuJoCo cannot read) and the
  Gazebo sensor blocks are removed;
* every inertia whose smallest principal moment is below that of a solid sphere of the
  link's mass and radius :data:`MIN_RADIUS` is repaired (its principal moments are raised to
  that floor, the principal axes kept): the URDF has point masses (zero inertia, e.g. the
  head, ``root_link``, the wrists) and inertias that are not positive definite by round-off
  (``l_ankle_2``, ``r_upper_leg``, ...), which MuJoCo rejects. Both models read the repaired
  numbers, so they agree;
* a fixed root link ``ground`` is added, with the robot's ``base_link`` (= ``root_link``, the
  hip) at height :data:`HIP_HEIGHT` and turned by pi about z, so that the robot stands with
  its soles on the floor (z = 0) and faces +x (the URDF's root frame has x backward).

The base is fixed at the hip. The legs and the neck are locked at q = 0 (Pinocchio's
``buildReducedModel`` merges them into their parents; in MuJoCo their joints are deleted,
which welds the bodies), leaving 17 joints: the torso (3) and both arms (7 each).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import mujoco
import numpy as np

from wbc.errors import FileFormatError
from wbc.robots._panda import robots_dir
from wbc.robots._pin import pin
from wbc.robots._recipe import add_motors, add_site, keep_frames, look_at, set_joint_dynamics

_URDF = "icub_description/robots/icub.urdf"

LEG_JOINTS = tuple(
    f"{s}_{j}"
    for s in ("l", "r")
    for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
)
NECK_JOINTS = ("neck_pitch", "neck_roll", "neck_yaw")
LOCKED_JOINTS = LEG_JOINTS + NECK_JOINTS
TORSO_JOINTS = ("torso_pitch", "torso_roll", "torso_yaw")
ARM_JOINTS = (
    "shoulder_pitch",
    "shoulder_roll",
    "shoulder_yaw",
    "elbow",
    "wrist_prosup",
    "wrist_pitch",
    "wrist_yaw",
)
LEFT_ARM = tuple(f"l_{j}" for j in ARM_JOINTS)
RIGHT_ARM = tuple(f"r_{j}" for j in ARM_JOINTS)

#: End effectors: the URDF's palm frames, 6.25 cm along the hand from the wrist, on the palm
#: surface of the hand's collision box.
EE_FRAMES = ("l_gripper", "r_gripper")
HIP_FRAME = "hip"
TASK_FRAMES = EE_FRAMES + ("l_hand", "r_hand", HIP_FRAME, "chest")

#: [m] height of the hip (``root_link``) above the floor: the soles are at z = 0 at q = 0.
HIP_HEIGHT = 0.5975
#: [m] radius of the solid sphere whose inertia (2/5 m r^2) is the floor of every principal
#: moment of inertia.
MIN_RADIUS = 0.01

#: Home pose: torso upright, upper arms slightly forward and out, elbows bent 90 degrees.
_ARM_HOME = (-0.5, 0.4, 0.0, math.pi / 2, 0.0, 0.0, 0.0)
Q_HOME = np.array((0.0, 0.0, 0.0) + _ARM_HOME + _ARM_HOME)

TIMESTEP = 0.001  # [s], MuJoCo integration step

# The table of the scene: in front of the robot, its top below the hands' reach.
TABLE_HEIGHT = 0.55  # [m] height of the table top above the floor
TABLE_HALF_SIZE = (0.2, 0.4)  # [m] half extents in x and y of the table top
TABLE_CENTER = (0.42, 0.0)  # [m] centre of the table top in x and y

# Collision capsules [m] per body: radius; from the body origin to each child's origin.
_CAPSULE_RADIUS = {
    "torso_2": 0.045,
    "chest": 0.05,
    "shoulder_3": 0.028,
    "upper_arm": 0.028,
    "elbow_1": 0.026,
    "forearm": 0.024,
    "hip_1": 0.04,
    "upper_leg": 0.04,
    "lower_leg": 0.035,
}
# The hand: a box [m] (half extents along the hand, across it, thickness) in the hand frame,
# whose palm face contains the gripper frame.
_HAND_HALF = (0.045, 0.028, 0.016)


def urdf_path():
    """Path of the iCub URDF; :class:`~wbc.errors.FileFormatError` if it is missing."""
    path = robots_dir() / _URDF
    if not path.is_file():
        raise FileFormatError(path, "the iCub URDF of example-robot-data is missing")
    return path


def _inertia_floor(mass: float) -> float:
    return 0.4 * mass * MIN_RADIUS**2


def repair_inertia(mass: float, inertia: np.ndarray) -> np.ndarray:
    """The inertia (3, 3) [kg m^2] about the centre of mass with every principal moment
    raised to at least ``2/5 mass MIN_RADIUS^2`` (the principal axes kept).

    The result is positive definite and satisfies the triangle inequality whenever the
    input's principal moments do (raising the smaller moments keeps ``A + B >= C``); where
    the input is numerically zero it becomes the floor times the identity.
    """
    floor = _inertia_floor(mass)
    inertia = 0.5 * (inertia + inertia.T)
    if np.abs(inertia).max() < floor:
        return np.eye(3) * floor
    e, R = np.linalg.eigh(inertia)
    if e.min() >= floor:
        return inertia
    e_new = np.maximum(e, floor)
    # A + B >= C for the sorted moments, raising the two smaller ones if needed.
    if e_new[0] + e_new[1] < e_new[2]:
        e_new[:2] = np.maximum(e_new[:2], 0.5 * e_new[2])
    return R @ np.diag(e_new) @ R.T


_LINK = re.compile(r'<link name="([^"]+)">(.*?)</link>', re.S)
_ATTR = re.compile(r'(\w+)="([^"]+)"')


def _repair_link(match: re.Match, repaired: list[str]) -> str:
    text = match.group(0)
    mass_m = re.search(r'<mass value="([^"]+)"', text)
    inertia_m = re.search(r"<inertia ([^/]*)/>", text)
    if mass_m is None or inertia_m is None or float(mass_m.group(1)) <= 0.0:
        return text
    mass = float(mass_m.group(1))
    a = {k: float(v) for k, v in _ATTR.findall(inertia_m.group(1))}
    inertia = np.array(
        [
            [a["ixx"], a["ixy"], a["ixz"]],
            [a["ixy"], a["iyy"], a["iyz"]],
            [a["ixz"], a["iyz"], a["izz"]],
        ]
    )
    fixed = repair_inertia(mass, inertia)
    if np.array_equal(fixed, inertia):
        return text
    repaired.append(match.group(1))
    f = [repr(float(x)) for x in (fixed[0, 0], fixed[0, 1], fixed[0, 2])]
    f += [repr(float(x)) for x in (fixed[1, 1], fixed[1, 2], fixed[2, 2])]
    new = (
        f'<inertia ixx="{f[0]}" ixy="{f[1]}" ixz="{f[2]}" iyy="{f[3]}" iyz="{f[4]}" izz="{f[5]}" />'
    )
    return text[: inertia_m.start()] + new + text[inertia_m.end() :]


@lru_cache(maxsize=1)
def _urdf_text() -> tuple[str, tuple[str, ...]]:
    text, repaired = _urdf_floating()
    head = '<robot name="iCub">'
    ground = (
        f'{head}\n    <link name="ground" />\n'
        '    <joint name="ground_joint" type="fixed">\n'
        f'        <origin xyz="0 0 {HIP_HEIGHT!r}" rpy="0 0 {math.pi!r}" />\n'
        '        <parent link="ground" />\n        <child link="base_link" />\n'
        "    </joint>"
    )
    return text.replace(head, ground, 1), repaired


@lru_cache(maxsize=1)
def _urdf_floating() -> tuple[str, tuple[str, ...]]:
    """The rewritten URDF without the ``ground`` link: its root is ``base_link``."""
    path = urdf_path()
    text = path.read_text()
    text = re.sub(r"\s*<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(r"\s*<collision>.*?</collision>", "", text, flags=re.S)
    text = re.sub(r"\s*<gazebo.*?</gazebo>", "", text, flags=re.S)
    repaired: list[str] = []
    text = _LINK.sub(lambda m: _repair_link(m, repaired), text)
    head = '<robot name="iCub">'
    if head not in text:
        raise FileFormatError(path, f"expected {head!r} in the iCub URDF")
    return text, tuple(repaired)


def urdf_text() -> str:
    """The rewritten URDF that both models are built from (see the module docstring)."""
    return _urdf_text()[0]


def repaired_links() -> tuple[str, ...]:
    """Names of the links whose inertia :func:`urdf_text` repaired."""
    return _urdf_text()[1]


def build_pinocchio() -> pin.Model:
    """The 17-DoF Pinocchio model: torso and arms; legs and neck locked at q = 0; a frame
    ``"hip"`` at the origin of ``root_link``."""
    try:
        full = pin.buildModelFromXML(urdf_text())
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(urdf_path(), f"Pinocchio cannot read the URDF: {exc}") from exc
    lock = [full.getJointId(name) for name in LOCKED_JOINTS]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    model.name = "icub"
    root = model.getFrameId("root_link")
    frame = model.frames[root]
    model.addFrame(
        pin.Frame(HIP_FRAME, frame.parentJoint, root, frame.placement, pin.FrameType.OP_FRAME)
    )
    return model


def _capsule_radius(body: str) -> float | None:
    for key, radius in _CAPSULE_RADIUS.items():
        if body == key or body.endswith("_" + key):
            return radius
    return None


def build_spec(
    joint_names: tuple[str, ...],
    tau_max: np.ndarray,
    *,
    floating: bool = False,
    task_frames: tuple[str, ...] = TASK_FRAMES,
) -> mujoco.MjSpec:
    """The MuJoCo scene: the iCub from the rewritten URDF, primitive geometry, torque motors,
    task sites, a floor and a table in front of the robot.

    ``joint_names`` and ``tau_max`` [N m] (the controller model's) give the motors and their
    ``ctrlrange``. ``floating=True`` (the standing iCub, :mod:`wbc.robots._icub_standing`):
    the URDF without ``ground`` (its root ``base_link`` then gets a free joint from the
    caller), only the neck locked, and the legs colliding with the environment.
    """
    text = _urdf_floating()[0] if floating else urdf_text()
    locked = NECK_JOINTS if floating else LOCKED_JOINTS
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise FileFormatError(urdf_path(), f"MuJoCo cannot read the URDF: {exc}") from exc
    spec.modelname = "icub"
    # Keep the URDF's fixed links (hands' gripper frames, chest, root_link, ...) as bodies.
    keep_frames(spec)
    # The masses and inertias are the URDF's (repaired); the geoms added below carry none.
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = TIMESTEP
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080

    for name in locked:
        spec.delete(spec.joint(name))
    # Rigid-body parity with Pinocchio: no joint damping (the URDF's 1 N m s/rad), friction
    # loss, armature, or joint-level force limits (the motors' ctrlrange limits the torque).
    set_joint_dynamics(spec)

    # Primitive geometry: capsules along the links, boxes for the hands. Robot geoms collide
    # with the environment (conaffinity = 1), not with each other; the legs and the head are
    # for display only.
    white, dark = [0.92, 0.92, 0.92, 1.0], [0.3, 0.3, 0.3, 1.0]
    for body in spec.bodies:
        name = body.name
        radius = _capsule_radius(name)
        leg = name.startswith(("l_", "r_")) and any(k in name for k in ("hip", "leg"))
        if radius is not None:
            for child in body.bodies:
                p = np.array(child.pos, dtype=float)
                if np.linalg.norm(p) < 0.02:
                    continue
                body.add_geom(
                    name=f"{name}_to_{child.name}",
                    type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    size=[radius, 0.0, 0.0],
                    fromto=np.concatenate([np.zeros(3), p]),
                    rgba=dark if leg else white,
                    contype=0 if leg and not floating else 1,
                    conaffinity=0,
                )
    for side in ("l", "r"):
        hx, hy, hz = _HAND_HALF
        spec.body(f"{side}_hand").add_geom(
            name=f"{side}_hand_palm",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[hx, hy, hz],
            # The gripper frame, (0.0625, 0, -0.016) (left) or (0.0625, 0, 0.016) (right) in
            # the hand frame, lies on a face of the box.
            pos=[0.0625 - hx + 0.01, 0.0, 0.0],
            rgba=white,
            contype=1,
            conaffinity=0,
        )
    spec.body("chest").add_geom(
        name="head",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.06, 0.0, 0.0],
        pos=[0.0, 0.28, 0.0],
        rgba=white,
        contype=0,
        conaffinity=0,
    )
    for frame in task_frames:
        add_site(spec.body("root_link" if frame == HIP_FRAME else frame), frame)
    add_motors(spec, joint_names, tau_max)

    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[4.0, 4.0, 0.1],
        pos=[0.0, 0.0, -0.001],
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
        pos=[cx, cy, 0.5 * TABLE_HEIGHT],
        rgba=[0.6, 0.45, 0.3, 1.0],
        contype=0,
        conaffinity=1,
    )
    world.add_light(name="top", pos=[0.5, 0.0, 3.0], dir=[0.0, 0.0, -1.0])
    look = np.array([0.25, 0.0, 0.55])
    for name, pos in (("front", [1.4, 0.7, 1.1]), ("side", [0.3, 1.5, 0.8])):
        p = np.array(pos)
        world.add_camera(name=name, pos=p, quat=look_at(p, look), fovy=45)
    return spec
