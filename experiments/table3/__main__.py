"""Reproduce Table III (paper Sec. V-E): ``python -m experiments.table3 [options] [overrides]``.

1. learn the library (three primitives and the avoidance primitive, 10 demonstrations each;
   cached in ``<out>/library``),
2. run every (primitive × method) on the local cores, with progress: before adaptation,
   ``bayesian``, ``qp``, ``nullspace``, and ``damped`` for each λ of the sweep,
3. write ``<out>/table3.md``, ``<out>/paths.png``, ``<out>/summary.json`` and a few frames.

Finished reproductions are kept on disk: run it again and only the missing ones are done
(``--fresh`` starts over). Extra arguments are Hydra overrides of
``experiments/conf/table3.yaml`` applied to every run (e.g. ``dt=0.001 seed=3``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed
from omegaconf import DictConfig, OmegaConf

from experiments._common import compose_config, end_with_parent
from experiments.table3 import library, report, run, scene
from wbc.errors import WbcError

DEFAULT_LAMBDAS = (1e-2, 1e-1, 1.0, 10.0, 100.0)


def configs(overrides: list[str], lambdas) -> list[DictConfig]:
    """One config per run of the table, composed by Hydra from the config groups."""
    grid = []
    for prim in scene.PRIMITIVES:
        grid.append([f"primitive={prim}", "adapt=false", "solver=bayesian"])
        for solver in ("bayesian", "qp", "nullspace"):
            grid.append([f"primitive={prim}", f"solver={solver}"])
        for lam in lambdas:
            grid.append([f"primitive={prim}", "solver=damped", f"solver.options.lam={lam}"])
    return [compose_config("table3", g + overrides) for g in grid]


def _job(cfg_dict: dict) -> tuple[str, str, list[dict], float]:
    end_with_parent()  # a killed driver leaves no worker running
    cfg = OmegaConf.create(cfg_dict)
    t0 = time.perf_counter()
    records = run.run(cfg, quiet=True)
    return str(cfg.primitive), run.run_key(cfg), records, time.perf_counter() - t0


def render_frames(cfg: DictConfig, out: Path, times=(0.5, 1.0, 1.5, 2.0)) -> Path | None:
    """Frames of reproduction 0 of the bottle, before and after adaptation (bayesian)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wbc.control import Controller, simulate
    from wbc.promp import ProMPController
    from wbc.robots import get_robot
    from wbc.tasks import DefaultPrior, FrameProMPTask

    robot = get_robot(cfg.robot.name)
    prims = run.load_library(cfg, robot)
    obj = scene.sample_object(np.random.default_rng([int(cfg.seed), 0]))
    goal = scene.target("bottle", obj)
    dt = float(cfg.dt)
    lib = prims["bottle"].condition(
        prims["bottle"].duration, goal, cov=float(cfg.condition_cov) * np.eye(3)
    )
    rows = []
    for adapt in (False, True):
        tasks = [FrameProMPTask("library", robot.ee_frame, ProMPController(lib, dt))]
        if adapt:
            tasks.append(
                FrameProMPTask(
                    "avoidance", robot.ee_frame, ProMPController(prims[library.AVOIDANCE], dt)
                )
            )
        spec = scene.build_spec(robot, obstacle=True, primitive="bottle", obj=obj)
        ctrl = Controller(
            robot.model,
            DefaultPrior(kd=float(cfg.prior.kd), sigma=float(cfg.prior.sigma)),
            tasks,
            "bayesian",
            dt=dt,
        )
        plant = robot.plant(dt=dt, spec=spec)
        roll = simulate(plant, ctrl, lib.duration, record=())
        images = []
        for t in times:
            k = min(int(round(t / dt)), roll.times.shape[0] - 1)
            plant.reset(roll.q[k], roll.qd[k])
            images.append(plant.render(camera=scene.CAMERA, width=480, height=360))
        plant.close()
        rows.append(images)
    fig, axes = plt.subplots(2, len(times), figsize=(3.2 * len(times), 5.2))
    for r, (label, images) in enumerate(zip(("before adaptation", "bayesian"), rows)):
        for c, (img, t) in enumerate(zip(images, times)):
            axes[r, c].imshow(img)
            axes[r, c].set_axis_off()
            axes[r, c].set_title(f"{label}, t = {t:.1f} s", fontsize=9)
    fig.tight_layout()
    path = out / "frames_bottle.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reproductions", type=int, default=10, help="per primitive and method")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel runs")
    ap.add_argument(
        "--lambdas",
        type=float,
        nargs="+",
        default=list(DEFAULT_LAMBDAS),
        help="λ values of the damped sweep",
    )
    ap.add_argument("--out", default="results/table3", help="output folder")
    ap.add_argument("--fresh", action="store_true", help="discard finished reproductions")
    ap.add_argument("--no-frames", action="store_true", help="skip the rendered frames")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for every run")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.fresh and (out / "runs").exists():
        shutil.rmtree(out / "runs")
    overrides = [*args.overrides, f"n_reproductions={args.reproductions}", f"out={out}"]
    try:
        cfgs = configs(overrides, args.lambdas)
        t0 = time.perf_counter()
        print(
            f"learning the library (10 demonstrations per primitive) in {out}/library ...",
            flush=True,
        )
        from wbc.robots import get_robot

        run.load_library(cfgs[0], get_robot(cfgs[0].robot.name))
        print(
            f"  {time.perf_counter() - t0:.1f} s\n{len(cfgs)} runs × {args.reproductions} "
            f"reproductions on {args.jobs} cores",
            flush=True,
        )
        runs = {}
        jobs = (delayed(_job)(OmegaConf.to_container(c, resolve=True)) for c in cfgs)
        results = Parallel(n_jobs=args.jobs, return_as="generator_unordered")(jobs)
        for k, (prim, key, records, secs) in enumerate(results, 1):
            runs[(prim, key)] = records
            s = report.stats(records)
            print(
                f"[{k:2d}/{len(cfgs)}] {prim:7s} {key:32s} avoidance {s['avoidance_rate']:.1f}"
                f"  error {s['final_error_cm_mean']:6.2f} ± {s['final_error_cm_std']:5.2f} cm"
                f"  saturated {s.get('saturated_ticks', 0)} ticks"
                f"  ({secs:.1f} s)",
                flush=True,
            )
        runs = dict(sorted(runs.items()))
        config = {
            "runs": [OmegaConf.to_container(c, resolve=True) for c in cfgs],
            "lambdas": args.lambdas,
            "argv": sys.argv[1:] if argv is None else argv,
        }
        summary = report.write(out, runs, config)
        print("\n" + summary["markdown"])
        frames = None if args.no_frames else render_frames(cfgs[0], out)
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {out / 'table3.md'}, {out / 'paths.png'}, {out / 'summary.json'}"
        + (f", {frames}" if frames else "")
        + f"  ({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
