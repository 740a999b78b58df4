"""Reproduce Table II (paper Sec. V-D): ``python -m experiments.v_d [options] [overrides]``.

1. learn the library (10 single-arm demonstrations per contact location and per object, one
   joint-space prior; cached in ``<out>/library``),
2. run the nine contact × object combinations (none demonstrated as a combination) on the
   local cores, with progress, once per variant: each of ``--priorities`` (the hand tasks'
   priorities, :data:`wbc.promp.PRIORITY_ABLATIONS`) with the mean command, and the learned
   priorities with sampled commands (``stochastic=true``; ``--no-sampled`` leaves it out),
3. trace the priorities along one reproduction (blue — marker; learned and time-average),
4. write ``<out>/table2.md`` (Table II and the ablation), ``<out>/paths.png``,
   ``<out>/priorities.png`` and ``<out>/summary.json``.

Finished reproductions are kept on disk: run it again and only the missing ones are done
(``--fresh`` starts over). Extra arguments are Hydra overrides of
``experiments/conf/v_d.yaml`` applied to every run (e.g. ``solver=qp seed=3``); the
variants set ``priorities`` and ``stochastic`` themselves.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from joblib import Parallel, delayed
from omegaconf import OmegaConf

from experiments._common import compose_config
from experiments.v_d import report, run, scene
from wbc.errors import UnknownNameError, WbcError
from wbc.promp import PRIORITY_ABLATIONS

TRACE_CELL = ("blue", "marker")


def variants(priorities: list[str], sampled: bool) -> list[tuple[str, bool]]:
    """``(priorities, stochastic)`` of every variant run: the deterministic ablations, then
    the learned priorities sampled."""
    for p in priorities:
        if p not in PRIORITY_ABLATIONS:
            raise UnknownNameError("--priorities", p, list(PRIORITY_ABLATIONS))
    return [(p, False) for p in priorities] + ([("learned", True)] if sampled else [])


def configs(overrides: list[str], variant: tuple[str, bool] = ("learned", False)):
    """One config per combination, composed by Hydra, for one ``(priorities, stochastic)``."""
    p, stochastic = variant
    grid = [[f"contact={c}", f"object={o}"] for c in scene.CONTACTS for o in scene.OBJECTS]
    extra = [f"priorities={p}", f"stochastic={str(stochastic).lower()}"]
    cfgs = [compose_config("v_d", g + overrides + extra) for g in grid]
    for c in cfgs:
        run.check_config(c)
    return cfgs


def _job(cfg_dict: dict, kind: str = "cell"):
    cfg = OmegaConf.create(cfg_dict)
    t0 = time.perf_counter()
    if kind == "trace":
        return "trace", str(cfg.priorities), run.trace(cfg), time.perf_counter() - t0
    records = run.run(cfg, quiet=True)
    name = report.variant_name(str(cfg.priorities), bool(cfg.stochastic))
    return name, (str(cfg.contact), str(cfg.object)), records, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reproductions", type=int, default=5, help="per combination")
    ap.add_argument("--jobs", type=int, default=2, help="parallel runs")
    ap.add_argument("--out", default="results/v_d", help="output folder")
    ap.add_argument("--fresh", action="store_true", help="discard finished reproductions")
    ap.add_argument(
        "--priorities",
        default=",".join(PRIORITY_ABLATIONS),
        help="comma list of the hand tasks' priority variants (deterministic commands)",
    )
    ap.add_argument(
        "--sampled",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also run the learned priorities with sampled commands (stochastic=true)",
    )
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for every run")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.fresh and (out / "runs").exists():
        shutil.rmtree(out / "runs")
    overrides = [*args.overrides, f"n_reproductions={args.reproductions}", f"out={out}"]
    try:
        todo = variants([p for p in args.priorities.split(",") if p], args.sampled)
        cfgs = {report.variant_name(*v): configs(overrides, v) for v in todo}
        first = next(iter(cfgs.values()))[0]
        t0 = time.perf_counter()
        print(f"learning the library in {out}/library ...", flush=True)
        from wbc.robots import get_robot

        run.load_library(first, get_robot(first.robot.name))
        print(
            f"  {time.perf_counter() - t0:.1f} s\n{len(cfgs)} variants ({', '.join(cfgs)}) × 9 "
            f"combinations × {args.reproductions} reproductions on {args.jobs} cores "
            f"(solver {first.solver.name}, prior {first.prior})",
            flush=True,
        )
        done: dict[str, dict] = {name: {} for name in cfgs}
        traces: dict[str, dict] = {}
        plain = {
            name: [OmegaConf.to_container(c, resolve=True) for c in cs] for name, cs in cfgs.items()
        }
        cell = [c for c in plain[next(iter(plain))] if (c["contact"], c["object"]) == TRACE_CELL]
        jobs = [delayed(_job)(c) for cs in plain.values() for c in cs]
        for mode in ("learned", "time_average"):  # the priority figure
            jobs.append(
                delayed(_job)({**cell[0], "priorities": mode, "stochastic": False}, "trace")
            )
        results = Parallel(n_jobs=args.jobs, return_as="generator_unordered")(jobs)
        for k, (name, key, records, secs) in enumerate(results, 1):
            if name == "trace":
                traces[key] = records
                continue
            done[name][key] = records
            s = report.stats(records)
            print(
                f"[{k}/{len(jobs)}] {name:16s} {key[0]:5s} {key[1]:6s} left "
                f"{s['left_error_cm_mean']:5.2f} ± {s['left_error_cm_std']:4.2f} cm  right "
                f"{s['right_error_cm_mean']:5.2f} ± {s['right_error_cm_std']:4.2f} cm  touched "
                f"{s['n_touched']}/{len(records)}  ({secs:.1f} s)",
                flush=True,
            )
        order = [(c, o) for c in scene.CONTACTS for o in scene.OBJECTS]
        runs = {name: {key: done[name][key] for key in order} for name in cfgs}
        config = {"runs": plain, "argv": sys.argv[1:] if argv is None else argv}
        summary = report.write(out, runs, config, traces or None)
        print("\n" + summary["markdown"])
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {out / 'table2.md'}, {out / 'paths.png'}, {out / 'priorities.png'}, "
        f"{out / 'summary.json'}"
        f"  ({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
