"""One Table II reproduction: a contact location × an object, in MuJoCo.

    python -m experiments v_d_fixed cell contact=green object=cake solver=qp rep=0

The teacher demonstrates one arm at a time (:mod:`wbc.demonstrations`: a smooth path from a
start near home, scattered like the reproductions' start, through a via-point, turned into
joint motion by inverse kinematics on the Pinocchio model, the other arm resting): 10
demonstrations per contact location (the left hand's contact point,
:data:`~experiments.v_d_fixed.tasks.LEFT_CONTACT_POINT`, from above onto the table) and per object
(right palm, ``r_gripper``), their end points scattered by ``demos.target_noise``. From them:
one ProMP per task and one joint-space ProMP of all 60 demonstrations, the prior. A
reproduction runs the two hand ProMPs together, prioritised by the solver over the joint
prior, in a combination that was never demonstrated, and records the task errors at the end
of the primitives against the nominal targets and the contacts between the left hand and the
table.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.v_d_fixed import scene
from experiments.v_d_fixed.tasks import (
    LEFT_CONTACT_FRAME,
    LEFT_CONTACT_POINT,
    HandPointModel,
    PointProMPTask,
)
from wbc._io import atomic_open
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

PATH_STRIDE = 10  # keep every 10th tick of the hand paths in the result file
SAMPLE_RATE = 100.0  # [Hz] of the demonstrations
PRIOR_DEMOS = ("all", "own")  # what the joint prior is learned from (own_prior)
PRIORS = ("joint", "default")  # the prior of the whole body (build)
HAND_GEOMS = ("l_hand_palm",)  # the left hand's geometry that must touch the table


def check_values(cfg: DictConfig) -> None:
    """The checks a typed schema cannot express (a name in a list, a value in a range):
    typed errors naming the key. The types themselves are the schema's
    (:class:`experiments.v_d_fixed.VDConfig`)."""
    names = {
        "contact": (cfg.contact, list(scene.CONTACTS)),
        "object": (cfg.object, list(scene.OBJECTS)),
        "solver.name": (cfg.solver.name, available_solvers()),
        "prior": (cfg.prior, list(PRIORS)),
        "priorities": (cfg.priorities, list(PRIORITY_ABLATIONS)),
        "prior_demos": (cfg.prior_demos, list(PRIOR_DEMOS)),
    }
    for key, (value, known) in names.items():
        if value not in known:
            raise UnknownNameError(key, str(value), known)
    positive = {
        "prior_scale": (cfg.prior_scale, "a positive factor"),
        "dt": (cfg.dt, "a positive step [s]"),
        "demos.duration": (cfg.demos.duration, "a positive duration [s]"),
    }
    for key, (value, what) in positive.items():
        if not value > 0:
            raise InvalidInputError(key, f"expected {what}, got {value}")
    at_least = {
        "n_reproductions": (cfg.n_reproductions, 1),
        "rep": (cfg.rep, 0),
        "demos.n_demos": (cfg.demos.n_demos, 2),
        "demos.n_basis": (cfg.demos.n_basis, 2),
    }
    for key, (value, low) in at_least.items():
        if value < low:
            raise InvalidInputError(key, f"expected an integer >= {low}, got {value}")
    for key in ("init_noise", "settle", "demos.target_noise", "demos.via_noise"):
        value = OmegaConf.select(cfg, key)
        if not value >= 0:
            raise InvalidInputError(key, f"expected a value >= 0, got {value}")


# ---------------------------------------------------------------------------- demonstrations


def demonstrate(
    robot: Robot, frame: str, target: np.ndarray, n: int, rng: np.random.Generator, cfg
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``n`` single-arm demonstrations of ``frame`` reaching ``target`` [m]:
    ``(times, q, x)`` each, ``x`` the frame's path (T, 3), ``q`` (T, nv). ``cfg``: the
    ``demos`` group (:class:`experiments.v_d_fixed.DemosConfig`). The left hand
    (``LEFT_CONTACT_FRAME``) comes from above: a via-point ``approach_height`` over the
    contact location at ``approach_at`` of the duration, then down to the table."""
    model = HandPointModel(robot.model)
    left = frame == LEFT_CONTACT_FRAME
    out = []
    for _ in range(n):
        # each demonstration starts near home, scattered like the reproductions' start: a
        # ProMP whose start has no variance fights any initial offset with huge gains
        q_start = robot.q_home + rng.normal(0.0, cfg.start_noise, model.nv)
        q_start = np.clip(q_start, model.q_min, model.q_max)
        model.update(q_start, np.zeros(model.nv))
        home = model.frame_position(frame)
        duration = cfg.duration * rng.uniform(0.95, 1.05)
        t = np.linspace(0.0, duration, round(duration * SAMPLE_RATE) + 1)
        goal = target + rng.normal(0.0, cfg.target_noise, 3)
        if left:  # from above: a via-point over the contact location, then straight down
            via = goal + rng.normal(0.0, 0.5 * cfg.via_noise, 3)
            via[2] = goal[2] + cfg.approach_height
            t_via = cfg.approach_at * duration
        else:
            via = 0.5 * (home + goal) + rng.normal(0.0, cfg.via_noise, 3)
            via[2] = max(home[2], goal[2]) + 0.04 + rng.normal(0.0, 0.5 * cfg.via_noise)
            t_via = 0.5 * duration
        x, _, _ = smooth_path([0.0, t_via, duration], np.array([home, via, goal]), t)
        q = inverse_kinematics_path(model, frame, x, q_start)
        out.append((t, q, x))
    return out


def library_key(cfg: DictConfig) -> str:
    """What the library is learned from, as a short hash: the robot and every ``demos``
    value (resolved: ``demos.start_noise`` follows ``init_noise``)."""
    what = {
        "robot": OmegaConf.to_container(cfg.robot, resolve=True),
        "demos": OmegaConf.to_container(cfg.demos, resolve=True),
    }
    text = json.dumps(what, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def library_folder(cfg: DictConfig) -> Path:
    """``<out>/library/seed<s>_demos<n>_basis<N>-<hash>``: one folder per :func:`library_key`
    (another noise, duration or robot is another library, not the cached one)."""
    d = cfg.demos
    name = f"seed{d.seed}_demos{d.n_demos}_basis{d.n_basis}-{library_key(cfg)}"
    return Path(cfg.out) / "library" / name


def load_library(cfg: DictConfig, robot: Robot) -> dict[str, ProMP]:
    """The primitives ``left_<contact>``, ``right_<object>``, their joint-space ProMPs
    ``joint_left_<contact>``, ``joint_right_<object>`` and ``joint`` (the prior, of all the
    demonstrations), learned on first use and read from :func:`library_folder` afterwards
    (each file written atomically: two processes learning it at once write the same)."""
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
            rng = np.random.default_rng([d.seed, i])
            demos = demonstrate(robot, frame, target, d.n_demos, rng, d)
            ProMP.fit([(t, x) for t, _, x in demos], n_basis=d.n_basis).save(paths[name])
            q_demos = [(t, q) for t, q, _ in demos]
            ProMP.fit(q_demos, n_basis=d.n_basis).save(paths[f"joint_{name}"])
            joint_demos += q_demos
        ProMP.fit(joint_demos, n_basis=d.n_basis).save(paths["joint"])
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
    dt = cfg.dt
    rng = np.random.default_rng([cfg.seed, 1, i]) if cfg.stochastic else None
    left, right = prims[f"left_{cfg.contact}"], prims[f"right_{cfg.object}"]
    ctrls = ablate_priorities(
        [
            ProMPController(left, dt, robust=cfg.robust, rng=rng),
            ProMPController(right, dt, robust=cfg.robust, rng=rng),
        ],
        cfg.priorities,
    )
    tasks = [
        PointProMPTask("left", "l_hand", LEFT_CONTACT_POINT, ctrls[0]),
        FrameProMPTask("right", scene.RIGHT, ctrls[1]),
    ]
    if cfg.prior == "joint":
        gains = tuple(np.sqrt(cfg.prior_scale) * np.asarray(DEFAULT_PRIORITY_GAINS))
        if cfg.prior_demos == "own":
            pm = own_prior(prims[f"joint_left_{cfg.contact}"], prims[f"joint_right_{cfg.object}"])
        else:
            pm = prims["joint"]
        prior = JointPrior(ProMPController(pm, dt, priority_gains=gains, rng=rng))
    else:
        prior = DefaultPrior(kd=cfg.default_prior.kd, sigma=cfg.default_prior.sigma)
    return prior, tasks


def _controller(cfg: DictConfig, robot: Robot, prior, tasks) -> Controller:
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    return Controller(robot.model, prior, tasks, cfg.solver.name, dt=cfg.dt, solver_options=options)


def _start(cfg: DictConfig, robot: Robot, prims: dict[str, ProMP], i: int):
    """``(plant, q0, duration)`` of reproduction ``i``: the scene's plant, ``q_home``
    perturbed by N(0, init_noise²) per joint (seeded by ``(seed, i)``), and the primitives'
    duration plus ``settle`` [s]."""
    plant = robot.plant(dt=cfg.dt, spec=scene.build_spec(robot))
    rng = np.random.default_rng([cfg.seed, i])
    q0 = robot.q_home + rng.normal(0.0, cfg.init_noise, robot.model.nv)
    q0 = np.clip(q0, robot.model.q_min, robot.model.q_max)
    left, right = prims[f"left_{cfg.contact}"], prims[f"right_{cfg.object}"]
    return plant, q0, max(left.duration, right.duration) + cfg.settle


def reproduce(cfg: DictConfig, robot: Robot, prims: dict[str, ProMP], i: int) -> dict:
    """Reproduction ``i`` of the cell; returns its result record (JSON-able: a failed
    reproduction has ``failure`` set and ``None`` errors). See :func:`reproduce_rollout`."""
    return reproduce_rollout(cfg, robot, prims, i)[0]


def reproduce_rollout(cfg: DictConfig, robot: Robot, prims: dict[str, ProMP], i: int):
    """Reproduction ``i`` of the cell: ``(record, plant, rollout)`` (``rollout`` None when
    the simulation failed).

    Keys: ``left_error_cm``, ``right_error_cm`` (task point to nominal target at the end
    [cm]), ``hand_table_contact`` / ``contact_at_end`` (the left palm touched the table at
    some tick / at the last one), ``first_contact_s`` / ``last_contact_s`` [s] and
    ``first_contact_point`` (3,) [m] (the left task point then), ``n_contact_ticks``,
    ``max_penetration_mm``, ``other_contacts``, the limits summary, and the hand paths
    ``times`` (T,) [s], ``left_path`` / ``right_path`` (T, 3) [m] every ``PATH_STRIDE`` ticks.
    """
    ctrl = _controller(cfg, robot, *build(cfg, prims, i))
    plant, q0, duration = _start(cfg, robot, prims, i)
    goal_l, goal_r = scene.contact_target(cfg.contact), scene.object_target(cfg.object)
    record = {
        "contact_location": cfg.contact,
        "object": cfg.object,
        "solver": cfg.solver.name,
        "priorities": cfg.priorities,
        "stochastic": cfg.stochastic,
        "index": i,
        "left_target": goal_l,
        "right_target": goal_r,
    }
    t0 = time.perf_counter()
    try:
        roll = simulate(plant, ctrl, duration, q0=q0)
    except WbcError as exc:  # a solver failure, a blow-up: recorded
        failed = {
            **record,
            "failure": f"{type(exc).__name__}: {exc}",
            "left_error_cm": None,
            "right_error_cm": None,
            "hand_table_contact": False,
            "contact_at_end": False,
            "first_contact_s": None,
            "other_contacts": [],
        }
        return failed, plant, None
    xl, xr = roll.task_positions["left"], roll.task_positions["right"]
    hits = [
        (int(k), float(dist))
        for k, g, dist in zip(roll.contact_tick, roll.contact_geoms, roll.contact_distance)
        if "table" in g and any(h in g for h in HAND_GEOMS)
    ]
    last = len(roll.times) - 1
    rec = {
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
        "first_contact_point": xl[hits[0][0]] if hits else None,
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
    return rec, plant, roll


#: The film of one reproduction (``kind=media``): a camera in front of the robot, to its
#: left, looking down at both hands and the table; frames of ``frames.png`` at these times
#: [s] (the last one clipped to the end of the run); the video's rate [1/s] and size [px].
MEDIA_CAMERA = {"lookat": (0.3, 0.02, 0.62), "distance": 1.0, "azimuth": 205.0, "elevation": -35.0}
MEDIA_TIMES = (0.0, 1.0, 1.6, 2.0)
MEDIA_FPS = 25.0
MEDIA_SIZE = (480, 360)  # (width, height)


def media(
    cfg: DictConfig,
    folder: Path,
    i: int = 0,
    *,
    fps: float = MEDIA_FPS,
    size: tuple[int, int] = MEDIA_SIZE,
) -> dict:
    """Reproduction ``i`` of the cell filmed: ``folder/frames.npz`` (``frames`` (4, H, W, 3)
    uint8 at ``times`` (4,) [s]: :data:`MEDIA_TIMES`) and ``folder/reproduction.mp4`` (the
    whole run at ``fps`` [1/s]), ``size`` (width, height) [px], from :data:`MEDIA_CAMERA`
    (:mod:`wbc.viz`; the scene
    with its markers, :func:`scene.build_spec` ``visual=True``). Returns the record: the
    file names, the frame times, the reproduction's errors and contact."""
    from wbc.viz import Camera, render_rollout, save_video

    robot = get_robot(cfg.robot.name)
    prims = load_library(cfg, robot)
    rec, _, roll = reproduce_rollout(cfg, robot, prims, i)
    out = {
        key: rec[key]
        for key in ("failure", "left_error_cm", "right_error_cm", "hand_table_contact")
    }
    if roll is None:
        return {**out, "frames": None, "video": None, "frame_times": []}
    view = robot.plant(dt=cfg.dt, spec=scene.build_spec(robot, visual=True))
    cam = Camera(**MEDIA_CAMERA)
    w, h = size
    end = float(roll.times[-1])
    times = np.array([min(t, end) for t in MEDIA_TIMES])
    frames = render_rollout(view, roll, times, camera=cam, width=w, height=h)
    with atomic_open(Path(folder) / "frames.npz", "wb") as f:
        np.savez_compressed(f, frames=frames, times=times)
    video = render_rollout(view, roll, fps=fps, camera=cam, width=w, height=h)
    save_video(video, Path(folder) / "reproduction.mp4", fps=fps)
    return {
        **out,
        "frames": "frames.npz",
        "video": "reproduction.mp4",
        "frame_times": times,
        "end_s": end,  # the last recorded tick [s]
        "n_video_frames": int(video.shape[0]),
    }


def trace(cfg: DictConfig, i: int = 0) -> dict:
    """The priorities along reproduction ``i`` of the cell: the share of each task and of
    the prior (:func:`wbc.solvers.weight_shares`) at every control tick, the square root of
    the diagonal of each hand task's priority covariance on its controller's grid [m/s²],
    and the demonstrated position sd (T, 3) [m] of each primitive.

    Returns ``{"times": (T,), "shares": {name: (T,)}, "priority_sd": {task: (G, 3)},
    "priority_times": {task: (G,)}, "sd": {task: (T, 3)}}``."""
    check_values(cfg)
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
        "contact": cfg.contact,
        "object": cfg.object,
        "priorities": cfg.priorities,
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
