"""A floating-base robot from a URDF file: the builder's recipe with a free-flyer root.

:func:`floating_robot_from_urdf` reads one URDF text in both libraries (mesh paths resolved
and visual meshes dropped as :func:`~wbc.robots.robot_from_urdf` does), puts a free flyer on
the URDF's root link (Pinocchio ``JointModelFreeFlyer``, MuJoCo ``freejoint``, both named
``root_joint``), gives every other joint a torque motor and adds named contact points (frames
in Pinocchio, sites in MuJoCo). The shipped ``g1`` (Unitree G1, 29 actuated joints) is built
with it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np

from wbc.errors import FileFormatError, InvalidInputError
from wbc.robots import _builder
from wbc.robots._floating import ROOT_JOINT, FloatingBaseModel
from wbc.robots._panda import robots_dir
from wbc.robots._pin import pin
from wbc.robots._recipe import add_motors, add_site, keep_frames, set_joint_dynamics
from wbc.robots._robot import Robot

__all__ = ["floating_robot_from_urdf"]


def floating_robot_from_urdf(
    urdf: str | Path,
    *,
    name: str | None = None,
    ee_frames: str | Sequence[str] | None = None,
    task_frames: Sequence[str] = (),
    contact_points: Mapping[str, Sequence[tuple[str, str, Sequence[float]]]] | None = None,
    q_home=None,
    package_dirs: Sequence[str | Path] = (),
    repair_inertias: bool = False,
    timestep: float = _builder.TIMESTEP,
    dt: float | None = None,
    floor: float = 0.0,
    description: str | None = None,
) -> Robot:
    """A floating-base robot from a URDF whose root link is the base.

    Parameters
    ----------
    urdf
        Path of the URDF (without a ``world`` link: its root link becomes the free body).
    name, ee_frames, task_frames, package_dirs, repair_inertias, timestep, dt, description
        As for :func:`~wbc.robots.robot_from_urdf`.
    contact_points
        Contact surfaces: ``{surface: [(point_name, link, (x, y, z)), ...]}``, each point a
        position [m] in a link's frame; each becomes a Pinocchio frame and a MuJoCo site of
        its name, and ``robot.contact_frames[surface]`` lists them.
    q_home
        Home configuration (nq,) (base position, quaternion (x, y, z, w), joints). Default:
        the joints at zero (or mid-range where zero is outside the limits), the base upright
        at the height that puts the lowest contact point on the floor.
    floor
        Height [m] of the floor plane.

    Raises
    ------
    FileFormatError, UnknownNameError, InvalidInputError
        As for :func:`~wbc.robots.robot_from_urdf`; a joint other than the root with more
        than one coordinate.
    """
    path = _builder._existing_file("urdf", urdf)
    text = _builder._urdf_text(path, package_dirs, "collision", bool(repair_inertias))
    try:
        pm = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(path, f"Pinocchio cannot read the URDF: {exc}") from exc
    step = _builder._timestep(timestep, dt)
    floor = _builder._real("floor", floor)
    robot_name = name if name is not None else (pm.name or path.stem)
    root_link = next(
        f.name for f in pm.frames if f.type == pin.FrameType.BODY and f.parentJoint == 1
    )
    surfaces: dict[str, tuple[str, ...]] = {}
    points: list[tuple[str, str, np.ndarray]] = []
    for surface, entries in dict(contact_points or {}).items():
        names = []
        for point, link, offset in entries:
            if not pm.existFrame(link):
                raise InvalidInputError("contact_points", f"{surface}: no link {link!r}")
            fid = pm.getFrameId(link)
            parent = pm.frames[fid]
            offset = np.asarray(offset, dtype=float)
            placement = parent.placement * pin.SE3(np.eye(3), offset)
            pm.addFrame(
                pin.Frame(point, parent.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
            )
            names.append(point)
            points.append((point, link, offset))
        surfaces[str(surface)] = tuple(names)
    model = FloatingBaseModel(pm, name=robot_name)
    ee = _builder._frames("ee_frames", ee_frames, model) or (_builder._default_ee(model),)
    tasks = tuple(dict.fromkeys(ee + _builder._frames("task_frames", task_frames, model)))
    home = _default_home(model, points, floor) if q_home is None else np.asarray(q_home, float)
    joint_names, tau_max = model.actuated_joint_names, model.tau_max[model.n_base :]

    def build_spec() -> mujoco.MjSpec:
        try:
            spec = mujoco.MjSpec.from_string(text)
        except ValueError as exc:
            raise FileFormatError(path, f"MuJoCo cannot read the URDF: {exc}") from exc
        spec.compiler.discardvisual = True
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        for body in spec.bodies:
            for k, geom in enumerate(body.geoms):
                geom.name = f"{body.name}_geom{k}"
                geom.contype, geom.conaffinity = 1, 0
                geom.rgba = [0.92, 0.92, 0.92, 1.0]
        spec.modelname = robot_name
        keep_frames(spec)
        spec.option.timestep = step
        spec.visual.global_.offwidth = 1920
        spec.visual.global_.offheight = 1080
        spec.body(root_link).add_freejoint(name=ROOT_JOINT)
        set_joint_dynamics(spec)
        for frame in tasks:
            _builder._site(spec, model.pin_model, frame, path)
        for point, link, offset in points:
            add_site(spec.body(link), point, offset)
        add_motors(spec, joint_names, tau_max)
        _builder._scene(spec, model.pin_model, home, ee[0], floor)
        return spec

    robot = Robot(
        name=robot_name,
        model=model,
        ee_frames=ee,
        task_frames=tasks,
        q_home=home,
        description=description
        or f"{robot_name} from the URDF {path.name}: floating base, {model.na} actuated "
        f"joints, on a floor at z = {floor} m; MuJoCo timestep {step:g} s.",
        _spec_factory=build_spec,
        contact_frames=surfaces,
    )
    try:
        build_spec().compile()
    except ValueError as exc:
        hint = " (try repair_inertias=True)" if "mass and inertia" in str(exc) else ""
        raise FileFormatError(path, f"MuJoCo cannot compile the robot: {exc}{hint}") from exc
    return robot


def _default_home(model: FloatingBaseModel, points, floor: float) -> np.ndarray:
    q = model.neutral()
    lo, hi = model.q_min[7:], model.q_max[7:]
    joints = q[7:]
    outside = (joints < lo) | (joints > hi)
    joints[outside] = 0.5 * (lo[outside] + hi[outside])
    pm = model.pin_model
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q)
    if points:
        lowest = min(data.oMf[pm.getFrameId(p)].translation[2] for p, _, _ in points)
        q[2] = floor - lowest
    else:
        q[2] = floor + 1.0
    return q


# ------------------------------------------------------------------------------- G1

_G1_URDF = "g1_description/urdf/g1_29dof_rev_1_0.urdf"
#: The G1's foot contact points: the centres of the four collision spheres (radius 5 mm) of
#: each ``*_ankle_roll_link``, lowered by the radius to the sphere's bottom.
_G1_FOOT = ((0.12, 0.03), (0.12, -0.03), (-0.05, 0.025), (-0.05, -0.025))
G1_CORNERS = ("front_left", "front_right", "back_left", "back_right")


def g1_robot() -> Robot:
    """The Unitree G1 (29 actuated joints) of example-robot-data, standing."""
    path = robots_dir() / _G1_URDF
    if not path.is_file():
        raise FileFormatError(path, "the G1 URDF of example-robot-data is missing")
    contacts = {
        f"{side}_foot": [
            (f"{side}_foot_{corner}", f"{side}_ankle_roll_link", (x, y, -0.035))
            for corner, (x, y) in zip(G1_CORNERS, _G1_FOOT, strict=True)
        ]
        for side in ("left", "right")
    }
    return floating_robot_from_urdf(
        path,
        name="g1",
        ee_frames=("left_rubber_hand", "right_rubber_hand"),
        task_frames=("pelvis", "torso_link"),
        contact_points=contacts,
        timestep=0.002,
        description="Unitree G1 (29 actuated joints: legs, waist, arms) from example-robot-"
        "data, floating base, its feet's four contact spheres on the floor; gravity along -z.",
    )
