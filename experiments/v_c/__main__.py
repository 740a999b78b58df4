"""Sec. V-C, Fig. 7: ``python -m experiments.v_c [overrides]``.

Runs ``n_trials`` trials (one joblib job each, ``n_jobs`` workers) of
:func:`experiments.v_c.run.trial` and writes ``<out>/summary.json`` (versioned, with the
configuration and every record), ``<out>/v_c.md`` (the table) and ``<out>/fig7.png`` (the
score against the number of demonstrations, mean ± std over trials). Arguments are Hydra
overrides of ``experiments/conf/v_c.yaml`` (e.g. ``n_trials=2 n_demos=[5,10]``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed
from omegaconf import OmegaConf

from experiments._common import compose_config
from experiments.v_c import run
from wbc._io import atomic_open, save_json
from wbc.errors import WbcError

SUMMARY_KIND = "wbc.experiments.v_c.summary"
SUMMARY_VERSION = 1
LABELS = {
    "per_combination": "Individual ProMP per task",
    "prioritised": "Probabilistic prioritization",
}


def compose_cfg(overrides: list[str]):
    return compose_config("v_c", overrides)


def stats(records: list[dict]) -> list[dict]:
    """Per (n, method): the trial scores (mean over combinations) and their statistics."""
    rows = []
    for n in sorted({r["n_demos"] for r in records}):
        for m in run.METHODS:
            recs = [r for r in records if r["n_demos"] == n and r["method"] == m]
            trials = sorted({r["trial"] for r in recs})
            scores = np.array(
                [
                    np.mean(
                        [r["score"] for r in recs if r["trial"] == k and r["score"] is not None]
                    )
                    for k in trials
                ]
            )
            per = np.array([r["score"] for r in recs if r["score"] is not None])
            rows.append(
                {
                    "n_demos": n,
                    "method": m,
                    "n_trials": len(trials),
                    "n_failed": sum(bool(r["failure"]) for r in recs),
                    "trial_scores": scores,
                    "score_mean": float(np.mean(scores)),
                    "score_std": float(np.std(scores, ddof=1)) if len(scores) > 1 else 0.0,
                    "score_median_combination": float(np.median(per)) if per.size else float("nan"),
                    "rms_hand_error_m": float(np.sqrt(-np.mean(per) / 2))
                    if per.size
                    else float("nan"),
                }
            )
    return rows


def _trial_score(recs: list[dict], n: int, method: str) -> float:
    scores = [r["score"] for r in recs if r["n_demos"] == n and r["method"] == method]
    return float(np.mean([x for x in scores if x is not None]))


def markdown(rows: list[dict]) -> str:
    lines = [
        "| demos per combination | method | score [m²], mean ± std over trials "
        "| median over combinations [m²] | RMS hand error [m] | failed |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n_demos']} | {r['method']} | {r['score_mean']:.4f} ± {r['score_std']:.4f} "
            f"| {r['score_median_combination']:.4f} | {r['rms_hand_error_m']:.3f} "
            f"| {r['n_failed']} |"
        )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for m, color in zip(run.METHODS, ("tab:red", "tab:blue")):
        rs = [r for r in rows if r["method"] == m]
        n = np.array([r["n_demos"] for r in rs])
        mean = np.array([r["score_mean"] for r in rs])
        std = np.array([r["score_std"] for r in rs])
        med = np.array([r["score_median_combination"] for r in rs])
        for ax in axes[:1]:
            ax.plot(n, mean, "-o", color=color, label=LABELS[m])
            ax.fill_between(n, mean - std, mean + std, color=color, alpha=0.2)
        axes[1].plot(n, -med, "-o", color=color, label=LABELS[m])
    axes[0].set_title("Fig. 7: mean score over trials (± std)")
    axes[0].set_ylabel("− squared final deviation [m²]")
    axes[1].set_yscale("log")
    axes[1].set_title("median over combinations (log, sign flipped)")
    axes[1].set_ylabel("squared final deviation [m²]")
    for ax in axes:
        ax.set_xlabel("demonstrations per task combination")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    overrides = list(sys.argv[1:] if argv is None else argv)
    t0 = time.perf_counter()
    try:
        cfg = compose_cfg(overrides)
        run.check_config(cfg)
        plain = OmegaConf.to_container(cfg, resolve=True)
        n_trials = int(cfg.n_trials)
        print(
            f"v_c: {n_trials} trials × n = {list(cfg.n_demos)} × 9 combinations × 2 methods "
            f"on {cfg.n_jobs} workers",
            flush=True,
        )
        jobs = (delayed(run.trial)(plain, k) for k in range(n_trials))
        records = []
        gen = Parallel(n_jobs=int(cfg.n_jobs), return_as="generator_unordered")(jobs)
        for i, recs in enumerate(gen, 1):
            records.extend(recs)
            msg = "  ".join(
                f"n={n}: " + " / ".join(f"{_trial_score(recs, n, m):.4f}" for m in run.METHODS)
                for n in sorted({r["n_demos"] for r in recs})
            )
            print(
                f"[{i}/{n_trials}] trial {recs[0]['trial']}: per-combination / prioritised "
                f"{msg}  ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
        records.sort(key=lambda r: (r["trial"], r["n_demos"], r["method"], r["combination"]))
        rows = stats(records)
        table = markdown(rows)
        out = Path(cfg.out)
        save_json(
            out / "summary.json",
            {
                "config": plain,
                "argv": overrides,
                "rows": rows,
                "records": records,
                "markdown": table,
                "wall_time_s": time.perf_counter() - t0,
            },
            kind=SUMMARY_KIND,
            version=SUMMARY_VERSION,
        )
        with atomic_open(out / "v_c.md", "w") as f:
            f.write("# Sec. V-C: data efficiency (Fig. 7)\n\n" + table)
        plot(rows, out / "fig7.png")
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + table)
    print(f"wrote {out}/summary.json, v_c.md, fig7.png ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
