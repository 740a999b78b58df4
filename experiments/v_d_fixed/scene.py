"""The Table II scene: three contact locations on the table, three objects to reach."""

from __future__ import annotations

import mujoco
import numpy as np

from wbc.robots import Robot, _icub

CONTACT_DEPTH = 0.015  # [m] the contact target is this far below the table top: a press,
# so that the hand still reaches the table when it ends a little short of the mean (< 1.5 cm)

#: Left-hand (palm, ``l_gripper``) contact locations on the table top, (x, y) [m].
CONTACTS = {
    "blue": (0.30, 0.12),
    "green": (0.36, 0.20),
    "red": (0.28, 0.28),
}
#: Right-hand (palm, ``r_gripper``) targets at the objects, (x, y, z) [m].
OBJECTS = {
    "marker": (0.34, -0.12, 0.62),
    "ball": (0.30, -0.25, 0.70),
    "cake": (0.40, -0.20, 0.60),
}
COLORS = {"blue": (0.2, 0.3, 0.9), "green": (0.2, 0.7, 0.3), "red": (0.85, 0.2, 0.2)}
LEFT, RIGHT = "l_gripper", "r_gripper"


def contact_target(name: str) -> np.ndarray:
    """Where the left palm is sent: the location, ``CONTACT_DEPTH`` into the table [m]."""
    x, y = CONTACTS[name]
    return np.array([x, y, _icub.TABLE_HEIGHT - CONTACT_DEPTH])


def object_target(name: str) -> np.ndarray:
    """Where the right palm is sent [m]."""
    return np.array(OBJECTS[name], dtype=float)


def build_spec(robot: Robot, *, visual: bool = False) -> mujoco.MjSpec:
    """The iCub scene with the three contact patches and the three objects drawn (visual
    only: they do not collide; the table does). The robot's recipe discards visual geoms
    when it compiles (``compiler.discardvisual``), so the markers are only in the compiled
    model with ``visual=True`` (for rendering: the same masses and collisions)."""
    spec = robot.mj_spec()
    if visual:
        spec.compiler.discardvisual = False
    world = spec.worldbody
    for name, (x, y) in CONTACTS.items():
        world.add_geom(
            name=f"patch_{name}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.03, 0.0005, 0.0],
            pos=[x, y, _icub.TABLE_HEIGHT + 0.0005],
            rgba=[*COLORS[name], 1.0],
            contype=0,
            conaffinity=0,
        )
    shapes = {
        "marker": (mujoco.mjtGeom.mjGEOM_CAPSULE, [0.01, 0.05, 0.0], [0.9, 0.9, 0.2, 1]),
        "ball": (mujoco.mjtGeom.mjGEOM_SPHERE, [0.03, 0.0, 0.0], [0.9, 0.4, 0.1, 1]),
        "cake": (mujoco.mjtGeom.mjGEOM_BOX, [0.03, 0.03, 0.02], [0.7, 0.5, 0.3, 1]),
    }
    for name, pos in OBJECTS.items():
        kind, size, rgba = shapes[name]
        world.add_geom(
            name=f"object_{name}",
            type=kind,
            size=size,
            pos=list(pos),
            rgba=rgba,
            contype=0,
            conaffinity=0,
        )
    return spec
