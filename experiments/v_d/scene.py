"""The standing V-D scene: the iCub on its feet before the table, three support locations
for the left hand, three objects for the right hand beyond the reach of a straight torso.

The robot is ``icub_standing`` with one more frame, :data:`LEFT_CONTACT_FRAME`: the point of
the left hand that touches the table when it reaches down (the middle of the lower edge of
the hand's collision box ``l_hand_palm``; in the reaching posture the hand stands on its side,
so the palm frame ``l_gripper`` is well above the lowest point of the box).
It is the left hand's task point and its support contact.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import mujoco
import numpy as np

from wbc.errors import UnknownNameError
from wbc.robots import FloatingBaseModel, Robot, _icub, _icub_standing, get_robot
from wbc.robots._pin import pin
from wbc.robots._recipe import add_site

#: The supporting point of the left hand in the ``l_hand`` (wrist) frame [m]: the middle of
#: the edge of the box (centre x 0.0625 − hx + 0.01) between its +y face and its −z face,
#: the edge that lands on the pad in the reaching posture (MuJoCo's contact points measured
#: there: the +y face is the lower one, tilted towards −z).
LEFT_CONTACT_POINT = (
    0.0625 - _icub._HAND_HALF[0] + 0.01,
    _icub._HAND_HALF[1],
    -_icub._HAND_HALF[2],
)
LEFT_CONTACT_FRAME = "l_contact"
#: The left hand's candidate support points, frames of ``l_hand`` along the edge that lands
#: (``LEFT_CONTACT_POINT``'s edge, heel to tip, 2.25 cm apart) [m]: the one nearest to where
#: MuJoCo reports the touch becomes the support contact (the robot senses where it touched,
#: as the iCub's skin does).
SUPPORT_POINTS = {
    f"l_support_{i}": (LEFT_CONTACT_POINT[0] + dx, *LEFT_CONTACT_POINT[1:])
    for i, dx in enumerate(np.linspace(-_icub._HAND_HALF[0], _icub._HAND_HALF[0], 5))
}

RIGHT = "r_gripper"  # the right hand's task point: the palm frame
TABLE_TOP = _icub.TABLE_HEIGHT  # [m]
#: The MuJoCo geometry of the supporting hand and of the soles: the bodies allowed to touch.
HAND_BODY = "l_hand"
SOLE_BODIES = _icub_standing.SOLES
#: [m] height of the support pads on the table top at the three locations (boxes of
#: :data:`PAD_HALF` half extents): on the bare table top (0.55 m) the left forearm of the
#: standing robot reaches the table before its hand does, for locations more than 26 cm
#: ahead of the feet (measured), which the fall criterion counts as a fall.
PAD_HEIGHT = 0.06
PAD_HALF = 0.05
#: [m] the pad's centre is this far ahead (+x) of its location, so that the pad's back edge is
#: clear of the forearm, which slopes down from the wrist to the elbow (chosen on seed 1, 2
#: reproductions per row, with the weak orientation hold: at 0 the left forearm landed on the
#: red pad behind the hand in 3 of 4 red–marker/red–cake reproductions under bayesian and qp;
#: at 0.015 in none; at 0.03, with the strong hold of before, the hand landed on the back
#: edge and rolled off)
PAD_AHEAD = 0.015
#: The pads are grippy mats: MuJoCo contact dimension 6 (sliding, torsional and rolling
#: friction) with these coefficients (sliding, torsional [m], rolling [m]); on a plain
#: condim-3 surface the hand's box edge creeps and rolls under the support load (2-3 cm/s,
#: measured), which a point contact of the controller cannot follow.
PAD_CONDIM = 6
PAD_FRICTION = (1.0, 0.02, 0.02)


def environment(geom: str) -> str | None:
    """``"floor"``, ``"table"`` (the table and its pads) or None (a robot geometry)."""
    if geom == "floor":
        return "floor"
    if geom == "table" or geom.startswith("pad_"):
        return "table"
    return None


#: Left-hand support locations on the table top, (x, y) [m] (the feet's polygon ends at
#: x = 0.109 m, the table begins at x = 0.22 m).
CONTACTS = {
    "blue": (0.34, 0.14),
    "green": (0.36, 0.22),
    "red": (0.30, 0.20),
}
#: Right-hand (palm, ``r_gripper``) targets at the objects, (x, y, z) [m]: far enough forward
#: that the torso must bend and the centre of mass leaves the feet's polygon.
OBJECTS = {
    "marker": (0.60, -0.10, 0.72),
    "ball": (0.58, -0.20, 0.76),
    "cake": (0.62, -0.14, 0.70),
}
COLORS = {"blue": (0.2, 0.3, 0.9), "green": (0.2, 0.7, 0.3), "red": (0.85, 0.2, 0.2)}


def check_names(contact: str, obj: str) -> None:
    if contact not in CONTACTS:
        raise UnknownNameError("contact", contact, list(CONTACTS))
    if obj not in OBJECTS:
        raise UnknownNameError("object", obj, list(OBJECTS))


def contact_location(name: str) -> np.ndarray:
    """The support location: the top of its pad (3,) [m]."""
    x, y = CONTACTS[name]
    return np.array([x, y, TABLE_TOP + PAD_HEIGHT])


def object_target(name: str) -> np.ndarray:
    """Where the right palm is sent (3,) [m]."""
    return np.array(OBJECTS[name], dtype=float)


def _spec(base: Robot, pads: tuple[str, ...]) -> mujoco.MjSpec:
    spec = base.mj_spec()
    add_site(spec.body("l_hand"), LEFT_CONTACT_FRAME, LEFT_CONTACT_POINT)
    for name, offset in SUPPORT_POINTS.items():
        add_site(spec.body("l_hand"), name, offset)
    world = spec.worldbody
    for name in pads:
        x, y = CONTACTS[name]
        world.add_geom(
            name=f"pad_{name}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[PAD_HALF, PAD_HALF, 0.5 * PAD_HEIGHT],
            pos=[x + PAD_AHEAD, y, TABLE_TOP + 0.5 * PAD_HEIGHT],
            rgba=[*COLORS[name], 1.0],
            contype=0,
            conaffinity=1,
            condim=PAD_CONDIM,
            friction=list(PAD_FRICTION),
            solref=[0.005, 1.0],
            solimp=[0.95, 0.99, 0.001, 0.5, 2.0],
        )
    for name, pos in OBJECTS.items():
        world.add_geom(
            name=f"object_{name}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.02, 0.0, 0.0],
            pos=list(pos),
            rgba=[0.9, 0.6, 0.1, 0.6],
            contype=0,
            conaffinity=0,
        )
    return spec


@lru_cache(maxsize=8)
def robot(pads: tuple[str, ...] = ()) -> Robot:
    """``icub_standing`` with :data:`LEFT_CONTACT_FRAME` (a Pinocchio frame and a MuJoCo site),
    the support pads of the locations ``pads`` on the table (they collide, as the table
    does; a reproduction has only its own: another location's pad is in the way of the
    forearm) and the objects drawn (visual only)."""
    for name in pads:
        if name not in CONTACTS:
            raise UnknownNameError("pads", name, list(CONTACTS))
    base = get_robot("icub_standing")
    pm = _icub_standing.build_pinocchio()
    hand = pm.getFrameId("l_hand")
    f = pm.frames[hand]
    for name, offset in ((LEFT_CONTACT_FRAME, LEFT_CONTACT_POINT), *SUPPORT_POINTS.items()):
        placement = f.placement * pin.SE3(np.eye(3), np.array(offset))
        pm.addFrame(pin.Frame(name, f.parentJoint, hand, placement, pin.FrameType.OP_FRAME))
    model = FloatingBaseModel(pm, name="icub_standing")
    frames = dict(base.contact_frames)
    frames["l_hand"] = tuple(SUPPORT_POINTS)
    return dataclasses.replace(
        base,
        model=model,
        task_frames=(*base.task_frames, LEFT_CONTACT_FRAME, *SUPPORT_POINTS),
        contact_frames=frames,
        _spec_factory=lambda: _spec(base, tuple(pads)),
    )
