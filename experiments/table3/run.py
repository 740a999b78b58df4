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
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._common import cached_record, hydra_cli
from experiments.table3 import library, scene
from experiments.table3.tasks import FrameMeanTrajectoryTask
from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, UnknownNameError, WbcError
from wbc.promp import ProMP, ProMPController
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import DefaultPrior, FrameProMPTask

REP_KIND = "wbc.experiments.table3.reproduction"
REP_VERSION = 2  # 2: the limits summary (saturated ticks, velocity limits) in each record
#: What the report reads from a record, checked before a saved one is reused.
REP_SCHEMA = {
    "index": int,
    "failure": str,
    "contact": (bool, type(None)),
    "final_error_cm": (float, type(None)),
}
PATH_STRIDE = 10  # keep every 10th tick of the end-effector path in the result file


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


def reproduce(cfg: DictConfig, robot, prims: dict[str, ProMP], i: int) -> dict:
    """Reproduction ``i`` of the run; returns its result record."""
    rng = np.random.default_rng([int(cfg.seed), i])
    obj = scene.sample_object(rng)
    goal = scene.target(cfg.primitive, obj)
    dt = float(cfg.dt)
    lib = prims[cfg.primitive]
    lib = lib.condition(lib.duration, goal, cov=float(cfg.condition_cov) * np.eye(3))
    mean = tracking(cfg) == "mean"

    def make_task(name: str, pm: ProMP):
        if mean:
            return FrameMeanTrajectoryTask(name, robot.ee_frame, pm, dt, kp=float(cfg.mean_kp))
        return FrameProMPTask(name, robot.ee_frame, ProMPController(pm, dt))

    tasks = [make_task("library", lib)]
    duration = lib.duration
    if cfg.adapt:
        avoid = prims[library.AVOIDANCE]
        task = make_task("avoidance", avoid)
        first = cfg.solver.name == "nullspace" and cfg.nullspace_order == "avoidance_first"
        tasks = [task, *tasks] if first else [*tasks, task]
        duration = min(duration, avoid.duration)
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    ctrl = Controller(
        robot.model,
        DefaultPrior(kd=float(cfg.prior.kd), sigma=float(cfg.prior.sigma)),
        tasks,
        str(cfg.solver.name),
        dt=dt,
        solver_options=options,
    )
    plant = robot.plant(
        dt=dt, spec=scene.build_spec(robot, obstacle=True, primitive=cfg.primitive, obj=obj)
    )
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
        "options": options,
        "tracking": tracking(cfg),
        "index": i,
        "object": obj,
        "target": goal,
        "failure": failure,
        "wall_time_s": time.perf_counter() - t0,
    }
    if roll is None:
        return {**record, "contact": None, "final_error_cm": float("nan")}
    hits = [k for k, g in zip(roll.contact_tick, roll.contact_geoms) if scene.OBSTACLE in g]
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
