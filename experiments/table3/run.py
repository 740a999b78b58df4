"""One Table III cell: one reproduction of a primitive with one method, in MuJoCo.

A reproduction ``rep``: the object is drawn in the area (from ``[seed, rep]``, so every
method sees the same objects), the library primitive (end-effector ProMP) is conditioned on
the object's target at its end, the wall stands in the scene, and the Panda is simulated
under torque control (inverse dynamics of the solver's command). With ``adapt`` the
avoidance primitive is a second task on the same end effector; the solver combines the two.

Variants, each a config key (:class:`experiments.table3.Table3Config`): ``robust`` (the ProMP
controllers' robust tracking, paper Sec. III-D; on by default), ``priority`` (the priority
ablation of the two ProMP tasks, :data:`wbc.promp.PRIORITY_ABLATIONS`), ``stochastic``
(commands sampled from the ProMP controllers' Gaussians, seeded per reproduction),
``mismatch.enabled`` (a plant that is not the controller's model:
:mod:`experiments.table3.mismatch`) and ``seed`` (which objects are drawn).

The prior over joint accelerations is ``DefaultPrior``, ``N(−kd q̇, σ² I)`` (a damping prior),
not a joint-space ProMP learned from the demonstrations.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.table3 import library, mismatch, scene
from experiments.table3.tasks import FrameMeanTrajectoryTask
from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, UnknownNameError, WbcError
from wbc.promp import PRIORITY_ABLATIONS, ProMP, ProMPController, ablate_priorities
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import DefaultPrior, FrameProMPTask

PATH_STRIDE = 10  # keep every 10th tick of the end-effector path (and of q) in the record
MAX_CONTACT_POINTS = 40  # at most this many contact points with the wall in the record
#: The values of ``priority``: learned | time_average | equal | literal.
PRIORITIES = tuple(PRIORITY_ABLATIONS)
#: The values of ``tracking`` and ``nullspace_order``.
TRACKINGS = ("auto", "promp", "mean")
NULLSPACE_ORDERS = ("avoidance_first", "library_first")
#: The paper's "standard approaches": they follow the primitives' means (tracking=auto).
MEAN_TRACKING = ("damped", "nullspace")


def method_label(cfg: DictConfig) -> str:
    """``before`` (library primitive alone) or the solver's name."""
    return "before" if not cfg.adapt else str(cfg.solver.name)


def tracking(cfg: DictConfig) -> str:
    """How the tasks follow their primitives: ``promp`` (the ProMP's stochastic controller,
    its covariance handed to the solver) or ``mean`` (the mean trajectory with fixed gains:
    the paper's standard approaches). ``auto``: ``mean`` for damped and nullspace."""
    if cfg.tracking != "auto":
        return str(cfg.tracking)
    return "mean" if cfg.adapt and cfg.solver.name in MEAN_TRACKING else "promp"


def check(cfg: DictConfig) -> None:
    """Typed errors for what the schema cannot say (a name in a list, a value in a range),
    naming the key."""
    if cfg.primitive not in scene.PRIMITIVES:
        raise UnknownNameError("primitive", str(cfg.primitive), scene.PRIMITIVES)
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", str(cfg.solver.name), available_solvers())
    if cfg.tracking not in TRACKINGS:
        raise UnknownNameError("tracking", str(cfg.tracking), TRACKINGS)
    if cfg.nullspace_order not in NULLSPACE_ORDERS:
        raise UnknownNameError("nullspace_order", str(cfg.nullspace_order), NULLSPACE_ORDERS)
    if cfg.priority not in PRIORITIES:
        raise UnknownNameError("priority", str(cfg.priority), PRIORITIES)
    if tracking(cfg) == "mean" and (cfg.priority != "learned" or cfg.stochastic):
        key = "priority" if cfg.priority != "learned" else "stochastic"
        raise InvalidInputError(
            key, "applies to the ProMP controllers (tracking=promp); this run tracks the means"
        )
    if cfg.mismatch.enabled:
        mismatch.check(cfg.mismatch)
    if cfg.rep < 0:
        raise InvalidInputError("rep", f"expected a reproduction index >= 0, got {cfg.rep}")
    if cfg.n_reproductions < 1:
        raise InvalidInputError(
            "n_reproductions", f"expected a positive integer, got {cfg.n_reproductions}"
        )
    for key in ("dt", "mean_kp", "condition_cov"):
        if not cfg[key] > 0:
            raise InvalidInputError(key, f"expected a positive number, got {cfg[key]}")
    for key in ("n_demos", "n_basis"):
        if cfg.library[key] < 2:
            raise InvalidInputError(
                f"library.{key}", f"expected at least 2, got {cfg.library[key]}"
            )


def library_folder(cfg: DictConfig) -> Path:
    """Where the library of ``cfg`` is learned to: ``<out>/library/<robot>_seed…``."""
    lib = cfg.library
    name = f"{cfg.robot.name}_seed{lib.seed}_demos{lib.n_demos}_basis{lib.n_basis}"
    return Path(cfg.out) / "library" / name


@functools.lru_cache(maxsize=4)
def robot_named(name: str):
    """The robot ``name``, built once per process (a sweep's worker runs many cells)."""
    return get_robot(name)


@functools.lru_cache(maxsize=4)
def _library(folder: str, robot_name: str, n_demos: int, n_basis: int, seed: int):
    paths = library.build_library(
        robot_named(robot_name), Path(folder), n_demos=n_demos, n_basis=n_basis, seed=seed
    )
    return {name: ProMP.load(path) for name, path in paths.items()}


def load_library(cfg: DictConfig, robot=None) -> dict[str, ProMP]:
    """The four primitives, learned on first use (``prepare``) and read from their files
    afterwards (once per process). ``robot`` must be ``cfg.robot.name``'s (kept for callers
    that hold one)."""
    lib = cfg.library
    prims = _library(
        str(library_folder(cfg)), str(cfg.robot.name), lib.n_demos, lib.n_basis, lib.seed
    )
    return dict(prims)


def task_controllers(cfg: DictConfig, prims: dict[str, ProMP], lib: ProMP, i: int) -> dict:
    """The ProMP controllers of the run's tasks (``library``, and ``avoidance`` with
    ``adapt``), with the run's priority ablation and, if ``stochastic``, each its own
    generator seeded from ``[seed, i, 1]`` (reproduction ``i``)."""
    pms = {"library": lib}
    if cfg.adapt:
        pms["avoidance"] = prims[library.AVOIDANCE]
    rngs = [None] * len(pms)
    if cfg.stochastic:
        seq = np.random.SeedSequence([cfg.seed, i, 1])
        rngs = [np.random.default_rng(s) for s in seq.spawn(len(pms))]
    ctrls = [
        ProMPController(pm, cfg.dt, robust=cfg.robust, rng=r) for pm, r in zip(pms.values(), rngs)
    ]
    if cfg.priority != "learned":
        ctrls = ablate_priorities(ctrls, str(cfg.priority))
    return dict(zip(pms, ctrls))


def build_controller(cfg: DictConfig, robot, prims: dict[str, ProMP], lib: ProMP, i: int):
    """The whole-body controller of reproduction ``i``: prior, tasks (avoidance first for
    ``nullspace`` with ``avoidance_first``), solver."""
    if tracking(cfg) == "mean":
        pms = {"library": lib}
        if cfg.adapt:
            pms["avoidance"] = prims[library.AVOIDANCE]
        tasks = {
            n: FrameMeanTrajectoryTask(n, robot.ee_frame, pm, cfg.dt, kp=cfg.mean_kp)
            for n, pm in pms.items()
        }
    else:
        tasks = {
            n: FrameProMPTask(n, robot.ee_frame, c)
            for n, c in task_controllers(cfg, prims, lib, i).items()
        }
    order = list(tasks.values())
    if cfg.adapt and cfg.solver.name == "nullspace" and cfg.nullspace_order == "avoidance_first":
        order = order[::-1]
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    return Controller(
        robot.model,
        DefaultPrior(kd=cfg.prior.kd, sigma=cfg.prior.sigma),
        order,
        str(cfg.solver.name),
        dt=cfg.dt,
        solver_options=options,
    )


def conditioned_library(cfg: DictConfig, prims: dict[str, ProMP], i: int):
    """Reproduction ``i``'s object (x, y) [m], target (3,) [m] and the library primitive
    conditioned on reaching that target at its end."""
    obj = scene.sample_object(np.random.default_rng([cfg.seed, i]))
    goal = scene.target(cfg.primitive, obj)
    lib = prims[cfg.primitive]
    lib = lib.condition(lib.duration, goal, cov=cfg.condition_cov * np.eye(3))
    return obj, goal, lib


def reproduce(cfg: DictConfig, robot, prims: dict[str, ProMP], i: int) -> dict:
    """Reproduction ``i`` of the cell's method; returns its record (JSON-able, no NaN).

    Beside the scores (``contact``, ``final_error_cm``; None when the solver or the
    simulation failed, ``failure`` says why), the record keeps what the figures draw from:
    the end-effector ``path`` (M, 3) [m] and the joint positions ``q`` (M, 7) [rad] every
    :data:`PATH_STRIDE` ticks (``path_dt`` [s] apart; true positions on a mismatched plant),
    and up to :data:`MAX_CONTACT_POINTS` world points (P, 3) [m] where the robot touched the
    wall (``contact_points``, evenly chosen among the contacts)."""
    obj, goal, lib = conditioned_library(cfg, prims, i)
    duration = lib.duration
    if cfg.adapt:
        duration = min(duration, prims[library.AVOIDANCE].duration)
    ctrl = build_controller(cfg, robot, prims, lib, i)
    spec = scene.build_spec(robot, obstacle=True, primitive=cfg.primitive, obj=obj)
    drawn = None
    if cfg.mismatch.enabled:
        plant, drawn = mismatch.mismatched_plant(
            robot, spec, cfg.dt, cfg.mismatch, np.random.default_rng([cfg.seed, i, 2])
        )
    else:
        plant = robot.plant(dt=cfg.dt, spec=spec)
    failure = ""
    try:
        roll = simulate(plant, ctrl, duration)
    except WbcError as exc:  # a solver that fails, a simulation that blows up: recorded
        roll, failure = None, f"{type(exc).__name__}: {exc}"
    finally:
        plant.close()
    record = {
        "method": method_label(cfg),
        "tracking": tracking(cfg),
        "robust": bool(cfg.robust) and tracking(cfg) == "promp",
        "mismatch_drawn": drawn,
        "index": i,
        "object": obj,
        "target": goal,
        "failure": failure,
    }
    if roll is None:
        return {**record, "contact": None, "final_error_cm": None}
    hits = [k for k, g in enumerate(roll.contact_geoms) if scene.OBSTACLE in g]
    ticks = roll.contact_tick[hits]
    if cfg.mismatch.enabled:  # scored where the robot was, not where its sensors said
        q = np.asarray(plant.q_log)
        path = true_path(robot, q)
    else:
        q = roll.q
        path = roll.task_positions["library"]  # (N, 3) end-effector positions [m]
    points = roll.contact_position[hits]
    if points.shape[0] > MAX_CONTACT_POINTS:
        points = points[np.linspace(0, points.shape[0] - 1, MAX_CONTACT_POINTS).astype(int)]
    return {
        **record,
        "contact": bool(hits),
        "n_contact_ticks": int(np.unique(ticks).size),
        "first_contact_s": float(roll.times[ticks.min()]) if hits else None,
        "contact_points": points,
        "final_position": path[-1],
        "final_error_cm": 100.0 * float(np.linalg.norm(path[-1] - goal)),
        "mean_solve_time_us": 1e6 * float(np.mean(roll.solve_time)),
        **roll.limits_summary(),  # saturated_ticks, velocity_exceeded_ticks, peak ratios
        "path_dt": PATH_STRIDE * cfg.dt,
        "path": path[::PATH_STRIDE],
        "q": q[::PATH_STRIDE],
    }


def true_path(robot, q: np.ndarray) -> np.ndarray:
    """End-effector positions (N, 3) [m] of the joint positions ``q`` (N, n) [rad]."""
    model = robot.model
    zero = np.zeros(model.nv)
    out = np.empty((q.shape[0], 3))
    for k, qk in enumerate(q):
        model.update(qk, zero)
        out[k] = model.frame_position(robot.ee_frame)
    return out
