"""Paper Sec. IV / Table I: ``python -m experiments.singularity [hydra overrides]``.

Overrides are those of ``experiments/conf/singularity.yaml`` (``cases=[planar7]``,
``case_defs.planar3.reaches=[2.95,3.1]``, ``solver=qp``, ``lambdas=[0.01]``). Writes
``<out>/summary.json``, ``<out>/singularity.md`` and ``<out>/singularity.png``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._common import compose_config
from experiments.singularity import report, run
from wbc.errors import WbcError

NORM_LAMBDA = 1e-2  # Σ_ẍ = λ I of the Bayesian inverse in the Table I panel


def config(overrides: list[str]) -> DictConfig:
    return compose_config("singularity", list(overrides))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    t0 = time.perf_counter()
    try:
        cfg = config(argv)
        res = run.run(cfg)
        norms = {}
        for case, robot in res["robots"].items():
            norms[case] = run.pseudo_inverse_norms(robot, NORM_LAMBDA, np.geomspace(0.5, 1e-4, 60))
            norms[case]["lam"] = NORM_LAMBDA
        summary = report.write(
            Path(cfg.out),
            res["runs"],
            norms,
            {**OmegaConf.to_container(cfg, resolve=True), "argv": argv},
        )
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + summary["markdown"] + "\n" + summary["weighting_markdown"])
    print(
        f"wrote {cfg.out}/summary.json, singularity.md, singularity.png "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
