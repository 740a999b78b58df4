"""Your own robot: a :class:`~wbc.robots.Robot` from a URDF or an MJCF file, and a name for it.

:func:`robot_from_urdf` and :func:`robot_from_mjcf` apply the recipe the shipped robots use
(:mod:`wbc.robots._recipe`) to any fixed-base robot with revolute or prismatic joints:

* one description, read by both libraries: Pinocchio (the controller's
  :class:`~wbc.robots.RobotModel`) and MuJoCo (the simulated :class:`~wbc.robots.Plant`);
* mesh paths resolved: ``package://NAME/...`` looked up in ``package_dirs``, the URDF's
  folders and example-robot-data's ``share`` folder; relative paths against the file's folder;
* every link kept as a frame (no fusing of fixed links), a MuJoCo site on every task frame;
* locked joints (held at a given value) removed from both models;
* rigid-body parity: no armature, friction loss or joint force limit; viscous joint
  ``damping`` zero unless asked for (the controller's model has none);
* one unit-gain torque motor per joint, its range the model's torque limit;
* a MuJoCo timestep that divides the control step ``dt``.

:func:`register_robot` makes a builder available to :func:`~wbc.robots.get_robot` (and so to
the experiments' configs) by name.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np

from wbc.errors import FileFormatError, InvalidInputError, UnknownNameError
from wbc.robots import _icub
from wbc.robots._args import as_step
from wbc.robots._model import RobotModel
from wbc.robots._panda import robots_dir
from wbc.robots._pin import pin
from wbc.robots._recipe import add_motors, add_site, keep_frames, look_at, set_joint_dynamics
from wbc.robots._robot import _REGISTRY, Robot

__all__ = ["example_robot_data_dir", "register_robot", "robot_from_mjcf", "robot_from_urdf"]

#: Mesh formats MuJoCo reads.
MESH_FORMATS = (".stl", ".obj", ".msh")
#: [s] default largest MuJoCo integration step of a URDF robot.
TIMESTEP = 0.002
_GEOMETRY = ("collision", "none")

_PACKAGE_URI = re.compile(r'filename="package://([^/"]+)/([^"]*)"')
_FILE_URI = re.compile(r'filename="file://([^"]*)"')
_FILENAME = re.compile(r'filename="([^"]*)"')
_MESH_ELEMENT = re.compile(r"\s*<(visual|collision)\b[^>]*>.*?</\1>", re.S)
_GAZEBO = re.compile(r"\s*<gazebo\b.*?</gazebo>", re.S)


# ------------------------------------------------------------------------------- public


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data package (its URDFs, e.g.
    ``ur_description/urdf/ur5_robot.urdf``, ``xarm_description/urdf/xarm7.urdf``);
    :class:`~wbc.errors.FileFormatError` if the package is missing."""
    return robots_dir()


def robot_from_urdf(
    urdf: str | Path,
    *,
    name: str | None = None,
    ee_frames: str | Sequence[str] | None = None,
    task_frames: Sequence[str] = (),
    locked_joints: Mapping[str, float] | Sequence[str] | None = None,
    q_home=None,
    package_dirs: Sequence[str | Path] = (),
    geometry: str = "collision",
    repair_inertias: bool = False,
    timestep: float = TIMESTEP,
    dt: float | None = None,
    damping: float = 0.0,
    floor: float | None = 0.0,
    description: str | None = None,
) -> Robot:
    """A fixed-base robot from a URDF file, for the controller (Pinocchio) and the
    simulation (MuJoCo), built the way the shipped robots are.

    Parameters
    ----------
    urdf
        Path of the URDF file.
    name
        The robot's name (default: the URDF's ``<robot name=...>``).
    ee_frames
        End-effector frame(s), default first (default: the last link on the last joint).
    task_frames
        Further frames for tasks; each end effector and task frame gets a MuJoCo site.
    locked_joints
        Joints removed from both models: names (held at 0) or ``{name: value}`` [rad or m].
    q_home
        Home configuration (nq,) of the remaining joints (default: zero where that is within
        the limits, else the middle of the limits).
    package_dirs
        Folders in which ``package://NAME/...`` mesh URIs are looked up (``dir/NAME/...`` or
        a folder named ``NAME``), before the URDF's own folders and example-robot-data's.
    geometry
        ``"collision"``: the URDF's collision geometry in MuJoCo (visual meshes dropped);
        ``"none"``: no geometry at all (kinematics and dynamics only, no contacts).
    repair_inertias
        Raise every principal moment of inertia to that of a 1 cm solid sphere of the link's
        mass in both models (for URDFs with point masses, which MuJoCo rejects).
    timestep
        Largest MuJoCo integration step [s].
    dt
        The control step [s] the plant will run at: the timestep is then the largest
        ``dt / k`` (k whole) not above ``timestep``, so that ``robot.plant(dt)`` works.
    damping
        Viscous joint damping in MuJoCo [N m s/rad]; 0 (default) is the rigid body the
        controller's model describes, more is friction the controller does not know about.
    floor
        Height [m] of a floor plane in the scene; ``None``: no floor.
    description
        One paragraph on the robot (default: generated).

    Raises
    ------
    FileFormatError
        The file is missing or unreadable, a mesh cannot be found or read.
    UnknownNameError
        A locked joint or a frame the model does not have.
    InvalidInputError
        A joint with more than one coordinate (continuous, floating, planar: lock it), a bad
        option value.
    """
    path = _existing_file("urdf", urdf)
    geometry = _choice("geometry", geometry, _GEOMETRY)
    text = _urdf_text(path, package_dirs, geometry, bool(repair_inertias))
    try:
        full = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(path, f"Pinocchio cannot read the URDF: {exc}") from exc
    step = _timestep(timestep, dt)
    floor = None if floor is None else _real("floor", floor)
    robot_name = name if name is not None else (full.name or path.stem)

    def spec_factory(model: RobotModel, locked: dict[str, float]) -> mujoco.MjSpec:
        try:
            spec = mujoco.MjSpec.from_string(text)
        except ValueError as exc:
            raise FileFormatError(path, f"MuJoCo cannot read the URDF: {exc}") from exc
        spec.compiler.discardvisual = True
        # The URDF's inertias only: a link without <inertial> is massless, as in Pinocchio.
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        # Robot geoms collide with the environment, not with each other.
        for body in spec.bodies:
            for k, geom in enumerate(body.geoms):
                geom.name = f"{body.name}_geom{k}"
                geom.contype, geom.conaffinity = 1, 0
                geom.rgba = [0.92, 0.92, 0.92, 1.0]
        return spec

    return _assemble(
        source=path,
        kind="URDF",
        full=full,
        spec_factory=spec_factory,
        name=robot_name,
        ee_frames=ee_frames,
        task_frames=task_frames,
        locked_joints=locked_joints,
        q_home=q_home,
        timestep=step,
        damping=damping,
        floor=floor,
        description=description,
    )


def robot_from_mjcf(
    mjcf: str | Path,
    *,
    name: str | None = None,
    ee_frames: str | Sequence[str] | None = None,
    task_frames: Sequence[str] = (),
    locked_joints: Mapping[str, float] | Sequence[str] | None = None,
    q_home=None,
    timestep: float | None = None,
    dt: float | None = None,
    damping: float = 0.0,
    floor: float | None = None,
    description: str | None = None,
) -> Robot:
    """A fixed-base robot from an MJCF (MuJoCo XML) file; options as :func:`robot_from_urdf`.

    The scene is the file's (its geometry, contact settings, lights; meshes relative to the
    file); its actuators, equality constraints and keyframes are replaced by one torque motor
    per joint, and joint armature, friction loss and damping are zeroed (or set to
    ``damping``) in both models. Pinocchio reads the same file (``buildModelFromMJCF``).
    ``timestep`` defaults to the file's; ``floor`` (a plane at that height [m]) to none.
    Each joint must be a hinge or a slide with ``ref = 0``, alone in its body where locked at
    a non-zero value.
    """
    path = _existing_file("mjcf", mjcf)
    try:
        full = pin.buildModelFromMJCF(str(path))
        spec0 = mujoco.MjSpec.from_file(str(path))
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(path, f"cannot read the MJCF: {exc}") from exc
    # Rigid-body parity: Pinocchio's MJCF reader takes over armature and damping.
    full.armature = np.zeros(full.nv)
    full.damping = np.zeros(full.nv)
    step = _timestep(spec0.option.timestep if timestep is None else timestep, dt)
    floor = None if floor is None else _real("floor", floor)
    robot_name = name if name is not None else (spec0.modelname or path.stem)

    def spec_factory(model: RobotModel, locked: dict[str, float]) -> mujoco.MjSpec:
        spec = mujoco.MjSpec.from_file(str(path))
        for element in (*spec.actuators, *spec.equalities, *spec.keys):
            spec.delete(element)
        return spec

    return _assemble(
        source=path,
        kind="MJCF",
        full=full,
        spec_factory=spec_factory,
        name=robot_name,
        ee_frames=ee_frames,
        task_frames=task_frames,
        locked_joints=locked_joints,
        q_home=q_home,
        timestep=step,
        damping=damping,
        floor=floor,
        description=description,
    )


def register_robot(name: str, builder: Callable[..., Robot], *, replace: bool = False) -> None:
    """Make ``get_robot(name, **options)`` call ``builder(**options)``.

    ``builder``'s keyword-only parameters are the options :func:`~wbc.robots.get_robot`
    accepts (and checks); it must return a :class:`~wbc.robots.Robot`, whose ``name`` is
    then set to ``name``. Example::

        register_robot("ur5", lambda: robot_from_urdf("ur5.urdf", ee_frames="tool0"))
        robot = get_robot("ur5")         # and robot=ur5 in a config

    Raises
    ------
    InvalidInputError
        ``name`` is not a non-empty string, ``builder`` is not callable, or ``name`` is
        already registered and ``replace`` is false.
    """
    if not isinstance(name, str) or not name:
        raise InvalidInputError("name", f"expected a non-empty string, got {name!r}")
    if not callable(builder):
        raise InvalidInputError("builder", f"expected a callable, got {type(builder).__name__}")
    if name in _REGISTRY and not replace:
        raise InvalidInputError(
            "name", f"a robot {name!r} is already registered; pass replace=True to replace it"
        )

    @functools.wraps(builder)  # get_robot reads the options from builder's signature
    def checked(**options) -> Robot:
        robot = builder(**options)
        if not isinstance(robot, Robot):
            raise InvalidInputError(
                "builder", f"robot {name!r}: expected a Robot, got {type(robot).__name__}"
            )
        return robot if robot.name == name else dataclasses.replace(robot, name=name)

    _REGISTRY[name] = checked


# ------------------------------------------------------------------------------- the recipe


def _assemble(
    *,
    source: Path,
    kind: str,
    full: pin.Model,
    spec_factory: Callable[[RobotModel, dict[str, float]], mujoco.MjSpec],
    name: str,
    ee_frames,
    task_frames,
    locked_joints,
    q_home,
    timestep: float,
    damping: float,
    floor: float | None,
    description: str | None,
) -> Robot:
    damping = _real("damping", damping, minimum=0.0)
    locked = _locked(locked_joints, full)
    model = RobotModel(_reduce(full, locked), name=name)
    _check_joints(model, kind.lower())
    ee = _frames("ee_frames", ee_frames, model) or (_default_ee(model),)
    tasks = tuple(dict.fromkeys(ee + _frames("task_frames", task_frames, model)))
    home = _default_home(model) if q_home is None else q_home
    joint_names, tau_max = model.joint_names, model.tau_max
    pin_model = model.pin_model

    def build_spec() -> mujoco.MjSpec:
        spec = spec_factory(model, locked)
        spec.modelname = name
        keep_frames(spec)
        spec.option.timestep = timestep
        spec.visual.global_.offwidth = 1920
        spec.visual.global_.offheight = 1080
        _lock_in_mujoco(spec, locked, source)
        set_joint_dynamics(spec, damping)
        for frame in tasks:
            _site(spec, pin_model, frame, source)
        add_motors(spec, joint_names, tau_max)
        _scene(spec, pin_model, np.asarray(home, dtype=float), ee[0], floor)
        return spec

    robot = Robot(
        name=name,
        model=model,
        ee_frames=ee,
        task_frames=tasks,
        q_home=home,
        description=description
        or f"{name} from the {kind} {source.name} ({model.nv} joints"
        + (f", {len(locked)} locked" if locked else "")
        + f"), base fixed at the origin, gravity along -z; MuJoCo timestep {timestep:g} s.",
        _spec_factory=build_spec,
    )
    try:
        build_spec().compile()  # fail here, with the file named, not at the first plant
    except ValueError as exc:
        hint = " (try repair_inertias=True)" if "mass and inertia" in str(exc) else ""
        raise FileFormatError(source, f"MuJoCo cannot compile the robot: {exc}{hint}") from exc
    return robot


def _existing_file(param: str, value) -> Path:
    if not isinstance(value, str | Path):
        raise InvalidInputError(param, f"expected a file path, got {type(value).__name__}")
    path = Path(value).expanduser().resolve()
    if not path.is_file():
        raise FileFormatError(path, "no such file")
    return path


def _real(param: str, value, minimum: float | None = None) -> float:
    """A finite real number (not a bool or a string), at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(param, f"expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (minimum is not None and v < minimum):
        lo = "" if minimum is None else f" >= {minimum}"
        raise InvalidInputError(param, f"expected a finite number{lo}, got {v}")
    return v


def _choice(param: str, value, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise UnknownNameError(param, str(value), list(choices))
    return value


def _timestep(timestep, dt) -> float:
    """The largest ``dt / k`` not above ``timestep`` (``timestep`` itself without ``dt``)."""
    step = as_step("timestep", timestep)
    if dt is None:
        return step
    dt = as_step("dt", dt)
    k = max(1, math.ceil(dt / step * (1.0 - 1e-12)))
    return dt / k


def _package_roots(path: Path, package_dirs) -> list[Path]:
    roots = []
    for d in package_dirs:
        if not isinstance(d, str | Path):
            raise InvalidInputError("package_dirs", f"expected folder paths, got {d!r}")
        roots.append(Path(d).expanduser().resolve())
    roots += list(path.parents)
    try:
        roots.append(robots_dir().parent.parent)  # .../share, holding example-robot-data
    except FileFormatError:
        pass
    return roots


def _resolve_package(pkg: str, rest: str, roots: list[Path], source: Path) -> str:
    for root in roots:
        for base in (root / pkg, root if root.name == pkg else None):
            if base is not None and (base / rest).is_file():
                return str(base / rest)
    raise FileFormatError(
        source,
        f"mesh package://{pkg}/{rest} not found: looked in {[str(r) for r in roots]} "
        "(pass package_dirs=[the folder holding the package])",
    )


def _urdf_text(path: Path, package_dirs, geometry: str, repair: bool) -> str:
    """The URDF both models read: meshes as absolute paths (or no geometry), no Gazebo
    blocks, inertias repaired if asked."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(path, f"cannot read the URDF: {exc}") from exc
    text = _GAZEBO.sub("", text)
    if geometry == "none":
        text = _MESH_ELEMENT.sub("", text)
    else:
        # MuJoCo shows the collision geometry; the visual elements (often COLLADA, which it
        # cannot read) go.
        text = re.sub(r"\s*<visual\b[^>]*>.*?</visual>", "", text, flags=re.S)
        roots = _package_roots(path, package_dirs)
        text = _PACKAGE_URI.sub(
            lambda m: f'filename="{_resolve_package(m[1], m[2], roots, path)}"', text
        )
        text = _FILE_URI.sub(lambda m: f'filename="{m[1]}"', text)

        def absolute(m: re.Match) -> str:
            mesh = Path(m[1]) if Path(m[1]).is_absolute() else path.parent / m[1]
            if not mesh.is_file():
                raise FileFormatError(path, f"mesh {m[1]!r} not found ({mesh})")
            if mesh.suffix.lower() not in MESH_FORMATS:
                raise FileFormatError(
                    path,
                    f"MuJoCo cannot read the mesh {mesh.name} (it reads {MESH_FORMATS}); "
                    'convert it, or pass geometry="none"',
                )
            return f'filename="{mesh}"'

        text = _FILENAME.sub(absolute, text)
    if repair:
        text = _icub._LINK.sub(lambda m: _icub._repair_link(m, []), text)
    return text


def _locked(locked_joints, full: pin.Model) -> dict[str, float]:
    if locked_joints is None:
        return {}
    if isinstance(locked_joints, str):
        locked_joints = [locked_joints]
    if isinstance(locked_joints, Mapping):
        items = list(locked_joints.items())
    else:
        items = [(j, 0.0) for j in locked_joints]
    known = list(full.names)[1:]
    out: dict[str, float] = {}
    for joint, value in items:
        if joint not in known:
            raise UnknownNameError("locked_joints", str(joint), known)
        v = float(value)
        if not math.isfinite(v):
            raise InvalidInputError("locked_joints", f"{joint}: expected a finite value, got {v}")
        out[joint] = v
    return out


def _reduce(full: pin.Model, locked: dict[str, float]) -> pin.Model:
    if not locked:
        return full
    q = pin.neutral(full)
    for joint, value in locked.items():
        jm = full.joints[full.getJointId(joint)]
        if jm.nq == 1:
            q[jm.idx_q] = value
        elif jm.nq == 2 and jm.nv == 1:  # a continuous joint: (cos, sin) of the angle
            q[jm.idx_q : jm.idx_q + 2] = math.cos(value), math.sin(value)
        else:
            raise InvalidInputError("locked_joints", f"{joint}: only 1-DoF joints can be locked")
    reduced = pin.buildReducedModel(full, [full.getJointId(j) for j in locked], q)
    reduced.name = full.name
    return reduced


def _check_joints(model: RobotModel, param: str) -> None:
    pm = model.pin_model
    for i in range(1, pm.njoints):
        jm = pm.joints[i]
        if jm.nq != 1 or jm.nv != 1:
            raise InvalidInputError(
                param,
                f"joint {pm.names[i]!r} ({jm.shortname()}) has nq = {jm.nq}, nv = {jm.nv}: only "
                "revolute and prismatic joints are supported; lock it (locked_joints) or "
                "give it limits",
            )


def _frames(param: str, frames, model: RobotModel) -> tuple[str, ...]:
    if frames is None:
        return ()
    if isinstance(frames, str):
        frames = [frames]
    out = tuple(frames)
    for f in out:
        if not isinstance(f, str):
            raise InvalidInputError(param, f"expected frame names, got {f!r}")
        model.frame_id(f)  # UnknownNameError listing the frames
    return out


def _default_ee(model: RobotModel) -> str:
    """The last link (body frame) attached to the last joint."""
    pm = model.pin_model
    last = pm.njoints - 1
    bodies = [f.name for f in pm.frames if f.type == pin.FrameType.BODY and f.parentJoint == last]
    return bodies[-1] if bodies else pm.frames[-1].name


def _default_home(model: RobotModel) -> np.ndarray:
    q = model.neutral()
    lo, hi = model.q_min, model.q_max
    outside = (q < lo) | (q > hi)
    q[outside] = 0.5 * (lo[outside] + hi[outside])
    return q


def _body_of(spec: mujoco.MjSpec, name: str):
    body = spec.body(name)
    return body if body is not None and name != "world" else None


def _site(spec: mujoco.MjSpec, pm: pin.Model, frame: str, source: Path) -> None:
    """A site named ``frame`` where the Pinocchio frame is: on the MuJoCo body of that name,
    or on a body moved by the same joint, at the constant placement between the two. A site
    of the file's own (an MJCF site, which Pinocchio reads as a frame) is kept as it is."""
    if spec.site(frame) is not None:
        return
    body = _body_of(spec, frame)
    if body is not None:
        add_site(body, frame)
        return
    f = pm.frames[pm.getFrameId(frame)]
    for other in pm.frames:
        b = _body_of(spec, other.name) if other.parentJoint == f.parentJoint else None
        if b is not None and other.type == pin.FrameType.BODY:
            rel = other.placement.actInv(f.placement)
            quat = pin.Quaternion(rel.rotation).coeffs()  # (x, y, z, w)
            add_site(b, frame, rel.translation, [quat[3], quat[0], quat[1], quat[2]])
            return
    if f.parentJoint == 0:
        quat = pin.Quaternion(f.placement.rotation).coeffs()
        add_site(spec.worldbody, frame, f.placement.translation, [quat[3], *quat[:3]])
        return
    raise FileFormatError(source, f"frame {frame!r} has no MuJoCo body to carry its site")


def _lock_in_mujoco(spec: mujoco.MjSpec, locked: dict[str, float], source: Path) -> None:
    """Delete the locked joints; a joint locked at a non-zero value first moves its body to
    where the joint puts it (a rotation about the joint's axis through its anchor, or a
    translation along it)."""
    if not locked:
        return
    moved = {j: v for j, v in locked.items() if v != 0.0}
    compiled = spec.compile() if moved else None
    for joint_name, value in locked.items():
        joint = spec.joint(joint_name)
        if joint is None:
            raise FileFormatError(source, f"MuJoCo has no joint {joint_name!r}")
        if joint_name in moved:
            _move_body(joint, compiled, value, source)
        spec.delete(joint)


def _move_body(joint, compiled: mujoco.MjModel, value: float, source: Path) -> None:
    jnt = compiled.joint(joint.name)
    b = int(jnt.bodyid[0])
    if compiled.body_jntnum[b] != 1:
        raise InvalidInputError(
            "locked_joints",
            f"{joint.name}: a joint that shares its body with others can only be locked at 0",
        )
    if compiled.qpos0[jnt.qposadr[0]] != 0.0:
        raise FileFormatError(source, f"joint {joint.name!r} has ref != 0 (unsupported)")
    body = joint.parent
    R0 = np.zeros(9)
    mujoco.mju_quat2Mat(R0, compiled.body_quat[b])
    R0 = R0.reshape(3, 3)
    pos0, quat0 = compiled.body_pos[b].copy(), compiled.body_quat[b].copy()
    anchor, axis = compiled.jnt_pos[jnt.id].copy(), compiled.jnt_axis[jnt.id].copy()
    if int(compiled.jnt_type[jnt.id]) == int(mujoco.mjtJoint.mjJNT_HINGE):
        dq = np.zeros(4)
        mujoco.mju_axisAngle2Quat(dq, axis, value)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, dq)
        pos = pos0 + R0 @ (anchor - R.reshape(3, 3) @ anchor)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, quat0, dq)
    else:  # slide
        pos, quat = pos0 + R0 @ (axis * value), quat0
    body.pos = pos
    body.quat = quat
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def _scene(spec: mujoco.MjSpec, pm: pin.Model, q_home: np.ndarray, ee: str, floor) -> None:
    """A floor (if asked), a light and two cameras looking at the robot at home."""
    world = spec.worldbody
    if floor is not None:
        world.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[4.0, 4.0, 0.1],
            pos=[0.0, 0.0, floor],
            rgba=[0.55, 0.6, 0.65, 1.0],
            contype=0,
            conaffinity=1,
        )
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q_home)
    tip = np.array(data.oMf[pm.getFrameId(ee)].translation)
    target = 0.5 * tip
    reach = max(0.5, float(np.linalg.norm(tip)))
    world.add_light(name="top", pos=[target[0], target[1], target[2] + 3.0], dir=[0, 0, -1.0])
    for cam, direction in (("front", [2.0, 0.6, 0.9]), ("side", [0.2, 2.2, 0.7])):
        p = target + reach * np.array(direction)
        world.add_camera(name=cam, pos=p, quat=look_at(p, target), fovy=45)
