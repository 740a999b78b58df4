"""The humanoid Table III scene: the standing iCub, the V-D table, a wall across the reach.

World coordinates [m]: the floor is z = 0, the robot faces +x, the table top is z = 0.55 m
over x ∈ [0.22, 0.62], y ∈ [−0.4, 0.4] (``wbc.robots._icub``). The end effector is the
right palm frame ``r_gripper``.

- The right arm starts lowered and out to the side: the palm at :data:`START`, 9 cm above
  the table's near edge (:func:`start_posture`: the home posture with the seven right-arm
  joints set by inverse kinematics; everything else as ``robot.q_home``).
- The objects stand in a 4 cm × 4 cm area in front of the right half of the chest
  (:data:`AREA_CENTER`, :data:`AREA_HALF`), inside the arm's comfortable reach (about 0.28
  m from the shoulder; full extension is ≈ 0.35 m). Each library primitive ends at a target
  above its object, :data:`TARGET_HEIGHT` above the table top (bottle: its grasp point, peg:
  the drop point above a bowl, button: just above it).
- The obstacle is a thin wall standing on the table between the start and the area:
  1 cm thick (y ∈ [−0.18, −0.17]), from the near edge 18 cm deep (x ∈ [0.22, 0.40]),
  10 cm high (top at z = 0.65 m). The library primitives, demonstrated without it, pass
  through it at z ≈ 0.615 m; going over it needs the palm at ≈ 0.73 m (the hand's collision
  box is ≈ 3 cm below the palm frame there). Only the robot can touch it (``conaffinity``).

Measured on the Pinocchio model and the MuJoCo scene (``python -m
experiments.humanoid_table3.scene``): the palm at START is 6.8 cm from the wall and 6.3 cm
from the table; at the four corners of the area at every target height the arm stays ≥ 2.0 cm
from the wall and ≥ 2.8 cm from the table; with the palm at the library's mean via-point
(0.245, −0.175, 0.615) the hand penetrates the wall by 1.5 cm; at the avoidance primitive's
(z = 0.735) it clears it by 2.3 cm.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from wbc.errors import SolverError
from wbc.robots import Robot

PRIMITIVES = ("bottle", "peg", "button")
EE_FRAME = "r_gripper"
#: The right arm's joints (shoulder, elbow, wrist), set by :func:`start_posture`.
RIGHT_ARM = (
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_shoulder_yaw",
    "r_elbow",
    "r_wrist_prosup",
    "r_wrist_pitch",
    "r_wrist_yaw",
)
TABLE_TOP = 0.55  # [m]
START = np.array([0.22, -0.27, 0.64])  # [m] the palm at the start
AREA_CENTER = np.array([0.27, -0.085])  # [m] (x, y)
AREA_HALF = 0.02  # [m]: the area is 4 cm × 4 cm
TARGET_HEIGHT = {"bottle": 0.09, "peg": 0.12, "button": 0.06}  # [m] above the table top
WALL_POS = np.array([0.31, -0.175, 0.60])  # [m] centre of the wall
WALL_HALF = np.array([0.09, 0.005, 0.05])  # [m] half extents
OBSTACLE = "obstacle"
#: The robot's bodies that may touch the floor or the table without it being a fall.
SUPPORT_BODIES = ("l_sole", "r_sole")
ENVIRONMENT = ("floor", "table")
CAMERA = "humanoid_table3"  # in front of the robot and to its right, looking at the wall


def sample_object(rng: np.random.Generator) -> np.ndarray:
    """An object position (x, y) [m], uniform in the area."""
    return AREA_CENTER + rng.uniform(-AREA_HALF, AREA_HALF, 2)


def target(primitive: str, obj: np.ndarray) -> np.ndarray:
    """Where the palm ends for ``primitive`` with its object at ``obj`` (x, y) [m]."""
    return np.array([obj[0], obj[1], TABLE_TOP + TARGET_HEIGHT[primitive]])


def arm_ik(robot: Robot, x: np.ndarray, q: np.ndarray, *, tol: float = 1e-6) -> np.ndarray:
    """The configuration (nq,) [rad] with the right-arm joints of ``q`` moved so that the
    palm is at ``x`` (3,) [m] (damped least squares on the seven arm joints, within their
    limits; the base, legs, torso and left arm as in ``q``).

    Raises SolverError where the palm does not get within ``tol`` [m].
    """
    model = robot.model
    pm = model.pin_model
    qi = np.array([pm.idx_qs[pm.getJointId(n)] for n in RIGHT_ARM])
    vi = np.array([pm.idx_vs[pm.getJointId(n)] for n in RIGHT_ARM])
    q = np.array(q, dtype=float)
    zero = np.zeros(model.nv)
    err = np.inf
    for _ in range(300):
        model.update(q, zero)
        e = x - model.frame_position(EE_FRAME)
        err = float(np.linalg.norm(e))
        if err < tol:
            return q
        J = model.frame_jacobian(EE_FRAME)[:, vi]
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), e)
        q[qi] = np.clip(q[qi] + dq, model.q_min[qi], model.q_max[qi])
    raise SolverError(
        f"arm_ik: the palm cannot reach {np.round(x, 4).tolist()} m (error {err:.3g} m)",
        status="unreachable",
    )


@lru_cache(maxsize=4)
def _start(robot_name: str) -> tuple[float, ...]:
    from wbc.robots import get_robot

    robot = get_robot(robot_name)
    return tuple(arm_ik(robot, START, robot.q_home))


def start_posture(robot: Robot) -> np.ndarray:
    """The start configuration (nq,): ``robot.q_home`` with the right arm lowered so that
    the palm is at :data:`START` (the robot must be ``icub_standing``)."""
    return np.array(_start(robot.name))


def build_spec(
    robot: Robot, *, obstacle: bool, primitive: str | None = None, obj: np.ndarray | None = None
) -> mujoco.MjSpec:
    """The scene, with the wall if ``obstacle`` and the object of ``primitive`` at ``obj``
    (drawn, never in contact)."""
    spec = robot.mj_spec()
    world = spec.worldbody
    eye, look = np.array([0.75, -0.75, 1.05]), np.array([0.25, -0.17, 0.62])
    fwd = (look - eye) / np.linalg.norm(look - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    world.add_camera(name=CAMERA, pos=eye, xyaxes=[*right, *np.cross(right, fwd)], fovy=45)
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
        top = TARGET_HEIGHT[primitive]
        # contype 2 meets no conaffinity bit in the scene: drawn, never in contact
        shape = {"bottle": (0.02, top), "peg": (0.035, 0.5 * top), "button": (0.015, 0.01)}
        radius, height = shape[primitive]
        world.add_geom(
            name=primitive,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[radius, 0.5 * height, 0],
            pos=[x, y, TABLE_TOP + 0.5 * height],
            rgba=[0.2, 0.6, 0.3, 1.0],
            contype=2,
            conaffinity=0,
        )
    return spec


def clearances(robot: Robot, q: np.ndarray) -> dict[str, float]:
    """The smallest distances [m] (negative: penetration) of the right arm's collision
    geometry to the wall and to the table at configuration ``q`` (nq,)."""
    plant = robot.plant(spec=build_spec(robot, obstacle=True))
    plant.reset(q)
    m, d = plant.model, plant.data
    arm = [
        g
        for g in range(m.ngeom)
        if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])).startswith(
            ("r_shoulder", "r_upper_arm", "r_elbow", "r_forearm", "r_wrist", "r_hand")
        )
    ]
    out = {}
    for name in (OBSTACLE, "table"):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        out[name] = min(mujoco.mj_geomDistance(m, d, gid, g, 0.5, None) for g in arm)
    return out


def _main() -> None:  # the measurements quoted in the module docstring
    from wbc.robots import get_robot

    robot = get_robot("icub_standing")
    q0 = start_posture(robot)
    print("start", {k: round(v, 4) for k, v in clearances(robot, q0).items()})
    for prim in PRIMITIVES:
        for sx in (-1, 1):
            for sy in (-1, 1):
                goal = target(prim, AREA_CENTER + AREA_HALF * np.array([sx, sy]))
                c = clearances(robot, arm_ik(robot, goal, q0))
                print(prim, np.round(goal, 3), {k: round(v, 4) for k, v in c.items()})
    via = np.array([0.245, WALL_POS[1], 0.615])
    print("through", {k: round(v, 4) for k, v in clearances(robot, arm_ik(robot, via, q0)).items()})
    over = np.array([0.245, WALL_POS[1], 0.735])
    print("over", {k: round(v, 4) for k, v in clearances(robot, arm_ik(robot, over, q0)).items()})


if __name__ == "__main__":
    _main()
