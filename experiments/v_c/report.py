"""Sec. V-C report, from every run in the output folder: ``v_c.md`` (the table),
``summary.json``, ``fig7.png`` and ``priorities.png``.

Runs that differ in more than the cell keys (another solver, λ, seed, ``stochastic``,
``prior_scale``, ...) form their own groups (:func:`experiments._groups.group_runs`): their
own rows in the table, their own line style in the figures, named in the legend. The trace
runs are grouped apart from the trials (a trial does not use ``trace.*``, the trace not
``n_demos`` or ``priorities``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments._groups import LINESTYLES, group_runs
from experiments._plots import pyplot, save_figure
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.v_c.summary"
SUMMARY_VERSION = 3
LABELS = {
    "joint_per_combination": "joint-space ProMP per combination",
    "task_per_combination": "task-space ProMPs per combination (paper's baseline)",
    "prioritised": "probabilistic prioritization (ours)",
    "prioritised/time_average": "ours, priorities fixed at their time-average",
    "prioritised/equal": "ours, equal priorities",
    "prioritised/literal": "ours, literal Σ_u/dt priorities",
}
#: marker fill of each group (with its line style)
FILLS = ("full", "none", "left", "bottom", "right", "top")
#: colour and marker of each row (the line style is the group's)
STYLES = {
    "joint_per_combination": ("tab:red", "o"),
    "task_per_combination": ("tab:orange", "s"),
    "prioritised": ("tab:blue", "o"),
    "prioritised/time_average": ("tab:cyan", "^"),
    "prioritised/equal": ("tab:green", "v"),
    "prioritised/literal": ("tab:purple", "d"),
}


def _row_order(records: list[dict]) -> list[str]:
    seen: list[str] = []
    for r in records:
        if r["row"] not in seen:
            seen.append(r["row"])
    order = list(LABELS)
    return sorted(seen, key=lambda x: order.index(x) if x in order else len(order))


def _trial_score(recs: list[dict], n: int, row: str) -> float | None:
    scores = [r["score"] for r in recs if r["n_demos"] == n and r["row"] == row]
    scores = [x for x in scores if x is not None]
    return float(np.mean(scores)) if scores else None


def stats(records: list[dict]) -> list[dict]:
    """Per (n, row): the trial scores (mean over combinations) and their statistics; a trial
    whose every combination failed has no score (counted in ``n_failed``)."""
    out = []
    for n in sorted({r["n_demos"] for r in records}):
        for row in _row_order(records):
            recs = [r for r in records if r["n_demos"] == n and r["row"] == row]
            if not recs:
                continue
            trials = sorted({r["trial"] for r in recs})
            by_trial = [_trial_score([r for r in recs if r["trial"] == k], n, row) for k in trials]
            scores = np.array([x for x in by_trial if x is not None])
            per = np.array([r["score"] for r in recs if r["score"] is not None])
            nan = float("nan")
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
                    "score_mean": float(np.mean(scores)) if scores.size else nan,
                    "score_std": float(np.std(scores, ddof=1)) if len(scores) > 1 else 0.0,
                    "score_median_combination": float(np.median(per)) if per.size else nan,
                    "rms_hand_error_m": float(np.sqrt(-np.mean(per) / 2)) if per.size else nan,
                }
            )
    return out


def describe(rec: dict) -> str:
    """One progress line for a finished cell: a trial's score per n and row."""
    if rec["part"] == "trace":
        return (
            f"trace: combination {tuple(rec['combination'])}, n = {rec['n_demos']}, "
            f"trial {rec['trial']}"
        )
    recs = rec["records"]
    names = _row_order(recs)

    def fmt(x):
        return "failed" if x is None else f"{x:.4f}"

    msg = "  ".join(
        f"n={n}: " + " / ".join(fmt(_trial_score(recs, n, m)) for m in names)
        for n in sorted({r["n_demos"] for r in recs})
    )
    return f"trial {rec['trial']}: {msg}  ({' / '.join(names)})"


def markdown(blocks: list[tuple[str, list[dict]]]) -> str:
    lines = [
        "| method | demos per combination | row | trials | score [m²], mean ± std over trials "
        "| median over combinations [m²] | RMS hand error [m] | failed | saturated ticks |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, rows in blocks:
        for r in rows:
            lines.append(
                f"| {label} | {r['n_demos']} | {r['row']} | {r['n_trials']} "
                f"| {r['score_mean']:.4f} ± {r['score_std']:.4f} "
                f"| {r['score_median_combination']:.4f} | {r['rms_hand_error_m']:.3f} "
                f"| {r['n_failed']} | {r['saturated_ticks']} |"
            )
    return "\n".join(lines) + "\n"


def plot(blocks: list[tuple[str, list[dict]]], path: Path) -> None:
    """Fig. 7: the score against the number of demonstrations per combination (mean ± std
    over trials; right: the median over combinations, log). Colour and marker: the row;
    line style and marker fill: the group (solver, stochastic, ...), both in the legend
    (with one group, the ablation rows dashed)."""
    plt = pyplot()
    multi = len(blocks) > 1
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    for gi, (label, rows) in enumerate(blocks):
        ls = LINESTYLES[gi % len(LINESTYLES)]
        fill = FILLS[gi % len(FILLS)]
        for name in _row_order(rows):
            color, marker = STYLES.get(name, ("k", "x"))
            if not multi:  # one group: the ablations dashed, as the paper's rows are not
                ls = "--" if name.startswith("prioritised/") else "-"
            rs = [r for r in rows if r["row"] == name]
            # dodged apart in n, so that groups on the same n stay visible
            n = np.array([r["n_demos"] for r in rs]) + 0.12 * (gi - (len(blocks) - 1) / 2)
            mean = np.array([r["score_mean"] for r in rs])
            std = np.array([r["score_std"] for r in rs])
            med = np.array([r["score_median_combination"] for r in rs])
            text = LABELS.get(name, name) + (f" — {label}" if multi else "")
            kw = {"ls": ls, "marker": marker, "color": color, "fillstyle": fill, "label": text}
            axes[0].plot(n, mean, **kw)
            if not name.startswith("prioritised/"):
                axes[0].fill_between(n, mean - std, mean + std, color=color, alpha=0.12)
            axes[1].plot(n, -med, **kw)
    title = "" if multi else f" — {blocks[0][0]}"
    axes[0].set_title("Fig. 7: mean score over trials (± std)" + title, fontsize=10)
    axes[0].set_ylabel("− squared final deviation [m²]")
    axes[1].set_yscale("log")
    axes[1].set_title("median over combinations (log, sign flipped)", fontsize=10)
    axes[1].set_ylabel("squared final deviation [m²]")
    for ax in axes:
        ax.set_xlabel("demonstrations per task combination")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, path)


def plot_trace(traces: list[tuple[str, dict]], path: Path) -> None:
    """Per trace run (one row): the part of each hand task's directions the prior takes over
    time, ``1 − n s_i / 2`` from :func:`wbc.solvers.weight_shares` (learned solid,
    time-averaged dashed), beside the demonstrated position sd of each hand primitive."""
    plt = pyplot()
    fig, axes = plt.subplots(len(traces), 2, figsize=(12, 4.2 * len(traces)), squeeze=False)
    colors = {"left_hand": "tab:blue", "right_hand": "tab:red", "prior": "0.4"}
    for (label, tr), (ax_s, ax_d) in zip(traces, axes):
        t = np.asarray(tr["times"])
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
        ax_s.set_title(
            f"{label}: part of each hand's directions the prior takes (weight_shares)",
            fontsize=9,
        )
        ax_s.legend(fontsize=7)
        for hand, sd in tr["sd"].items():
            sd = np.asarray(sd)
            for a, ls in ((0, "-"), (1, ":")):
                ax_d.plot(t, 100 * sd[:, a], ls, color=colors[hand], label=f"{hand} {'xy'[a]}")
        ax_d.set_xlabel("t [s]")
        ax_d.set_ylabel("demonstrated position sd [cm]")
        ax_d.set_title(
            f"spread of each hand primitive: combination {tuple(tr['combination'])}, "
            f"n = {tr['n_demos']}, trial {tr['trial']}",
            fontsize=9,
        )
        ax_d.legend(fontsize=7)
        for ax in (ax_s, ax_d):
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def report(runs, out: Path, *, cell_keys, not_in_key) -> list[Path]:
    """Every table and figure from ``runs``; prints the table; returns the paths written."""
    trials = [r for r in runs if r.record["part"] == "trial"]
    traces = [r for r in runs if r.record["part"] == "trace"]
    blocks, groups_out = [], []
    if trials:
        for g in group_runs(trials, cell_keys, (*not_in_key, "trace")):
            records = sorted(
                (x for r in g.runs for x in r.record["records"]),
                key=lambda x: (x["trial"], x["n_demos"], x["row"], x["combination"]),
            )
            rows = stats(records)
            blocks.append((g.label, rows))
            groups_out.append(
                {
                    "label": g.label,
                    "values": g.values,
                    "config": g.runs[0].config,
                    "trials": sorted(r.record["trial"] for r in g.runs),
                    "folders": [str(r.folder) for r in g.runs],
                    "rows": rows,
                    "records": records,
                }
            )
    trace_groups = (
        group_runs(traces, cell_keys, (*not_in_key, "n_demos", "priorities")) if traces else []
    )
    trace_out = [(g.label, r.record) for g in trace_groups for r in g.runs]
    table = markdown(blocks) if blocks else "no trial runs\n"
    paths = [
        save_json(
            out / "summary.json",
            {
                "groups": groups_out,
                "traces": [
                    {"label": label, "folder": str(r.folder), **rec}
                    for (label, rec), r in zip(trace_out, (r for g in trace_groups for r in g.runs))
                ],
                "markdown": table,
            },
            kind=SUMMARY_KIND,
            version=SUMMARY_VERSION,
        ),
        out / "v_c.md",
    ]
    with atomic_open(out / "v_c.md", "w") as f:
        f.write("# Sec. V-C: data efficiency (Fig. 7)\n\n" + table)
    if blocks:
        plot(blocks, out / "fig7.png")
        paths.append(out / "fig7.png")
    if trace_out:
        plot_trace(trace_out, out / "priorities.png")
        paths.append(out / "priorities.png")
    print(table)
    return paths
