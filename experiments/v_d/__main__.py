"""Reproduce Table II (paper Sec. V-D): ``python -m experiments.v_d [options] [overrides]``.

1. learn the library (10 single-arm demonstrations per contact location and per object, one
   joint-space prior; cached in ``<out>/library``),
2. run the nine contact × object combinations (none demonstrated as a combination) on the
   local cores, with progress,
3. write ``<out>/table2.md``, ``<out>/paths.png`` and ``<out>/summary.json``.

Finished reproductions are kept on disk: run it again and only the missing ones are done
(``--fresh`` starts over). Extra arguments are Hydra overrides of
``experiments/conf/v_d.yaml`` applied to every run (e.g. ``solver=qp seed=3``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from joblib import Parallel, delayed
from omegaconf import DictConfig, OmegaConf

from experiments._common import compose_config
from experiments.v_d import report, run, scene
from wbc.errors import WbcError


def configs(overrides: list[str]) -> list[DictConfig]:
    """One config per combination, composed by Hydra."""
    grid = [[f"contact={c}", f"object={o}"] for c in scene.CONTACTS for o in scene.OBJECTS]
    cfgs = [compose_config("v_d", g + overrides) for g in grid]
    for c in cfgs:
        run.check_config(c)
    return cfgs


def _job(cfg_dict: dict) -> tuple[str, str, list[dict], float]:
    cfg = OmegaConf.create(cfg_dict)
    t0 = time.perf_counter()
    records = run.run(cfg, quiet=True)
    return str(cfg.contact), str(cfg.object), records, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reproductions", type=int, default=5, help="per combination")
    ap.add_argument("--jobs", type=int, default=2, help="parallel runs")
    ap.add_argument("--out", default="results/v_d", help="output folder")
    ap.add_argument("--fresh", action="store_true", help="discard finished reproductions")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for every run")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.fresh and (out / "runs").exists():
        shutil.rmtree(out / "runs")
    overrides = [*args.overrides, f"n_reproductions={args.reproductions}", f"out={out}"]
    try:
        cfgs = configs(overrides)
        t0 = time.perf_counter()
        print(f"learning the library in {out}/library ...", flush=True)
        from wbc.robots import get_robot

        run.load_library(cfgs[0], get_robot(cfgs[0].robot.name))
        print(
            f"  {time.perf_counter() - t0:.1f} s\n{len(cfgs)} combinations × "
            f"{args.reproductions} reproductions on {args.jobs} cores "
            f"(solver {cfgs[0].solver.name}, prior {cfgs[0].prior})",
            flush=True,
        )
        runs = {}
        jobs = (delayed(_job)(OmegaConf.to_container(c, resolve=True)) for c in cfgs)
        results = Parallel(n_jobs=args.jobs, return_as="generator_unordered")(jobs)
        for k, (contact, obj, records, secs) in enumerate(results, 1):
            runs[(contact, obj)] = records
            s = report.stats(records)
            print(
                f"[{k}/{len(cfgs)}] {contact:5s} {obj:6s} left {s['left_error_cm_mean']:5.2f} "
                f"± {s['left_error_cm_std']:4.2f} cm  right {s['right_error_cm_mean']:5.2f} ± "
                f"{s['right_error_cm_std']:4.2f} cm  touched {s['n_touched']}/{len(records)}"
                f"  ({secs:.1f} s)",
                flush=True,
            )
        order = [(c, o) for c in scene.CONTACTS for o in scene.OBJECTS]
        runs = {key: runs[key] for key in order}
        config = {
            "runs": [OmegaConf.to_container(c, resolve=True) for c in cfgs],
            "argv": sys.argv[1:] if argv is None else argv,
        }
        summary = report.write(out, runs, config)
        print("\n" + summary["markdown"])
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {out / 'table2.md'}, {out / 'paths.png'}, {out / 'summary.json'}"
        f"  ({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
