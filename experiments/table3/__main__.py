"""Reproduce Table III (paper Sec. V-E): ``python -m experiments.table3 [options] [overrides]``.

1. learn the library (three primitives and the avoidance primitive, 10 demonstrations each;
   cached in ``<out>/library``),
2. tune ``damped``'s λ: the sweep on the reproductions of ``--tune-seed`` (other objects
   than the scored ones), on the nominal and on the mismatched plant,
3. run every scored (primitive × row) on the local cores, with progress: before adaptation,
   ``bayesian`` and ``qp`` (deterministic and sampled), ``nullspace``, ``damped`` at the
   tuned λ, the priority ablations of ``bayesian`` and ``qp``, and the model-mismatch rows,
4. write ``<out>/table3.md``, ``<out>/paths.png``, ``<out>/priorities.png``,
   ``<out>/summary.json`` and a few frames.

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

from joblib import Parallel, delayed
from omegaconf import DictConfig, OmegaConf

from experiments._common import compose_config, end_with_parent
from experiments.table3 import priorities, report, run, scene
from wbc.errors import InvalidInputError, WbcError

DEFAULT_LAMBDAS = (1e-2, 1e-1, 1.0, 10.0, 100.0)


MISMATCH = "mismatch.enabled=true"


def tuning_configs(overrides: list[str], lambdas, tune_seed: int) -> list[DictConfig]:
    """The λ sweep of ``damped`` on the reproductions of ``tune_seed``, nominal and mismatched."""
    grid = [
        [f"primitive={prim}", "solver=damped", f"solver.options.lam={lam}", *mm]
        for prim in scene.PRIMITIVES
        for mm in ([], [MISMATCH])
        for lam in lambdas
    ]
    return [compose_config("table3", g + overrides + [f"seed={tune_seed}"]) for g in grid]


def configs(overrides: list[str], lam: dict | None = None) -> list[DictConfig]:
    """One config per scored run of the table, composed by Hydra from the config groups.
    ``lam`` maps (primitive, mismatch) to the tuned λ of ``damped`` (no damped rows if None)."""
    grid = []
    for prim in scene.PRIMITIVES:
        p = f"primitive={prim}"
        for mm in ([], [MISMATCH]):
            grid.append([p, "adapt=false", "solver=bayesian", *mm])
            for solver in ("bayesian", "qp"):
                grid.append([p, f"solver={solver}", *mm])
                if solver == "qp" and mm:
                    continue  # qp = bayesian (same objective, no limits): checked on nominal
                grid.append([p, f"solver={solver}", "stochastic=true", *mm])
                grid += [[p, f"solver={solver}", f"priority={a}", *mm] for a in ABLATIONS]
            grid.append([p, "solver=nullspace", *mm])
            # without the robust tracking of Sec. III-D: the ProMP feedback gains alone
            grid.append([p, "solver=bayesian", "robust=false", *mm])
            if not mm:
                grid += [[p, "solver=bayesian", "robust=false", f"priority={a}"] for a in ABLATIONS]
            if lam is not None and (prim, bool(mm)) in lam:
                grid.append([p, "solver=damped", f"solver.options.lam={lam[prim, bool(mm)]}", *mm])
    return [compose_config("table3", g + overrides) for g in grid]


ABLATIONS = [a for a in run.PRIORITIES if a != "learned"]


def run_all(cfgs: list[DictConfig], jobs: int, what: str) -> dict:
    """Run ``cfgs`` on ``jobs`` cores, printing each as it finishes; (primitive, key) → records."""
    runs = {}
    todo = (delayed(_job)(OmegaConf.to_container(c, resolve=True)) for c in cfgs)
    results = Parallel(n_jobs=jobs, return_as="generator_unordered")(todo)
    for k, (prim, key, records, secs) in enumerate(results, 1):
        runs[(prim, key)] = records
        s = report.stats(records)
        print(
            f"{what} [{k:2d}/{len(cfgs)}] {prim:7s} {key:40s} avoidance "
            f"{s['avoidance_rate']:.1f}  error {s['final_error_cm_mean']:6.2f} ± "
            f"{s['final_error_cm_std']:5.2f} cm  saturated {s.get('saturated_ticks', 0)} ticks"
            f"  ({secs:.1f} s)",
            flush=True,
        )
    return runs


def _job(cfg_dict: dict) -> tuple[str, str, list[dict], float]:
    end_with_parent()  # a killed driver leaves no worker running
    cfg = OmegaConf.create(cfg_dict)
    t0 = time.perf_counter()
    records = run.run(cfg, quiet=True)
    return str(cfg.primitive), run.run_key(cfg), records, time.perf_counter() - t0


def render_frames(cfg: DictConfig, out: Path, times=(0.5, 1.0, 1.5, 2.0)) -> Path | None:
    """Frames of reproduction 0 of the bottle, before and after adaptation (``cfg``'s solver,
    nominal plant)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wbc.control import simulate
    from wbc.robots import get_robot

    robot = get_robot(cfg.robot.name)
    prims = run.load_library(cfg, robot)
    cfg = OmegaConf.merge(cfg, {"primitive": "bottle", "adapt": False})
    obj, _, lib = run.conditioned_library(cfg, prims, 0)
    dt = float(cfg.dt)
    rows = []
    for adapt in (False, True):
        cfg.adapt = adapt
        ctrl = run.build_controller(cfg, robot, prims, lib, 0)
        spec = scene.build_spec(robot, obstacle=True, primitive="bottle", obj=obj)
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
    ap.add_argument(
        "--tune-seed",
        type=int,
        default=None,
        help="seed of the reproductions λ is tuned on (default: the scored seed + 1)",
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
        base = compose_config("table3", overrides)
        seed = int(base.seed)
        tune_seed = seed + 1 if args.tune_seed is None else int(args.tune_seed)
        if tune_seed == seed:
            raise InvalidInputError(
                "--tune-seed", f"must differ from the scored seed {seed}: λ is tuned on others"
            )
        t0 = time.perf_counter()
        print(
            f"learning the library (10 demonstrations per primitive) in {out}/library ...",
            flush=True,
        )
        from wbc.robots import get_robot

        run.load_library(base, get_robot(base.robot.name))
        tuning = tuning_configs(overrides, args.lambdas, tune_seed)
        print(
            f"  {time.perf_counter() - t0:.1f} s\ntuning λ of damped: {len(tuning)} runs × "
            f"{args.reproductions} reproductions (seed {tune_seed}) on {args.jobs} cores",
            flush=True,
        )
        tune_runs = run_all(tuning, args.jobs, "tune")
        lam, _ = report.tune_lambda(tune_runs)
        cfgs = configs(overrides, lam)
        print(f"scored: {len(cfgs)} runs × {args.reproductions} reproductions (seed {seed})")
        runs = dict(sorted({**tune_runs, **run_all(cfgs, args.jobs, "run")}.items()))
        config = {
            "runs": [OmegaConf.to_container(c, resolve=True) for c in tuning + cfgs],
            "lambdas": args.lambdas,
            "seed": seed,
            "tune_seed": tune_seed,
            "argv": sys.argv[1:] if argv is None else argv,
        }
        summary = report.write(out, runs, config)
        print("\n" + summary["markdown"])
        fig = priorities.figure(base, out / "priorities.png")
        frames = None if args.no_frames else render_frames(cfgs[0], out)
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {out / 'table3.md'}, {out / 'paths.png'}, {fig}, {out / 'summary.json'}"
        + (f", {frames}" if frames else "")
        + f"  ({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
