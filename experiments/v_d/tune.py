"""Held-out choice of the V-D setup: ``python -m experiments.v_d.tune [--seed 1] [--reps 2]``.

Runs every candidate setup (robust tracking of the hand ProMPs, what the joint prior is
learned from, the prior's priority scale) on all nine combinations with reproductions of
``seed`` (default 1; Table II is scored on seed 0, so the choice is not made on the scored
runs), for the learned and the equal priorities, and prints per setup the mean left and
right errors [cm] and the number of reproductions whose left hand touched the table.
Results go to ``<out>/seed<seed>`` (default ``results/v_d_tune``) and are reused like the
main run's.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from joblib import Parallel, delayed
from omegaconf import OmegaConf

from experiments.v_d import run, scene
from experiments.v_d.__main__ import configs

#: The candidate setups: name -> Hydra overrides.
CANDIDATES = {
    "all-plain": ["prior_demos=all", "robust=false"],
    "all-robust": ["prior_demos=all", "robust=true"],
    "own-plain": ["prior_demos=own", "robust=false"],
    "own-robust": ["prior_demos=own", "robust=true"],
    # not the paper's prior (a damping prior N(-5 qd, 10² I)): how much the joint prior costs
    "default-robust": ["prior=default", "robust=true"],
}
#: The prior's priority scales tried with each candidate.
PRIOR_SCALES = (1.0,)


def _cell(cfg_dict: dict):
    cfg = OmegaConf.create(cfg_dict)
    return run.run(cfg, quiet=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1, help="reproduction seed (not the scored 0)")
    ap.add_argument("--reps", type=int, default=2, help="reproductions per combination")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/v_d_tune", help="<out>/seed<seed>/ holds the runs")
    ap.add_argument("--candidates", default=",".join(CANDIDATES), help="comma list")
    ap.add_argument("--prior-scales", default=",".join(f"{c:g}" for c in PRIOR_SCALES))
    ap.add_argument("--priorities", default="learned,equal")
    args = ap.parse_args(argv)
    if args.seed == 0:
        print("error: seed 0 is the scored one; tune on another", file=sys.stderr)
        return 2
    out_dir = f"{args.out}/seed{args.seed}"
    base = [f"seed={args.seed}", f"n_reproductions={args.reps}", f"out={out_dir}"]
    rows = []
    for name in args.candidates.split(","):
        for c in [float(x) for x in args.prior_scales.split(",")]:
            for p in args.priorities.split(","):
                over = [*base, *CANDIDATES[name], f"prior_scale={c:g}"]
                rows.append(((name, c, p), configs(over, (p, False))))
    # the library is shared: learn it once before the parallel jobs
    first = rows[0][1][0]
    run.load_library(first, run.get_robot(first.robot.name))
    jobs = [delayed(_cell)(OmegaConf.to_container(c, resolve=True)) for _, cs in rows for c in cs]
    out = Parallel(n_jobs=args.jobs)(jobs)
    k = 0
    print(f"seed {args.seed}, {args.reps} reproductions × {len(scene.CONTACTS) ** 2} cells")
    print("| setup | prior_scale | priorities | left [cm] | right [cm] | sum | touched |")
    print("|---|---|---|---|---|---|---|")
    for (name, c, p), cs in rows:
        recs = [r for recs in out[k : k + len(cs)] for r in recs]
        k += len(cs)
        left = np.array([r["left_error_cm"] for r in recs])
        right = np.array([r["right_error_cm"] for r in recs])
        touched = sum(bool(r["hand_table_contact"]) for r in recs)
        print(
            f"| {name} | {c:g} | {p} | {np.nanmean(left):.2f} | {np.nanmean(right):.2f} | "
            f"{np.nanmean(left) + np.nanmean(right):.2f} | {touched}/{len(recs)} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
