"""One Table II cell: a contact location × an object, ``n_reproductions`` in MuJoCo.

    python -m experiments.v_d.run contact=green object=cake solver=qp

The teacher demonstrates one arm at a time (:mod:`wbc.demonstrations`: a smooth path from a
start near home, scattered like the reproductions' start, through a via-point, turned into
joint motion by inverse kinematics on the Pinocchio model, the other arm resting): 10
demonstrations per contact location (the left hand's contact point,
:data:`~experiments.v_d.tasks.LEFT_CONTACT_POINT`, from above onto the table) and per object
(right palm, ``r_gripper``), their end points scattered by ``demos.target_noise``. From them:
one ProMP per task and one joint-space ProMP of all 60 demonstrations, the prior. A
reproduction runs the two hand ProMPs together, prioritised by the solver over the joint
prior, in a combination that was never demonstrated, and records the task errors at the end
of the primitives against the nominal targets and the contacts between the left hand and the
table.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._common import cached_record, hydra_cli
from experiments.v_d import scene
from experiments.v_d.tasks import (
    LEFT_CONTACT_FRAME,
    LEFT_CONTACT_POINT,
    HandPointModel,
    PointProMPTask,
)
from wbc.control import Controller, simulate
from wbc.demonstrations import inverse_kinematics_path, smooth_path
from wbc.errors import InvalidInputError, UnknownNameError, WbcError
from wbc.promp import ProMP, ProMPController
from wbc.robots import Robot, get_robot
from wbc.solvers import available_solvers
from wbc.tasks import DefaultPrior, FrameProMPTask, JointPrior

REP_KIND = "wbc.experiments.v_d.reproduction"
REP_VERSION = 2
PATH_STRIDE = 10  # keep every 10th tick of the hand paths in the result file
SAMPLE_RATE = 100.0  # [Hz] of the demonstrations
HAND_GEOMS = ("l_hand_palm",)  # the left hand's geometry that must touch the table


def check_config(cfg: DictConfig) -> None:
    """Typed errors for a malformed configuration, naming the key."""
    if cfg.contact not in scene.CONTACTS:
        raise UnknownNameError("contact", str(cfg.contact), list(scene.CONTACTS))
    if cfg.object not in scene.OBJECTS:
        raise UnknownNameError("object", str(cfg.object), list(scene.OBJECTS))
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", str(cfg.solver.name), available_solvers())
    if cfg.prior not in ("joint", "default"):
        raise UnknownNameError("prior", str(cfg.prior), ["joint", "default"])
    if int(cfg.n_reproductions) < 1:
        raise InvalidInputError("n_reproductions", f"expected >= 1, got {cfg.n_reproductions}")
    if not float(cfg.dt) > 0:
        raise InvalidInputError("dt", f"expected a positive step [s], got {cfg.dt}")


# ---------------------------------------------------------------------------- demonstrations


def demonstrate(
    robot: Robot, frame: str, target: np.ndarray, n: int, rng: np.random.Generator, cfg
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``n`` single-arm demonstrations of ``frame`` reaching ``target`` [m]:
    ``(times, q, x)`` each, ``x`` the frame's path (T, 3), ``q`` (T, nv). The left hand
    (``LEFT_CONTACT_FRAME``) comes from above: a via-point ``approach_height`` over the
    contact location at ``approach_at`` of the duration, then down to the table."""
    model = HandPointModel(robot.model)
    left = frame == LEFT_CONTACT_FRAME
    out = []
    for _ in range(n):
        # each demonstration starts near home, scattered like the reproductions' start: a
        # ProMP whose start has no variance fights any initial offset with huge gains
        q_start = robot.q_home + rng.normal(0.0, float(cfg.start_noise), model.nv)
        q_start = np.clip(q_start, model.q_min, model.q_max)
        model.update(q_start, np.zeros(model.nv))
        home = model.frame_position(frame)
        duration = float(cfg.duration) * rng.uniform(0.95, 1.05)
        t = np.linspace(0.0, duration, round(duration * SAMPLE_RATE) + 1)
        goal = target + rng.normal(0.0, float(cfg.target_noise), 3)
        if left:  # from above: a via-point over the contact location, then straight down
            via = goal + rng.normal(0.0, 0.5 * float(cfg.via_noise), 3)
            via[2] = goal[2] + float(cfg.approach_height)
            t_via = float(cfg.approach_at) * duration
        else:
            via = 0.5 * (home + goal) + rng.normal(0.0, float(cfg.via_noise), 3)
            via[2] = max(home[2], goal[2]) + 0.04 + rng.normal(0.0, 0.5 * float(cfg.via_noise))
            t_via = 0.5 * duration
        x, _, _ = smooth_path([0.0, t_via, duration], np.array([home, via, goal]), t)
        q = inverse_kinematics_path(model, frame, x, q_start)
        out.append((t, q, x))
    return out


def library_folder(cfg: DictConfig) -> Path:
    d = cfg.demos
    return Path(cfg.out) / "library" / f"seed{d.seed}_demos{d.n_demos}_basis{d.n_basis}"


def load_library(cfg: DictConfig, robot: Robot) -> dict[str, ProMP]:
    """The primitives ``left_<contact>``, ``right_<object>`` and ``joint`` (the prior),
    learned on first use and read from ``<out>/library`` afterwards."""
    folder = library_folder(cfg)
    names = [f"left_{c}" for c in scene.CONTACTS] + [f"right_{o}" for o in scene.OBJECTS]
    paths = {name: folder / f"{name}.npz" for name in [*names, "joint"]}
    if not all(p.exists() for p in paths.values()):
        folder.mkdir(parents=True, exist_ok=True)
        d = cfg.demos
        joint_demos = []
        tasks = [(f"left_{c}", LEFT_CONTACT_FRAME, scene.contact_target(c)) for c in scene.CONTACTS]
        tasks += [(f"right_{o}", scene.RIGHT, scene.object_target(o)) for o in scene.OBJECTS]
        for i, (name, frame, target) in enumerate(tasks):
            rng = np.random.default_rng([int(d.seed), i])
            demos = demonstrate(robot, frame, target, int(d.n_demos), rng, d)
            ProMP.fit([(t, x) for t, _, x in demos], n_basis=int(d.n_basis)).save(paths[name])
            joint_demos += [(t, q) for t, q, _ in demos]
        ProMP.fit(joint_demos, n_basis=int(d.n_basis)).save(paths["joint"])
    return {name: ProMP.load(p) for name, p in paths.items()}


# ---------------------------------------------------------------------------- reproduction


def reproduce(cfg: DictConfig, robot: Robot, prims: dict[str, ProMP], i: int) -> dict:
    """Reproduction ``i`` of the cell; returns its result record."""
    dt = float(cfg.dt)
    left, right = prims[f"left_{cfg.contact}"], prims[f"right_{cfg.object}"]
    tasks = [
        PointProMPTask("left", "l_hand", LEFT_CONTACT_POINT, ProMPController(left, dt)),
        FrameProMPTask("right", scene.RIGHT, ProMPController(right, dt)),
    ]
    if cfg.prior == "joint":
        prior = JointPrior(ProMPController(prims["joint"], dt))
    else:
        prior = DefaultPrior(kd=float(cfg.default_prior.kd), sigma=float(cfg.default_prior.sigma))
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    ctrl = Controller(
        robot.model, prior, tasks, str(cfg.solver.name), dt=dt, solver_options=options
    )
    plant = robot.plant(dt=dt, spec=scene.build_spec(robot))
    rng = np.random.default_rng([int(cfg.seed), i])
    q0 = robot.q_home + rng.normal(0.0, float(cfg.init_noise), robot.model.nv)
    q0 = np.clip(q0, robot.model.q_min, robot.model.q_max)
    duration = max(left.duration, right.duration) + float(cfg.settle)
    goal_l, goal_r = scene.contact_target(cfg.contact), scene.object_target(cfg.object)
    record = {
        "contact_location": cfg.contact,
        "object": cfg.object,
        "solver": cfg.solver.name,
        "options": options,
        "prior": cfg.prior,
        "index": i,
        "left_target": goal_l,
        "right_target": goal_r,
    }
    t0 = time.perf_counter()
    try:
        roll = simulate(plant, ctrl, duration, q0=q0)
    except WbcError as exc:  # a solver failure, a blow-up: recorded
        return {
            **record,
            "failure": f"{type(exc).__name__}: {exc}",
            "left_error_cm": float("nan"),
            "right_error_cm": float("nan"),
            "hand_table_contact": False,
            "contact_at_end": False,
        }
    xl, xr = roll.task_positions["left"], roll.task_positions["right"]
    hits = [
        (int(k), float(dist))
        for k, g, dist in zip(roll.contact_tick, roll.contact_geoms, roll.contact_distance)
        if "table" in g and any(h in g for h in HAND_GEOMS)
    ]
    last = len(roll.times) - 1
    return {
        **record,
        "failure": "",
        "wall_time_s": time.perf_counter() - t0,
        "left_final": xl[-1],
        "right_final": xr[-1],
        "left_error_cm": 100.0 * float(np.linalg.norm(xl[-1] - goal_l)),
        "right_error_cm": 100.0 * float(np.linalg.norm(xr[-1] - goal_r)),
        "hand_table_contact": bool(hits),  # the left hand touched the table at some tick
        "contact_at_end": any(k == last for k, _ in hits),
        "last_contact_s": float(roll.times[hits[-1][0]]) if hits else None,
        "first_contact_s": float(roll.times[hits[0][0]]) if hits else None,
        "n_contact_ticks": len({k for k, _ in hits}),
        "max_penetration_mm": -1e3 * min((d for _, d in hits), default=0.0),
        "other_contacts": sorted(
            {"|".join(g) for g in map(tuple, roll.contact_geoms) if not set(g) & set(HAND_GEOMS)}
        ),
        "max_torque_ratio": float(np.max(np.abs(roll.tau) / robot.model.tau_max)),
        "times": roll.times[::PATH_STRIDE],
        "left_path": xl[::PATH_STRIDE],
        "right_path": xr[::PATH_STRIDE],
    }


def rep_path(cfg: DictConfig, i: int) -> Path:
    opts = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    key = "__".join(
        [str(cfg.solver.name), f"prior={cfg.prior}"] + [f"{k}={opts[k]}" for k in sorted(opts)]
    )
    return Path(cfg.out) / "runs" / key / f"{cfg.contact}-{cfg.object}" / f"rep_{i:03d}.json"


def run(cfg: DictConfig, *, quiet: bool = False) -> list[dict]:
    """All reproductions of the cell, skipping those already saved; returns their records."""
    check_config(cfg)
    robot = get_robot(cfg.robot.name)
    prims = load_library(cfg, robot)
    records = []
    for i in range(int(cfg.n_reproductions)):
        rec, computed = cached_record(
            rep_path(cfg, i),
            lambda i=i: reproduce(cfg, robot, prims, i),
            cfg,
            kind=REP_KIND,
            version=REP_VERSION,
        )
        records.append(rec)
        if computed and not quiet:
            status = rec["failure"] or (
                f"left {rec['left_error_cm']:5.2f} cm, right {rec['right_error_cm']:5.2f} cm, "
                f"touched={rec['hand_table_contact']}, at end={rec['contact_at_end']}"
            )
            print(f"[{cfg.contact}-{cfg.object}] {i + 1}: {status}", flush=True)
    return records


main = hydra_cli("v_d", run)


if __name__ == "__main__":
    main()
