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
from wbc.promp import (
    DEFAULT_PRIORITY_GAINS,
    PRIORITY_ABLATIONS,
    ProMP,
    ProMPController,
    ablate_priorities,
)
from wbc.robots import Robot, get_robot
from wbc.solvers import available_solvers, weight_shares
from wbc.tasks import DefaultPrior, FrameProMPTask, JointPrior

REP_KIND = "wbc.experiments.v_d.reproduction"
REP_VERSION = 3
PATH_STRIDE = 10  # keep every 10th tick of the hand paths in the result file
SAMPLE_RATE = 100.0  # [Hz] of the demonstrations
PRIOR_DEMOS = ("all", "own")  # what the joint prior is learned from (own_prior)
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
    if cfg.priorities not in PRIORITY_ABLATIONS:
        raise UnknownNameError("priorities", str(cfg.priorities), list(PRIORITY_ABLATIONS))
    if cfg.prior_demos not in PRIOR_DEMOS:
        raise UnknownNameError("prior_demos", str(cfg.prior_demos), list(PRIOR_DEMOS))
    if not isinstance(cfg.robust, bool):
        raise InvalidInputError("robust", f"expected true or false, got {cfg.robust!r}")
    if not float(cfg.prior_scale) > 0:
        raise InvalidInputError("prior_scale", f"expected a positive factor, got {cfg.prior_scale}")
    if not isinstance(cfg.stochastic, bool):
        raise InvalidInputError("stochastic", f"expected true or false, got {cfg.stochastic!r}")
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
    names += [f"joint_{n}" for n in names]  # each primitive's demonstrations in joint space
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
            q_demos = [(t, q) for t, q, _ in demos]
            ProMP.fit(q_demos, n_basis=int(d.n_basis)).save(paths[f"joint_{name}"])
            joint_demos += q_demos
        ProMP.fit(joint_demos, n_basis=int(d.n_basis)).save(paths["joint"])
    return {name: ProMP.load(p) for name, p in paths.items()}


#: Joint indices (velocity coordinates) of the iCub's torso and arms in the upper-body model.
TORSO, LEFT_ARM, RIGHT_ARM = np.arange(0, 3), np.arange(3, 10), np.arange(10, 17)


def own_prior(left: ProMP, right: ProMP) -> ProMP:
    """The joint prior of one combination from the two single-arm primitives' joint-space
    ProMPs (``joint_left_<contact>``, ``joint_right_<object>``, all nv joints each): the left
    arm's weights from ``left``, the right arm's from ``right`` (each arm's spread from its
    own demonstrations, not from the demonstrations in which it rested), the torso's the
    moment-matched union of the two (mean ``(μ_L + μ_R)/2``, covariance
    ``(Σ_L + Σ_R)/2 + ¼ δ δᵀ``, ``δ = μ_L − μ_R``: the Gaussian of the 20 demonstrations
    together); no cross-covariance between the three blocks. Duration: the mean of the two."""
    if left.n_dims != right.n_dims or left.n_basis != right.n_basis:
        raise InvalidInputError("right", "the two joint ProMPs must have the same shape")
    N = left.n_basis
    idx = {
        "torso": np.concatenate([np.arange(j * N, (j + 1) * N) for j in TORSO]),
        "left": np.concatenate([np.arange(j * N, (j + 1) * N) for j in LEFT_ARM]),
        "right": np.concatenate([np.arange(j * N, (j + 1) * N) for j in RIGHT_ARM]),
    }
    mean = np.zeros(left.n_weights)
    cov = np.zeros((left.n_weights, left.n_weights))
    for key, pm in (("left", left), ("right", right)):
        ix = idx[key]
        mean[ix] = pm.mean_w[ix]
        cov[np.ix_(ix, ix)] = pm.cov_w[np.ix_(ix, ix)]
    ix = idx["torso"]
    mu_l, mu_r = left.mean_w[ix], right.mean_w[ix]
    delta = mu_l - mu_r
    mean[ix] = 0.5 * (mu_l + mu_r)
    cov[np.ix_(ix, ix)] = 0.5 * (
        left.cov_w[np.ix_(ix, ix)] + right.cov_w[np.ix_(ix, ix)]
    ) + 0.25 * np.outer(delta, delta)
    duration = 0.5 * (left.duration + right.duration)
    return ProMP(mean, cov, duration, left.basis, left.n_dims)


# ---------------------------------------------------------------------------- reproduction


def build(cfg: DictConfig, prims: dict[str, ProMP], i: int):
    """``(prior, tasks)`` of reproduction ``i``: the two hand tasks, their controllers'
    priorities ablated as ``cfg.priorities`` says (:func:`wbc.promp.ablate_priorities`; the
    prior's never), every controller given a generator seeded by ``(seed, 1, i)`` when
    ``cfg.stochastic`` (commands sampled), none otherwise (the mean command). The joint
    prior's priority is ``prior_scale`` times the learned one (``K_ref`` × √c)."""
    dt = float(cfg.dt)
    rng = np.random.default_rng([int(cfg.seed), 1, i]) if bool(cfg.stochastic) else None
    left, right = prims[f"left_{cfg.contact}"], prims[f"right_{cfg.object}"]
    robust = bool(cfg.robust)
    ctrls = ablate_priorities(
        [
            ProMPController(left, dt, robust=robust, rng=rng),
            ProMPController(right, dt, robust=robust, rng=rng),
        ],
        str(cfg.priorities),
    )
    tasks = [
        PointProMPTask("left", "l_hand", LEFT_CONTACT_POINT, ctrls[0]),
        FrameProMPTask("right", scene.RIGHT, ctrls[1]),
    ]
    if cfg.prior == "joint":
        gains = tuple(np.sqrt(float(cfg.prior_scale)) * np.asarray(DEFAULT_PRIORITY_GAINS))
        if cfg.prior_demos == "own":
            pm = own_prior(prims[f"joint_left_{cfg.contact}"], prims[f"joint_right_{cfg.object}"])
        else:
            pm = prims["joint"]
        prior = JointPrior(ProMPController(pm, dt, priority_gains=gains, rng=rng))
    else:
        prior = DefaultPrior(kd=float(cfg.default_prior.kd), sigma=float(cfg.default_prior.sigma))
    return prior, tasks


def _controller(cfg: DictConfig, robot: Robot, prior, tasks) -> Controller:
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    return Controller(
        robot.model, prior, tasks, str(cfg.solver.name), dt=float(cfg.dt), solver_options=options
    )


def _start(cfg: DictConfig, robot: Robot, prims: dict[str, ProMP], i: int):
    """``(plant, q0, duration)`` of reproduction ``i``: the scene's plant, ``q_home``
    perturbed by N(0, init_noise²) per joint (seeded by ``(seed, i)``), and the primitives'
    duration plus ``settle`` [s]."""
    plant = robot.plant(dt=float(cfg.dt), spec=scene.build_spec(robot))
    rng = np.random.default_rng([int(cfg.seed), i])
    q0 = robot.q_home + rng.normal(0.0, float(cfg.init_noise), robot.model.nv)
    q0 = np.clip(q0, robot.model.q_min, robot.model.q_max)
    left, right = prims[f"left_{cfg.contact}"], prims[f"right_{cfg.object}"]
    return plant, q0, max(left.duration, right.duration) + float(cfg.settle)


def reproduce(cfg: DictConfig, robot: Robot, prims: dict[str, ProMP], i: int) -> dict:
    """Reproduction ``i`` of the cell; returns its result record."""
    ctrl = _controller(cfg, robot, *build(cfg, prims, i))
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    plant, q0, duration = _start(cfg, robot, prims, i)
    goal_l, goal_r = scene.contact_target(cfg.contact), scene.object_target(cfg.object)
    record = {
        "contact_location": cfg.contact,
        "object": cfg.object,
        "solver": cfg.solver.name,
        "options": options,
        "prior": cfg.prior,
        "prior_demos": str(cfg.prior_demos),
        "prior_scale": float(cfg.prior_scale),
        "robust": bool(cfg.robust),
        "priorities": str(cfg.priorities),
        "stochastic": bool(cfg.stochastic),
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
        **roll.limits_summary(),
        "times": roll.times[::PATH_STRIDE],
        "left_path": xl[::PATH_STRIDE],
        "right_path": xr[::PATH_STRIDE],
    }


def rep_path(cfg: DictConfig, i: int) -> Path:
    opts = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    key = "__".join(
        [str(cfg.solver.name), f"prior={cfg.prior}", f"priorities={cfg.priorities}"]
        + ([f"prior_scale={float(cfg.prior_scale):g}"] if float(cfg.prior_scale) != 1.0 else [])
        + ([f"prior_demos={cfg.prior_demos}"] if cfg.prior_demos != "all" else [])
        + (["robust"] if cfg.robust else [])
        + (["sampled"] if cfg.stochastic else [])
        + [f"{k}={opts[k]}" for k in sorted(opts)]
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


def trace(cfg: DictConfig, i: int = 0) -> dict:
    """The priorities along reproduction ``i`` of the cell: the share of each task and of
    the prior (:func:`wbc.solvers.weight_shares`) at every control tick, the square root of
    the diagonal of each hand task's priority covariance on its controller's grid [m/s²],
    and the demonstrated position sd (T, 3) [m] of each primitive.

    Returns ``{"times": (T,), "shares": {name: (T,)}, "priority_sd": {task: (G, 3)},
    "priority_times": {task: (G,)}, "sd": {task: (T, 3)}}``."""
    check_config(cfg)
    robot = get_robot(cfg.robot.name)
    prims = load_library(cfg, robot)
    prior, tasks = build(cfg, prims, i)
    ctrl = _controller(cfg, robot, prior, tasks)
    plant, q0, duration = _start(cfg, robot, prims, i)
    roll = simulate(plant, ctrl, duration, q0=q0, record=())
    shares: dict[str, list[float]] = {}
    for t, q, qd in zip(roll.times, roll.q, roll.qd):
        for name, s in weight_shares(ctrl.problem(float(t), q, qd)).items():
            shares.setdefault(name, []).append(s)
    times = np.asarray(roll.times)
    prio = {
        t.name: np.sqrt(np.diagonal(t.controller.priority_series(), axis1=1, axis2=2))
        for t in tasks
    }  # (n_grid, 3) [m/s²] on each controller's grid
    names = {"left": f"left_{cfg.contact}", "right": f"right_{cfg.object}"}
    return {
        "contact": str(cfg.contact),
        "object": str(cfg.object),
        "priorities": str(cfg.priorities),
        "times": times,
        "n_joints": int(robot.model.nv),
        "shares": {k: np.asarray(v) for k, v in shares.items()},
        "priority_sd": prio,
        "priority_times": {t.name: t.controller.grid for t in tasks},
        "sd": {
            k: np.sqrt(
                np.diagonal(prims[p].cov(np.minimum(times, prims[p].duration)), axis1=1, axis2=2)
            )[:, :3]
            for k, p in names.items()
        },
    }


main = hydra_cli("v_d", run)


if __name__ == "__main__":
    main()
