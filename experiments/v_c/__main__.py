"""Sec. V-C, Fig. 7: ``python -m experiments.v_c [overrides]``.

Runs ``n_trials`` trials (one joblib job each, ``n_jobs`` workers) of
:func:`experiments.v_c.run.trial` and one :func:`experiments.v_c.run.trace`, and writes
``<out>/summary.json`` (versioned, with the configuration, every record and the trace),
``<out>/v_c.md`` (the table), ``<out>/fig7.png`` (the score against the number of
demonstrations, mean ± std over trials, every row) and ``<out>/priorities.png`` (the tasks'
shares along one reproduction beside the demonstrated spread). Arguments are Hydra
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
SUMMARY_VERSION = 2
LABELS = {
    "joint_per_combination": "joint-space ProMP per combination",
    "task_per_combination": "task-space ProMPs per combination (paper's baseline)",
    "prioritised": "probabilistic prioritization (ours)",
    "prioritised/time_average": "ours, priorities fixed at their time-average",
    "prioritised/equal": "ours, equal priorities",
    "prioritised/literal": "ours, literal Σ_u/dt priorities",
}
STYLES = {
    "joint_per_combination": ("tab:red", "-o"),
    "task_per_combination": ("tab:orange", "-s"),
    "prioritised": ("tab:blue", "-o"),
    "prioritised/time_average": ("tab:cyan", "--^"),
    "prioritised/equal": ("tab:green", "--v"),
    "prioritised/literal": ("tab:purple", "--d"),
}


def compose_cfg(overrides: list[str]):
    return compose_config("v_c", overrides)


def _row_order(records: list[dict]) -> list[str]:
    seen: list[str] = []
    for r in records:
        if r["row"] not in seen:
            seen.append(r["row"])
    order = list(LABELS)
    return sorted(seen, key=lambda x: order.index(x) if x in order else len(order))


def stats(records: list[dict]) -> list[dict]:
    """Per (n, row): the trial scores (mean over combinations) and their statistics."""
    out = []
    for n in sorted({r["n_demos"] for r in records}):
        for row in _row_order(records):
            recs = [r for r in records if r["n_demos"] == n and r["row"] == row]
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
            out.append(
                {
                    "n_demos": n,
                    "row": row,
                    "method": recs[0]["method"],
                    "priorities": recs[0]["priorities"],
                    "n_trials": len(trials),
                    "n_failed": sum(bool(r["failure"]) for r in recs),
                    "saturated_ticks": sum(int(r["saturated_ticks"]) for r in recs),
                    "trial_scores": scores,
                    "score_mean": float(np.mean(scores)),
                    "score_std": float(np.std(scores, ddof=1)) if len(scores) > 1 else 0.0,
                    "score_median_combination": float(np.median(per)) if per.size else float("nan"),
                    "rms_hand_error_m": float(np.sqrt(-np.mean(per) / 2))
                    if per.size
                    else float("nan"),
                }
            )
    return out


def _trial_score(recs: list[dict], n: int, row: str) -> float:
    scores = [r["score"] for r in recs if r["n_demos"] == n and r["row"] == row]
    return float(np.mean([x for x in scores if x is not None]))


def markdown(rows: list[dict]) -> str:
    lines = [
        "| demos per combination | row | score [m²], mean ± std over trials "
        "| median over combinations [m²] | RMS hand error [m] | failed | saturated ticks |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n_demos']} | {r['row']} | {r['score_mean']:.4f} ± {r['score_std']:.4f} "
            f"| {r['score_median_combination']:.4f} | {r['rms_hand_error_m']:.3f} "
            f"| {r['n_failed']} | {r['saturated_ticks']} |"
        )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], path: Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for name in _row_order(rows):
        color, style = STYLES.get(name, ("k", "-x"))
        rs = [r for r in rows if r["row"] == name]
        n = np.array([r["n_demos"] for r in rs])
        mean = np.array([r["score_mean"] for r in rs])
        std = np.array([r["score_std"] for r in rs])
        med = np.array([r["score_median_combination"] for r in rs])
        axes[0].plot(n, mean, style, color=color, label=LABELS.get(name, name))
        if not name.startswith("prioritised/"):
            axes[0].fill_between(n, mean - std, mean + std, color=color, alpha=0.15)
        axes[1].plot(n, -med, style, color=color, label=LABELS.get(name, name))
    axes[0].set_title("Fig. 7: mean score over trials (± std)" + title)
    axes[0].set_ylabel("− squared final deviation [m²]")
    axes[1].set_yscale("log")
    axes[1].set_title("median over combinations (log, sign flipped)")
    axes[1].set_ylabel("squared final deviation [m²]")
    for ax in axes:
        ax.set_xlabel("demonstrations per task combination")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def plot_trace(tr: dict, path: Path) -> None:
    """The part of each hand task's directions the prior takes over time, ``1 − n s_i / 2``
    from :func:`wbc.solvers.weight_shares` (learned solid, time-averaged dashed), beside
    the demonstrated position sd of each hand primitive."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(tr["times"])
    fig, (ax_s, ax_d) = plt.subplots(1, 2, figsize=(12, 4.2))
    colors = {"left_hand": "tab:blue", "right_hand": "tab:red", "prior": "0.4"}
    n = int(tr.get("n_joints", 13))
    for mode, ls in (("learned", "-"), ("time_average", "--")):
        for name, share in tr["shares"].get(mode, {}).items():
            if name == "prior":
                continue
            # the part of its 2 directions the task leaves to the prior: 1 − n s_i / 2
            yielded = np.clip(1.0 - n * np.asarray(share) / 2.0, 1e-6, None)
            ax_s.plot(t, yielded, ls, color=colors.get(name, "k"), label=f"{name} ({mode})")
    ax_s.set_yscale("log")
    ax_s.set_xlabel("t [s]")
    ax_s.set_ylabel("1 − n·s_i / m_i  (yielded to the prior)")
    ax_s.set_title("part of each hand's directions the prior takes (weight_shares)")
    ax_s.legend(fontsize=7)
    for hand, sd in tr["sd"].items():
        sd = np.asarray(sd)
        for a, ls in ((0, "-"), (1, ":")):
            ax_d.plot(t, 100 * sd[:, a], ls, color=colors[hand], label=f"{hand} {'xy'[a]}")
    ax_d.set_xlabel("t [s]")
    ax_d.set_ylabel("demonstrated position sd [cm]")
    ax_d.set_title("spread of each hand primitive")
    ax_d.legend(fontsize=7)
    for ax in (ax_s, ax_d):
        ax.grid(True, alpha=0.3)
    fig.suptitle(
        f"V-C priorities: combination {tuple(tr['combination'])}, n = {tr['n_demos']}, "
        f"trial {tr['trial']}"
    )
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def _job(plain: dict, k):
    if k == "trace":
        c = plain["trace"]
        return "trace", run.trace(plain, int(c["trial"]), int(c["n_demos"]), c["combination"])
    return "trial", run.trial(plain, k)


def main(argv: list[str] | None = None) -> int:
    overrides = list(sys.argv[1:] if argv is None else argv)
    t0 = time.perf_counter()
    try:
        cfg = compose_cfg(overrides)
        run.check_config(cfg)
        plain = OmegaConf.to_container(cfg, resolve=True)
        n_trials = int(cfg.n_trials)
        names = [run.row_name(m, p) for m, p in run.rows(cfg)]
        print(
            f"v_c: {n_trials} trials × n = {list(cfg.n_demos)} × 9 combinations × "
            f"{len(names)} rows ({', '.join(names)}), stochastic={cfg.stochastic}, "
            f"on {cfg.n_jobs} workers",
            flush=True,
        )
        jobs = (delayed(_job)(plain, k) for k in ["trace", *range(n_trials)])
        records, tr = [], None
        gen = Parallel(n_jobs=int(cfg.n_jobs), return_as="generator_unordered")(jobs)
        for kind, res in gen:
            if kind == "trace":
                tr = res
                continue
            records.extend(res)
            msg = "  ".join(
                f"n={n}: " + " / ".join(f"{_trial_score(res, n, m):.4f}" for m in names)
                for n in sorted({r["n_demos"] for r in res})
            )
            print(
                f"trial {res[0]['trial']}: {msg}  ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
        records.sort(key=lambda r: (r["trial"], r["n_demos"], r["row"], r["combination"]))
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
                "trace": tr,
                "markdown": table,
                "wall_time_s": time.perf_counter() - t0,
            },
            kind=SUMMARY_KIND,
            version=SUMMARY_VERSION,
        )
        with atomic_open(out / "v_c.md", "w") as f:
            f.write("# Sec. V-C: data efficiency (Fig. 7)\n\n" + table)
        mode = " — sampled commands" if cfg.stochastic else ""
        plot(rows, out / "fig7.png", mode)
        plot_trace(tr, out / "priorities.png")
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + table)
    print(
        f"wrote {out}/summary.json, v_c.md, fig7.png, priorities.png "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
