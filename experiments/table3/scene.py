"""The Table III scene: the Panda on its table, a 25 cm × 25 cm object area, and a wall.

Coordinates are the robot's base frame (``panda_link0`` at the origin, table top at
z = 0) [m]. The end effector is ``panda_hand_tcp`` (between the fingertips).

- Objects stand in the area ``x ∈ [0.495, 0.745]``, ``y ∈ [−0.125, 0.125]``. Each library
  primitive ends at a target above its object: the grasp point of a bottle (10 cm up its
  axis), the drop point above a bowl (16 cm), the top of a button (3 cm). The objects are
  drawn but do not collide: the metrics are the end-effector error and obstacle contact.
- The obstacle is a 3 cm × 50 cm × 20 cm wall standing on the table at x = 0.42 m, between
  the robot and the area. The library primitives were demonstrated without it and pass
  low over the table, through where it stands.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wbc.robots import Robot

PRIMITIVES = ("bottle", "peg", "button")
AREA_CENTER = np.array([0.62, 0.0])  # [m] (x, y)
AREA_HALF = 0.125  # [m]: the area is 25 cm × 25 cm
TARGET_HEIGHT = {"bottle": 0.10, "peg": 0.16, "button": 0.03}  # [m] above the table
WALL_POS = np.array([0.42, 0.0, 0.10])  # [m] centre of the wall
WALL_HALF = np.array([0.015, 0.25, 0.10])  # [m] half extents
OBSTACLE = "obstacle"
CAMERA = "table3"  # a camera beside the wall, looking along it
CLOSE_CAMERA = "table3_close"  # the other side, closer: the wall edge-on, the whole arm


def sample_object(rng: np.random.Generator) -> np.ndarray:
    """An object position (x, y) [m], uniform in the area."""
    return AREA_CENTER + rng.uniform(-AREA_HALF, AREA_HALF, 2)


def target(primitive: str, obj: np.ndarray) -> np.ndarray:
    """Where the end effector ends for ``primitive`` with its object at ``obj`` (x, y)."""
    return np.array([obj[0], obj[1], TARGET_HEIGHT[primitive]])


def _look_at(world, name: str, *, eye, at, fovy: float) -> None:
    """A camera ``name`` at ``eye`` [m] looking at ``at`` [m], the image upright (fovy [deg])."""
    eye, at = np.asarray(eye, float), np.asarray(at, float)
    fwd = (at - eye) / np.linalg.norm(at - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    world.add_camera(name=name, pos=eye, xyaxes=[*right, *np.cross(right, fwd)], fovy=fovy)


def build_spec(
    robot: Robot, *, obstacle: bool, primitive: str | None = None, obj: np.ndarray | None = None
) -> mujoco.MjSpec:
    """The scene, with the wall if ``obstacle`` and the object of ``primitive`` at ``obj``."""
    spec = robot.mj_spec()
    world = spec.worldbody
    eye, look = np.array([0.5, 1.45, 0.62]), np.array([0.42, 0.0, 0.25])
    fwd = (look - eye) / np.linalg.norm(look - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    world.add_camera(name=CAMERA, pos=eye, xyaxes=[*right, *np.cross(right, fwd)], fovy=50)
    _look_at(world, CLOSE_CAMERA, eye=[0.38, -1.15, 0.48], at=[0.38, 0.0, 0.33], fovy=45)
    if obstacle:
        world.add_geom(
            name=OBSTACLE,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=WALL_HALF,
            pos=WALL_POS,
            rgba=[0.8, 0.25, 0.2, 1.0],
            contype=0,
            conaffinity=1,
        )
    if primitive is not None and obj is not None:
        x, y = obj
        # contype 2 meets no conaffinity bit in the scene: drawn, never in contact (a geom
        # with contype = conaffinity = 0 would be discarded as visual-only by the compiler)
        look = dict(contype=2, conaffinity=0)
        if primitive == "bottle":
            world.add_geom(
                name="bottle",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.035, 0.1, 0],
                pos=[x, y, 0.1],
                rgba=[0.2, 0.6, 0.3, 1.0],
                **look,
            )
        elif primitive == "peg":
            world.add_geom(
                name="bowl",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.07, 0.03, 0],
                pos=[x, y, 0.03],
                rgba=[0.3, 0.4, 0.8, 1.0],
                **look,
            )
        else:
            world.add_geom(
                name="button",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.03, 0.01, 0],
                pos=[x, y, 0.01],
                rgba=[0.9, 0.7, 0.1, 1.0],
                **look,
            )
    return spec
