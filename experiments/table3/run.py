"""One Table III run: a primitive, a method, ``n_reproductions`` reproductions in MuJoCo.

The configuration is Hydra's (``experiments/conf/table3.yaml``; the solver is one config
group), so a run, or a sweep, is one command::

    python -m experiments.table3.run primitive=peg solver=qp
    python -m experiments.table3.run -m primitive=bottle,peg solver=damped \\
        solver.options.lam=0.001,0.01,0.1 hydra/launcher=joblib hydra.launcher.n_jobs=2

Each reproduction is saved as ``<out>/runs/<primitive>/<method>/rep_XXX.json`` (versioned,
atomic) as soon as it finishes; a run that is started again skips the reproductions whose
file exists, so a killed sweep loses nothing it had finished.

A reproduction: the object is drawn in the area (from ``[seed, i]``, so every method sees
the same objects), the library primitive (end-effector ProMP) is conditioned on the object's
target at its end, the wall stands in the scene, and the Panda is simulated under torque
control (inverse dynamics of the solver's command). With ``adapt`` the avoidance primitive is
a second task on the same end effector; the solver combines the two.

Variants, each a config key (and a part of the run's folder name when not the default):
``robust`` (the ProMP controllers' robust tracking, paper Sec. III-D; on by default),
``priority`` (the priority ablation of the two ProMP tasks, :data:`wbc.promp.PRIORITY_ABLATIONS`),
``stochastic`` (commands sampled from the ProMP controllers' Gaussians, seeded per
reproduction), ``mismatch.enabled`` (a plant that is not the controller's model:
:mod:`experiments.table3.mismatch`) and ``seed`` (which objects are drawn).

The prior over joint accelerations is ``DefaultPrior``, ``N(−kd q̇, σ² I)`` (a damping prior),
not a joint-space ProMP learned from the demonstrations.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._common import cached_record, hydra_cli
from experiments.table3 import library, mismatch, scene
from experiments.table3.tasks import FrameMeanTrajectoryTask
from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, UnknownNameError, WbcError
from wbc.promp import PRIORITY_ABLATIONS, ProMP, ProMPController, ablate_priorities
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import DefaultPrior, FrameProMPTask

REP_KIND = "wbc.experiments.table3.reproduction"
REP_VERSION = 3  # 2: the limits summary (saturated ticks, velocity limits) in each record;
#                 3: the variant (robust, priority, stochastic, mismatch, seed) in each record
#: What the report reads from a record, checked before a saved one is reused.
REP_SCHEMA = {
    "index": int,
    "failure": str,
    "contact": (bool, type(None)),
    "final_error_cm": (float, type(None)),
}
PATH_STRIDE = 10  # keep every 10th tick of the end-effector path in the result file
#: The values of ``priority``: learned | time_average | equal | literal.
PRIORITIES = tuple(PRIORITY_ABLATIONS)


def method_label(cfg: DictConfig) -> str:
    """``before`` (library primitive alone) or the solver's name."""
    return "before" if not cfg.adapt else str(cfg.solver.name)


def tracking(cfg: DictConfig) -> str:
    """How the tasks follow their primitives: ``promp`` (the ProMP's stochastic controller,
    its covariance handed to the solver) or ``mean`` (the mean trajectory with fixed gains:
    the paper's standard approaches). ``auto``: ``mean`` for damped and nullspace."""
    if cfg.tracking != "auto":
        return str(cfg.tracking)
    return "mean" if cfg.adapt and cfg.solver.name in ("damped", "nullspace") else "promp"


def run_key(cfg: DictConfig) -> str:
    """The folder of a run: the method and the settings that make it distinct."""
    opts = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    parts = [method_label(cfg), *(f"{k}={opts[k]}" for k in sorted(opts))]
    if cfg.adapt and cfg.solver.name == "nullspace":
        parts.append(f"order={cfg.nullspace_order}")
    if tracking(cfg) == "mean":
        parts.append(f"mean_kp={cfg.mean_kp:g}")
    if tracking(cfg) == "promp" and not cfg.robust:
        parts.append("robust=false")
    if cfg.priority != "learned":
        parts.append(f"priority={cfg.priority}")
    if cfg.stochastic:
        parts.append("sampled")
    if cfg.mismatch.enabled:
        parts.append("mismatch")
    if int(cfg.seed) != 0:
        parts.append(f"seed={int(cfg.seed)}")
    return "__".join(parts)


def check_config(cfg: DictConfig) -> None:
    """Typed errors for a malformed configuration, naming the key."""
    if cfg.primitive not in scene.PRIMITIVES:
        raise UnknownNameError("primitive", str(cfg.primitive), scene.PRIMITIVES)
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", str(cfg.solver.name), available_solvers())
    if cfg.tracking not in ("auto", "promp", "mean"):
        raise UnknownNameError("tracking", str(cfg.tracking), ["auto", "promp", "mean"])
    if cfg.nullspace_order not in ("avoidance_first", "library_first"):
        raise UnknownNameError(
            "nullspace_order", str(cfg.nullspace_order), ["avoidance_first", "library_first"]
        )
    if cfg.priority not in PRIORITIES:
        raise UnknownNameError("priority", str(cfg.priority), PRIORITIES)
    for key in ("stochastic", "robust", "adapt"):
        if not isinstance(cfg[key], bool):
            raise InvalidInputError(key, f"expected true or false, got {cfg[key]!r}")
    if tracking(cfg) == "mean" and (cfg.priority != "learned" or cfg.stochastic):
        key = "priority" if cfg.priority != "learned" else "stochastic"
        raise InvalidInputError(
            key, "applies to the ProMP controllers (tracking=promp); this run tracks the means"
        )
    if not isinstance(cfg.mismatch.enabled, bool):
        raise InvalidInputError(
            "mismatch.enabled", f"expected true or false, got {cfg.mismatch.enabled!r}"
        )
    if cfg.mismatch.enabled:
        mismatch.check(cfg.mismatch)
    for key in ("n_reproductions",):
        if int(cfg[key]) < 1:
            raise InvalidInputError(key, f"expected a positive integer, got {cfg[key]}")
    if not float(cfg.dt) > 0:
        raise InvalidInputError("dt", f"expected a positive step [s], got {cfg.dt}")


def library_folder(cfg: DictConfig) -> Path:
    lib = cfg.library
    return Path(cfg.out) / "library" / f"seed{lib.seed}_demos{lib.n_demos}_basis{lib.n_basis}"


def load_library(cfg: DictConfig, robot) -> dict[str, ProMP]:
    """The four primitives, learned on first use and read from their files afterwards."""
    paths = library.build_library(
        robot,
        library_folder(cfg),
        n_demos=int(cfg.library.n_demos),
        n_basis=int(cfg.library.n_basis),
        seed=int(cfg.library.seed),
    )
    return {name: ProMP.load(path) for name, path in paths.items()}


def task_controllers(cfg: DictConfig, prims: dict[str, ProMP], lib: ProMP, i: int) -> dict:
    """The ProMP controllers of the run's tasks (``library``, and ``avoidance`` with
    ``adapt``), with the run's priority ablation and, if ``stochastic``, each its own
    generator seeded from ``[seed, i, 1]`` (reproduction ``i``)."""
    dt = float(cfg.dt)
    pms = {"library": lib}
    if cfg.adapt:
        pms["avoidance"] = prims[library.AVOIDANCE]
    rngs = [None] * len(pms)
    if cfg.stochastic:
        seq = np.random.SeedSequence([int(cfg.seed), i, 1])
        rngs = [np.random.default_rng(s) for s in seq.spawn(len(pms))]
    robust = bool(cfg.robust)
    ctrls = [ProMPController(pm, dt, robust=robust, rng=r) for pm, r in zip(pms.values(), rngs)]
    if cfg.priority != "learned":
        ctrls = ablate_priorities(ctrls, str(cfg.priority))
    return dict(zip(pms, ctrls))


def build_controller(cfg: DictConfig, robot, prims: dict[str, ProMP], lib: ProMP, i: int):
    """The whole-body controller of reproduction ``i``: prior, tasks (avoidance first for
    ``nullspace`` with ``avoidance_first``), solver."""
    dt = float(cfg.dt)
    if tracking(cfg) == "mean":
        pms = {"library": lib}
        if cfg.adapt:
            pms["avoidance"] = prims[library.AVOIDANCE]
        tasks = {
            n: FrameMeanTrajectoryTask(n, robot.ee_frame, pm, dt, kp=float(cfg.mean_kp))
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
        DefaultPrior(kd=float(cfg.prior.kd), sigma=float(cfg.prior.sigma)),
        order,
        str(cfg.solver.name),
        dt=dt,
        solver_options=options,
    )


def conditioned_library(cfg: DictConfig, prims: dict[str, ProMP], i: int):
    """Reproduction ``i``'s object (x, y) [m], target (3,) [m] and the library primitive
    conditioned on reaching that target at its end."""
    obj = scene.sample_object(np.random.default_rng([int(cfg.seed), i]))
    goal = scene.target(cfg.primitive, obj)
    lib = prims[cfg.primitive]
    lib = lib.condition(lib.duration, goal, cov=float(cfg.condition_cov) * np.eye(3))
    return obj, goal, lib


def reproduce(cfg: DictConfig, robot, prims: dict[str, ProMP], i: int) -> dict:
    """Reproduction ``i`` of the run; returns its result record."""
    obj, goal, lib = conditioned_library(cfg, prims, i)
    dt = float(cfg.dt)
    duration = lib.duration
    if cfg.adapt:
        duration = min(duration, prims[library.AVOIDANCE].duration)
    ctrl = build_controller(cfg, robot, prims, lib, i)
    spec = scene.build_spec(robot, obstacle=True, primitive=cfg.primitive, obj=obj)
    drawn = None
    if cfg.mismatch.enabled:
        plant, drawn = mismatch.mismatched_plant(
            robot, spec, dt, cfg.mismatch, np.random.default_rng([int(cfg.seed), i, 2])
        )
    else:
        plant = robot.plant(dt=dt, spec=spec)
    t0 = time.perf_counter()
    failure = ""
    try:
        roll = simulate(plant, ctrl, duration)
    except WbcError as exc:  # a solver that fails, a simulation that blows up: recorded
        roll, failure = None, f"{type(exc).__name__}: {exc}"
    record = {
        "primitive": cfg.primitive,
        "method": method_label(cfg),
        "run": run_key(cfg),
        "solver": cfg.solver.name,
        "options": OmegaConf.to_container(cfg.solver.options, resolve=True) or {},
        "tracking": tracking(cfg),
        "robust": bool(cfg.robust) and tracking(cfg) == "promp",
        "priority": str(cfg.priority),
        "stochastic": bool(cfg.stochastic),
        "mismatch": bool(cfg.mismatch.enabled),
        "mismatch_drawn": drawn,
        "seed": int(cfg.seed),
        "index": i,
        "object": obj,
        "target": goal,
        "failure": failure,
        "wall_time_s": time.perf_counter() - t0,
    }
    if roll is None:
        return {**record, "contact": None, "final_error_cm": float("nan")}
    hits = [k for k, g in zip(roll.contact_tick, roll.contact_geoms) if scene.OBSTACLE in g]
    if cfg.mismatch.enabled:  # scored where the robot was, not where its sensors said
        path = true_path(robot, np.asarray(plant.q_log))
    else:
        path = roll.task_positions["library"]  # (N, 3) end-effector positions [m]
    return {
        **record,
        "contact": bool(hits),
        "n_contact_ticks": len(set(int(k) for k in hits)),
        "first_contact_s": float(roll.times[hits[0]]) if hits else None,
        "final_position": path[-1],
        "final_error_cm": 100.0 * float(np.linalg.norm(path[-1] - goal)),
        "mean_solve_time_us": 1e6 * float(np.mean(roll.solve_time)),
        **roll.limits_summary(),  # saturated_ticks, velocity_exceeded_ticks, peak ratios
        "path": path[::PATH_STRIDE],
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


def rep_path(cfg: DictConfig, i: int) -> Path:
    return Path(cfg.out) / "runs" / str(cfg.primitive) / run_key(cfg) / f"rep_{i:03d}.json"


def run(cfg: DictConfig, *, quiet: bool = False) -> list[dict]:
    """All reproductions of a run, skipping those already saved; returns their records."""
    check_config(cfg)
    robot = get_robot(cfg.robot.name)
    prims = load_library(cfg, robot)
    records = []
    n = int(cfg.n_reproductions)
    for i in range(n):
        rec, computed = cached_record(
            rep_path(cfg, i),
            lambda i=i: reproduce(cfg, robot, prims, i),
            cfg,
            kind=REP_KIND,
            version=REP_VERSION,
            schema=REP_SCHEMA,
        )
        records.append(rec)
        if computed and not quiet:
            status = rec["failure"] or (
                f"contact={rec['contact']!s:5s} error={rec['final_error_cm']:6.2f} cm"
            )
            print(f"[{cfg.primitive}/{run_key(cfg)}] {i + 1}/{n} {status}", flush=True)
    return records


main = hydra_cli("table3", run)


if __name__ == "__main__":
    main()
