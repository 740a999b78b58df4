"""Sec. V-A report, from every run in the output folder: ``v_a.md`` (the table),
``summary.json`` and the figures ``fig3.png``, ``paths.png``, ``priority.png``.

Runs that differ in more than the cell keys (another solver, λ, seed, ``noise``, ...) form
their own groups (:func:`experiments._groups.group_runs`): one block of rows each in the
table, their own line style in every figure, named in the legend."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments._groups import LINESTYLES, group_runs
from experiments._plots import pyplot, save_figure
from experiments.v_a.run import ABLATIONS, CASES
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.v_a.summary"
SUMMARY_VERSION = 2
STRIDE = 10  # ticks between the per-time values kept in summary.json
SHARE_AT = 0.6  # [s] the time of the table's task-share column
#: the order of the table's blocks of cases: as learned, then each ablation
ABLATION_ORDER = ("learned", "literal", "time_average")

#: What the paper reports for Sec. V-A (Fig. 2, 3): qualitative statements, no numbers.
PAPER = {
    "reproduction": "the reproduced distribution follows the demonstrated one accurately "
    "(Fig. 3, row 1)",
    "conditioning": "at t = 0.66 s the reproduction passes through the new via-points while "
    "keeping the learned shape, without inverse kinematics (Fig. 2; Fig. 3, rows 2-3)",
    "robust": "the robust feedback controller (Sec. III-D) tracks better than the original "
    "one of [2] (Fig. 3, row 4)",
}

_SCALARS = (
    "case",
    "via_index",
    "prior_scale",
    "robust",
    "perturbed",
    "priority",
    "ablation",
    "n_reproductions",
    "n_failed",
    "failures",
    "peak_torque",
    "mean_error_avg",
    "mean_error_max",
    "std_ratio_median",
    "std_ratio_p10",
    "std_ratio_p90",
    "via_point",
    "via_error_mean",
    "via_error_max",
    "via_std",
    "cond_error_avg",
    "cond_error_max",
    "joint",
)
CASE_COLORS = {"reproduction": "goldenrod", "original": "0.45", "robust": "tab:green"}
VIA_COLORS = ("tab:red", "tab:purple", "tab:brown", "tab:pink")
ABLATION_STYLES = {"learned": "-", "literal": "--", "time_average": ":"}


def _a(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _mm(x) -> str:
    return "—" if x is None else f"{1e3 * x:.1f}"


def _order(r: dict) -> tuple:
    return (
        ABLATION_ORDER.index(r["ablation"]) if r["ablation"] in ABLATION_ORDER else len(ABLATIONS),
        CASES.index(r["case"]),
        r["via_index"] if r["via_index"] is not None else -1,
        r["prior_scale"],
    )


def case_label(r: dict) -> str:
    """``condition via 0 (joint prior × 100)``, ``reproduction, priority literal``."""
    if r["case"] == "condition":
        label = f"condition via {r['via_index']}"
    elif r["case"] in ("original", "robust"):
        label = f"{r['case']} (perturbed start)"
    else:
        label = r["case"]
    if r["ablation"] != "learned":
        label += f", priority {r['ablation']}"
    if r["case"] == "condition" and (r["ablation"] == "learned" or r["prior_scale"] != 1.0):
        label += f" (joint prior × {r['prior_scale']:g})"
    return label


def share_at(r: dict, t: float = SHARE_AT) -> float | None:
    if "task_share" not in r:
        return None
    k = int(np.argmin(abs(_a(r["share_times"]) - t)))
    return float(r["task_share"][k])


def describe(r: dict) -> str:
    """One progress line for a finished cell."""
    name = case_label(r)
    if "mean_error_avg" not in r:
        return f"{name:42s} every reproduction failed: {r['failures'][:1]}"
    if r["case"] == "condition":
        return (
            f"{name:42s} via error {_mm(r['via_error_mean'])} mm (max {_mm(r['via_error_max'])})"
            f"  error to the conditioned mean {_mm(r['cond_error_avg'])} mm  failed {r['n_failed']}"
        )
    return (
        f"{name:42s} error {_mm(r['mean_error_avg'])} mm (max {_mm(r['mean_error_max'])})  "
        f"std ratio {r['std_ratio_median']:.2f} [{r['std_ratio_p10']:.2f}, "
        f"{r['std_ratio_p90']:.2f}]  failed {r['n_failed']}"
    )


def markdown(groups) -> str:
    lines = [
        "End-effector errors in mm; std ratio = reproduced / demonstrated standard deviation "
        "(median [10 %, 90 %] over ticks and both axes); task share: the end-effector task's "
        f"share of the end-effector acceleration at {SHARE_AT} s (first reproduction).",
        "",
        "| method | case | reproductions | mean error avg (max) [mm] | std ratio "
        "| via-point error mean (max) [mm] | error to conditioned mean [mm] "
        f"| task share at {SHARE_AT} s | failed | paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    joints = []
    for g in groups:
        for r in sorted((run.record for run in g.runs), key=_order):
            name, n = case_label(r), r["n_reproductions"]
            if "mean_error_avg" not in r:
                lines.append(
                    f"| {g.label} | {name} | {n} | — | — | — | — | — | {r['n_failed']} | |"
                )
                continue
            cond = r["case"] == "condition"
            ratio = (
                "—"
                if cond
                else f"{r['std_ratio_median']:.2f} [{r['std_ratio_p10']:.2f}, "
                f"{r['std_ratio_p90']:.2f}]"
            )
            err = "—" if cond else f"{_mm(r['mean_error_avg'])} ({_mm(r['mean_error_max'])})"
            via = f"{_mm(r['via_error_mean'])} ({_mm(r['via_error_max'])})" if cond else "—"
            ce = _mm(r["cond_error_avg"]) if cond else "—"
            s = share_at(r)
            share = "—" if s is None else f"{s:.2f}"
            paper = {
                "reproduction": "follows",
                "condition": "passes through",
                "original": "worse",
                "robust": "better",
            }[r["case"]]
            if r["ablation"] != "learned":
                paper = "(ablation)"
            lines.append(
                f"| {g.label} | {name} | {n} | {err} | {ratio} | {via} | {ce} | {share} "
                f"| {r['n_failed']} | {paper} |"
            )
            if r.get("joint") and r["case"] == "reproduction" and r["ablation"] == "learned":
                joints.append((g.label, r["joint"]))
    for label, j in joints:
        lines += [
            "",
            f"Joint space (reproduction, {label}): mean error {j['mean_error_avg']:.4f} rad avg "
            f"({j['mean_error_max']:.4f} max), std ratio {j['std_ratio_median']:.2f} "
            f"[{j['std_ratio_p10']:.2f}, {j['std_ratio_p90']:.2f}].",
        ]
    return "\n".join(lines) + "\n"


def _find(g, case: str, ablation: str = "learned", via=None, prefer_scale=1.0):
    """The record of case (and via) in group ``g``: with the joint prior × ``prefer_scale``
    where that was run, else the smallest scale run."""
    recs = [
        r.record
        for r in g.runs
        if r.record["case"] == case
        and r.record["ablation"] == ablation
        and (via is None or r.record["via_index"] == via)
    ]
    recs.sort(key=lambda r: (r["prior_scale"] != prefer_scale, r["prior_scale"]))
    return recs[0] if recs else None


def _vias(groups) -> list[int]:
    return sorted(
        {r.record["via_index"] for g in groups for r in g.runs if r.record["case"] == "condition"}
    )


def plot(groups, path: Path) -> None:
    """Fig. 3 of the paper: x(t), y(t) of the end effector, demonstrated mean ± 2σ (blue),
    the reproductions; rows: reproduction, the conditionings (joint prior × 1 where run),
    robust vs original. One line style per group (solver, seed, ...), named in the legend;
    the thin lines (single reproductions) of the first group only."""
    plt = pyplot()
    multi = len(groups) > 1
    rows = [("reproduction", [("reproduction", None)])]
    rows += [(f"condition via {j}", [("condition", j)]) for j in _vias(groups)]
    rows.append(("robust vs original", [("original", None), ("robust", None)]))
    fig, axes = plt.subplots(len(rows), 2, figsize=(11, 2.8 * len(rows)), squeeze=False)
    for gi, g in enumerate(groups):
        ls = LINESTYLES[gi % len(LINESTYLES)]
        tag = f" ({g.label})" if multi else ""
        rec = next(r.record for r in g.runs)
        mu, sd = _a(rec["reference"]["mean"]), _a(rec["reference"]["std"])
        tg = _a(rec["times"])
        for r, (title, names) in enumerate(rows):
            for a in range(2):
                ax = axes[r, a]
                if gi == 0:
                    ax.fill_between(
                        tg, mu[:, a] - 2 * sd[:, a], mu[:, a] + 2 * sd[:, a],
                        color="tab:blue", alpha=0.25, lw=0, label="demonstrated ±2σ",
                    )  # fmt: skip
                    for tv, pv in zip(rec["via_times"], _a(rec["demo_via"]).mean(0)):
                        ax.plot(tv, pv[a], "s", mfc="none", mec="k", ms=7)
                ax.plot(tg, mu[:, a], color="tab:blue", lw=1.2, ls=ls)
                for case, via in names:
                    c = _find(g, case, via=via)
                    if c is None or "mean" not in c:
                        continue
                    col = VIA_COLORS[via % len(VIA_COLORS)] if via is not None else None
                    col = col or CASE_COLORS[case]
                    name = case
                    if via is not None:
                        name = f"via {via}, joint prior × {c['prior_scale']:g}"
                        cm, cs = _a(c["conditioned"]["mean"]), _a(c["conditioned"]["std"])
                        if gi == 0:
                            ax.fill_between(
                                tg, cm[:, a] - 2 * cs[:, a], cm[:, a] + 2 * cs[:, a],
                                color=col, alpha=0.15, lw=0, label="conditioned ±2σ",
                            )  # fmt: skip
                            ax.plot(
                                c["condition_time"], c["via_point"][a], "s",
                                mfc="none", mec=col, ms=9, mew=2,
                            )  # fmt: skip
                    if gi == 0:
                        for x in _a(c["paths"]):
                            ax.plot(tg, x[:, a], color=col, lw=0.6, alpha=0.4)
                    ax.plot(tg, _a(c["mean"])[:, a], color=col, lw=2, ls=ls, label=f"{name}{tag}")
                ax.set_title(f"{title}: end effector {'xy'[a]}", fontsize=9)
                ax.set_xlabel("t [s]")
                ax.set_ylabel(f"{'xy'[a]} [m]")
    for r in range(len(rows)):
        axes[r, 0].legend(fontsize=6, loc="best")
    fig.suptitle("Sec. V-A (Fig. 3): " + ", ".join(g.label for g in groups), fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def plot_plane(groups, path: Path) -> None:
    """The end-effector paths in the x-y plane: demonstrations (of the first group), the
    reproductions' means (colour: case, line style: group) and the new via-points."""
    plt = pyplot()
    multi = len(groups) > 1
    fig, ax = plt.subplots(figsize=(7.5, 6))
    rec = next(r.record for r in groups[0].runs)
    for j, x in enumerate(_a(rec["demo_x"])):
        ax.plot(x[:, 0], x[:, 1], color="tab:blue", lw=0.8, alpha=0.6,
                label="demonstrations" if j == 0 else None)  # fmt: skip
    scale_styles = {}
    for gi, g in enumerate(groups):
        ls = LINESTYLES[gi % len(LINESTYLES)]
        for run in sorted(g.runs, key=lambda r: _order(r.record)):
            c = run.record
            if "mean" not in c or c["ablation"] != "learned":
                continue
            if c["case"] == "condition":
                col = VIA_COLORS[c["via_index"] % len(VIA_COLORS)]
                # the joint prior's scale: its own width
                lw = scale_styles.setdefault(c["prior_scale"], 2.6 - 0.9 * len(scale_styles))
            else:
                col, lw = CASE_COLORS[c["case"]], 2.0
            label = case_label(c) + (f" ({g.label})" if multi else "")
            m = _a(c["mean"])
            ax.plot(m[:, 0], m[:, 1], lw=max(lw, 0.8), ls=ls, color=col, label=label)
    v = _a(rec["vias"])
    ax.plot(v[:, 0], v[:, 1], "rs", mfc="none", ms=10, mew=2, label="new via-points (0.66 s)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=6)
    ax.set_title("Sec. V-A: end-effector paths, " + ", ".join(g.label for g in groups), fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def plot_priority(groups, path: Path) -> None:
    """Per group (one row): the end-effector task's share of the end-effector acceleration
    over time (``task_share`` along the first reproduction; colour: case, line style:
    priority ablation), beside the task ProMP's position sd (demonstrated, and conditioned
    on each via-point): the priority follows the spread."""
    plt = pyplot()
    fig, axes = plt.subplots(len(groups), 2, figsize=(12, 4 * len(groups)), squeeze=False)
    for gi, g in enumerate(groups):
        ax, bx = axes[gi]
        stems = [("reproduction", None)] + [("condition", j) for j in _vias([g])]
        for case, via in stems:
            col = CASE_COLORS[case] if via is None else VIA_COLORS[via % len(VIA_COLORS)]
            for mode, ls in ABLATION_STYLES.items():
                c = _find(g, case, ablation=mode, via=via)
                if c is None or "task_share" not in c:
                    continue
                lw = 2.2 - 0.8 * (via or 0)  # the conditionings' shares nearly coincide
                ax.plot(_a(c["share_times"]), c["task_share"], ls=ls, color=col, lw=lw,
                        label=case_label(c))  # fmt: skip
        rec = next(r.record for r in g.runs)
        ax.axvline(rec["via_times"][0], color="0.6", lw=0.8)
        ax.axvline(rec["condition_time"], color="tab:red", lw=0.8)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("task share of the ee acceleration")
        ax.set_title(f"{g.label}: end-effector task vs joint prior, share tr(W)/2", fontsize=9)
        ax.legend(fontsize=6, loc="lower left", ncol=2)
        t, sd = _a(rec["times"]), _a(rec["reference"]["std"])
        bx.semilogy(t, 1e3 * sd.max(axis=1), color="tab:blue", label="demonstrated (task ProMP)")
        for j in _vias([g]):
            c = _find(g, "condition", via=j)
            bx.semilogy(t, 1e3 * _a(c["conditioned"]["std"]).max(axis=1),
                        color=VIA_COLORS[j % len(VIA_COLORS)], lw=2.2 - 0.8 * j,
                        label=f"conditioned on via-point {j}")  # fmt: skip
        bx.set_xlabel("t [s]")
        bx.set_ylabel("position sd, larger axis [mm]")
        bx.set_title(f"{g.label}: the task's spread (what its priority follows)", fontsize=9)
        bx.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def _summary_row(run) -> dict:
    r = run.record
    row = {"label": case_label(r), "overrides": list(run.overrides), "folder": str(run.folder)}
    row.update({k: r[k] for k in _SCALARS if k in r})
    row["task_share_at_0.6s"] = share_at(r)
    if "mean_error" in r:
        row["mean_error_per_time"] = _a(r["mean_error"])[::STRIDE]
        row["std_ratio_per_time"] = _a(r["std_ratio"])[::STRIDE]
        row["mean_path"] = _a(r["mean"])[::STRIDE]
    for k in ("joint_gamma_median", "task_share"):
        if k in r:
            row[k] = r[k]
    return row


def report(runs, out: Path, *, cell_keys, not_in_key) -> list[Path]:
    """Every table and figure from ``runs``; prints the table; returns the paths written."""
    if not runs:
        return []
    groups = group_runs(runs, cell_keys, not_in_key)
    table = markdown(groups)
    rec = runs[0].record
    summary = {
        "groups": [
            {
                "label": g.label,
                "values": g.values,
                "config": g.runs[0].config,
                "rows": [_summary_row(r) for r in sorted(g.runs, key=lambda r: _order(r.record))],
            }
            for g in groups
        ],
        "times": _a(rec["times"])[::STRIDE],
        "share_times": rec["share_times"],
        "paper": PAPER,
        "markdown": table,
    }
    paths = [
        save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION),
        out / "v_a.md",
        out / "fig3.png",
        out / "paths.png",
        out / "priority.png",
    ]
    with atomic_open(out / "v_a.md", "w") as f:
        f.write("# Sec. V-A on the 7-link planar arm\n\n" + table)
    plot(groups, out / "fig3.png")
    plot_plane(groups, out / "paths.png")
    plot_priority(groups, out / "priority.png")
    print(table)
    return paths
