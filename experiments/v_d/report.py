"""Cells, one cell, and the report of the standing V-D (the app's functions; no runner here).

Rows: the nine contact × object combinations with support, and each object's reach without
support (``contact = "none"``), per solver; a row's cells are its reproductions
``rep = 0 .. n_reproductions − 1``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from experiments.v_d import reproduce, scene
from wbc._io import atomic_open, save_json

#: The config keys a row is named by (the solver: its name is the method), and ``rep``.
CELL_KEYS = ("contact", "object", "support", "rep", "solver")
#: The record keys averaged into a row (mean over its reproductions); None values left out.
MEANS = {
    "left_error_cm_mean": "left_error_cm",
    "right_error_cm_mean": "right_error_cm",
    "fall_rate": "fall",
    "contact_at_end_rate": "contact_at_end",
    "support_force_n_mean": "support_force_n",
    "support_force_cmd_n_mean": "support_force_cmd_n",
    "cone_violation_pct_mean": "cone_violation_pct",
}


def cells(cfg: DictConfig, done) -> list[list[str]]:
    """Every reproduction of every row, for the base config's solver."""
    out = []
    for obj in scene.OBJECTS:
        for contact in scene.CONTACTS:
            for rep in range(cfg.n_reproductions):
                out.append([f"contact={contact}", f"object={obj}", "support=true", f"rep={rep}"])
        for rep in range(cfg.n_reproductions):
            out.append(
                [
                    f"contact={next(iter(scene.CONTACTS))}",
                    f"object={obj}",
                    "support=false",
                    f"rep={rep}",
                ]
            )
    return out


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    """One reproduction (:func:`experiments.v_d.reproduce.reproduce`)."""
    return reproduce.reproduce(cfg)


def describe(run) -> str:
    r = run.record
    what = "fell" if r["fall"] else "stood"
    left = f", left {r['left_error_cm']:.1f} cm" if r["left_error_cm"] is not None else ""
    return (
        f"{r['contact']}-{r['object']} {r['solver']} rep {r['rep']}: {what}, right "
        f"{r['right_error_cm']:.1f} cm{left}, CoM margin {r['com_margin_feet_min_cm']:.1f} cm"
    )


def _mean(values) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def rows(runs) -> list[dict]:
    """One row per (solver, contact, object, support) and per other config value that
    differs between the runs (seed): every run lands in a row."""
    from experiments._app import variant_labels

    labels = variant_labels(runs, CELL_KEYS)
    groups: dict[tuple, list] = {}
    for run, label in zip(runs, labels, strict=True):
        r = run.record
        key = (r["solver"], r["contact"], r["object"], r["support"], label)
        groups.setdefault(key, []).append(r)
    out = []
    for (solver, contact, obj, support, variant), recs in sorted(
        groups.items(), key=lambda kv: (kv[0][0], not kv[0][3], kv[0][2], kv[0][1], kv[0][4])
    ):
        row = {
            "contact": contact,
            "object": obj,
            "method": solver,
            "support": support,
            "variant": variant,
            "n_reproductions": len(recs),
        }
        for name, key in MEANS.items():
            row[name] = _mean(r[key] for r in recs)
        row["right_error_cm_std"] = float(np.std([r["right_error_cm"] for r in recs]))
        row["com_margin_feet_min_cm"] = _mean([min(r["com_margin_feet_min_cm"] for r in recs)])
        row["com_margin_support_min_cm"] = _mean(
            [min(r["com_margin_support_min_cm"] for r in recs)]
        )
        row["controller_failures"] = sum(bool(r["failure"]) for r in recs)
        if not support:
            row["left_error_cm_mean"] = None
            row["contact_at_end_rate"] = None
        out.append(row)
    return out


def _fmt(v, spec=".1f") -> str:
    if v is None:
        return "–"
    return format(v, spec)


def table(rs: list[dict]) -> str:
    head = (
        "| contact | object | method | support | falls | left err [cm] | right err [cm] | "
        "contact at end | hand force [N] | min CoM margin feet / support [cm] | "
        "cone violations [%] | n |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rs:
        n = r["n_reproductions"]
        method = f"{r['method']} {r['variant']}".strip()
        lines.append(
            f"| {r['contact']} | {r['object']} | {method} "
            f"| {'yes' if r['support'] else 'no'} "
            f"| {round(r['fall_rate'] * n)}/{n} | {_fmt(r['left_error_cm_mean'])} "
            f"| {_fmt(r['right_error_cm_mean'])} ± {_fmt(r['right_error_cm_std'])} "
            f"| {_fmt(r['contact_at_end_rate'], '.0%') if r['support'] else '–'} "
            f"| {_fmt(r['support_force_n_mean']) if r['support'] else '–'} "
            f"| {_fmt(r['com_margin_feet_min_cm'])} / {_fmt(r['com_margin_support_min_cm'])} "
            f"| {_fmt(r['cone_violation_pct_mean'])} | {n} |"
        )
    return head + "\n".join(lines) + "\n"


def _figures(runs, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for run in sorted(runs, key=lambda r: (r.record["support"], r.record["object"])):
        r = run.record
        if r["rep"] != 0:
            continue
        tr = r["trace"]
        style = "-" if r["support"] else "--"
        label = f"{r['contact']}-{r['object']} {r['solver']}"
        axes[0].plot(tr["t"], 100 * np.asarray(tr["margin_feet"]), style, label=label)
        if r["support"]:
            axes[1].plot(tr["t"], tr["force_mujoco"], "-", label=label + " (MuJoCo)")
            axes[1].plot(tr["t"], tr["force_cmd"], ":", color=axes[1].lines[-1].get_color())
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set(
        xlabel="t [s]",
        ylabel="CoM margin to the feet's polygon [cm]",
        title="centre of mass vs support polygon (rep 0; dashed: no support)",
    )
    axes[0].set_ylim(-25, 10)
    axes[1].set(
        xlabel="t [s]",
        ylabel="normal force on the left hand [N]",
        title="support force (solid: MuJoCo, dotted: commanded; clipped)",
    )
    axes[1].set_ylim(-50, 100)  # a run that blows up commands kN before it falls
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    path = out / "com_and_forces.png"
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    paths.append(path)
    # CoM paths in the plane against the feet's polygon
    fig, ax = plt.subplots(figsize=(5, 5))
    robot = scene.robot(tuple(scene.CONTACTS))
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    feet = np.array([model.frame_position(f)[:2] for f in reproduce.FEET])
    hull = reproduce.convex_hull(feet)
    ax.fill(hull[:, 0], hull[:, 1], color="0.85", label="feet's polygon")
    for run in runs:
        r = run.record
        if r["rep"] != 0:
            continue
        xy = np.asarray(r["trace"]["com_xy"])
        ax.plot(xy[:, 0], xy[:, 1], "-" if r["support"] else "--", lw=1)
    for name, (x, y) in scene.CONTACTS.items():
        ax.plot(x, y, "s", color=scene.COLORS[name])
    ax.set(xlabel="x [m]", ylabel="y [m]", title="CoM paths (rep 0; dashed: no support)")
    ax.set_aspect("equal")
    ax.set_xlim(-0.1, 0.45)
    ax.set_ylim(-0.3, 0.3)
    path = out / "com_paths.png"
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    paths.append(path)
    return paths


def report(cfg: DictConfig, runs, out: Path) -> list[Path]:
    """``summary.json`` (``rows``), ``table.md`` and the figures, from every run."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rs = rows(runs)
    for r in rs:
        for k, v in r.items():
            if isinstance(v, float) and not math.isfinite(v):
                r[k] = None
    text = table(rs)
    print(text, end="")
    summary = out / "summary.json"
    save_json(
        summary,
        {"experiment": "v_d", "rows": rs},
        kind="wbc.experiments.v_d.summary",
        version=1,
    )
    md = out / "table.md"
    with atomic_open(md, "w") as fh:
        fh.write(text)
    return [summary, md, *_figures(runs, out)]
