"""Sec. V-A of the paper: ``python -m experiments.v_a [hydra overrides]``.

Ten minimum-effort demonstrations on the 7-link planar arm, a joint-space and an
end-effector ProMP, their prioritised reproduction in MuJoCo, task-space conditioning at
t = 0.66 s, and the robust against the original controller from a perturbed start.
Overrides are those of ``experiments/conf/v_a.yaml`` (``solver=qp``, ``n_reproductions=40``,
``out=results/v_a_qp``). Writes ``<out>/summary.json``, ``<out>/v_a.md``, ``<out>/fig3.png``,
``<out>/paths.png`` and ``<out>/priority.png`` (the task's share of the weight over time).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from experiments._common import compose_config
from experiments.v_a import report, run
from wbc.errors import WbcError


def config(overrides: list[str]) -> DictConfig:
    return compose_config("v_a", list(overrides))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    t0 = time.perf_counter()
    try:
        cfg = config(argv)
        results = run.run(cfg)
        summary = report.write(
            Path(cfg.out), results, {**OmegaConf.to_container(cfg, resolve=True), "argv": argv}
        )
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + summary["markdown"])
    print(
        f"wrote {cfg.out}/summary.json, v_a.md, fig3.png, paths.png, priority.png "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
