"""The iCub standing on its feet: a free-flyer base, legs, soles on the floor, the V-D table.

Built from the same rewritten URDF as the fixed-hip ``icub`` (:mod:`wbc.robots._icub`:
meshes and Gazebo blocks removed, the same inertia repairs), without the ``ground`` link: the
root ``base_link`` gets a free flyer (Pinocchio) / a free joint ``root_joint`` (MuJoCo). The
neck is locked at 0; the legs (6 each), the torso (3) and the arms (7 each) are actuated:
na = 29, nq = 36, nv = 35.

Each sole is a box (:data:`SOLE_X`, :data:`SOLE_Y` [m] in the URDF's ``l_sole`` / ``r_sole``
frames, :data:`SOLE_THICKNESS` thick, its bottom face in the sole plane), from the footprint of
the URDF's collision mesh of the foot; its four bottom corners are frames (and sites)
``{l,r}_sole_{front,back}_{left,right}``: the point contacts of a foot.
"""

from __future__ import annotations

import math
from functools import lru_cache

import mujoco
import numpy as np

from wbc.errors import FileFormatError
from wbc.robots import _icub
from wbc.robots._floating import ROOT_JOINT
from wbc.robots._pin import pin
from wbc.robots._recipe import add_site

#: [m] extent of the sole box along the sole frame's x axis (forward): heel, toe. The
#: footprint of ``icub_simple_collision_{l,r}_foot.dae`` (x in [-0.029, 0.127] m, y in
#: [-0.030, 0.031] m in the sole frame), rounded.
SOLE_X = (-0.03, 0.125)
#: [m] extent along the sole frame's y axis (left).
SOLE_Y = (-0.03, 0.03)
#: [m] thickness of the sole box, above the sole plane.
SOLE_THICKNESS = 0.01
#: The sole frames (URDF links); each foot's four contact corners are named after them.
SOLES = ("l_sole", "r_sole")
CORNERS = ("front_left", "front_right", "back_left", "back_right")

#: Leg home angles [rad] (hip pitch, hip roll, hip yaw, knee, ankle roll); the ankle pitch
#: is solved so that the sole is flat.
_LEG_HOME = {"hip_pitch": 0.25, "hip_roll": 0.0, "hip_yaw": 0.0, "knee": -0.5, "ankle_roll": 0.0}


def corner_frames(sole: str) -> tuple[str, ...]:
    """The four corner frames of a sole: front-left, front-right, back-left, back-right."""
    return tuple(f"{sole}_{c}" for c in CORNERS)


def _corner_offsets() -> list[np.ndarray]:
    (x0, x1), (y0, y1) = SOLE_X, SOLE_Y
    return [np.array(p) for p in ((x1, y1, 0.0), (x1, y0, 0.0), (x0, y1, 0.0), (x0, y0, 0.0))]


CONTACT_FRAMES = tuple(f for s in SOLES for f in corner_frames(s))
#: The hands' contact points: the palm frames (on the palm face of the hand's box).
HAND_CONTACTS = {"l_hand": ("l_gripper",), "r_hand": ("r_gripper",)}


def contact_surfaces() -> dict[str, tuple[str, ...]]:
    """``robot.contact_frames``: each sole's four corners, each hand's palm point."""
    return {**{s: corner_frames(s) for s in SOLES}, **HAND_CONTACTS}


TASK_FRAMES = _icub.TASK_FRAMES + SOLES


@lru_cache(maxsize=1)
def _pinocchio() -> pin.Model:
    text = _icub._urdf_floating()[0]
    try:
        full = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(_icub.urdf_path(), f"Pinocchio cannot read the URDF: {exc}") from exc
    lock = [full.getJointId(name) for name in _icub.NECK_JOINTS]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    model.name = "icub_standing"
    root = model.getFrameId("root_link")
    frame = model.frames[root]
    model.addFrame(
        pin.Frame(_icub.HIP_FRAME, frame.parentJoint, root, frame.placement, pin.FrameType.OP_FRAME)
    )
    for sole in SOLES:
        fid = model.getFrameId(sole)
        f = model.frames[fid]
        for name, offset in zip(corner_frames(sole), _corner_offsets(), strict=True):
            placement = f.placement * pin.SE3(np.eye(3), offset)
            model.addFrame(pin.Frame(name, f.parentJoint, fid, placement, pin.FrameType.OP_FRAME))
    return model


def build_pinocchio() -> pin.Model:
    """The floating-base Pinocchio model (a copy: nq = 36, nv = 35, na = 29)."""
    return _pinocchio().copy()


@lru_cache(maxsize=1)
def _home() -> tuple[float, ...]:
    """The home configuration: soles flat on the floor (z = 0), feet under the hips, knees
    bent, arms as the fixed-hip iCub's home, the robot facing +x."""
    model = _pinocchio()
    data = model.createData()
    q = pin.neutral(model)
    q[3:7] = (0.0, 0.0, 1.0, 0.0)  # turned by pi about z: facing +x

    def set_joint(name: str, value: float) -> None:
        q[model.idx_qs[model.getJointId(name)]] = value

    for side in ("l", "r"):
        for joint, value in _LEG_HOME.items():
            set_joint(f"{side}_{joint}", value)
    for name, value in zip(_icub.LEFT_ARM + _icub.RIGHT_ARM, _icub.Q_HOME[3:], strict=True):
        set_joint(name, float(value))

    def pitch(side: str, a: float) -> float:  # the sole's pitch for ankle pitch a
        set_joint(f"{side}_ankle_pitch", a)
        pin.framesForwardKinematics(model, data, q)
        R = data.oMf[model.getFrameId(f"{side}_sole")].rotation
        return math.atan2(-R[2, 0], R[2, 2])

    for side in ("l", "r"):
        lo, hi = -0.7, 0.35
        for _ in range(60):  # bisection: the sole's pitch is monotonic in the ankle pitch
            mid = 0.5 * (lo + hi)
            if (pitch(side, lo) > 0) == (pitch(side, mid) > 0):
                lo = mid
            else:
                hi = mid
        pitch(side, 0.5 * (lo + hi))
    sole = model.getFrameId("l_sole")
    q[2] -= data.oMf[sole].translation[2]  # soles at z = 0
    return tuple(float(x) for x in q)


def q_home() -> np.ndarray:
    """The home configuration (nq,) (see :func:`_home`)."""
    return np.array(_home())


def build_spec(joint_names: tuple[str, ...], tau_max: np.ndarray) -> mujoco.MjSpec:
    """The MuJoCo scene: the fixed-hip iCub's scene (floor, table, cameras, primitive
    geometry) with a free joint ``root_joint`` on ``base_link``, the legs colliding with the
    environment, a box per sole and a site on every sole corner.

    ``joint_names`` and ``tau_max`` (na,) [N m] are the actuated joints and their limits.
    """
    spec = _icub.build_spec(joint_names, tau_max, floating=True, task_frames=TASK_FRAMES)
    spec.modelname = "icub_standing"
    spec.body("base_link").add_freejoint(name=ROOT_JOINT)
    spec.geom("floor").pos = [0.0, 0.0, 0.0]  # the soles stand on it (the fixed iCub's is
    # 1 mm lower, so that its soles do not touch)
    (x0, x1), (y0, y1) = SOLE_X, SOLE_Y
    for sole in SOLES:
        body = spec.body(sole)
        body.add_geom(
            name=f"{sole}_box",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.5 * SOLE_THICKNESS],
            pos=[0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * SOLE_THICKNESS],
            rgba=[0.3, 0.3, 0.3, 1.0],
            contype=1,
            conaffinity=0,
            condim=3,
            friction=[1.0, 0.005, 0.0001],
        )
        for name, offset in zip(corner_frames(sole), _corner_offsets(), strict=True):
            add_site(body, name, offset)
    return spec
