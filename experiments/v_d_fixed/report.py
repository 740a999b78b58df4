"""Table II from the runs in an output folder: the tables, the figures, ``summary.json``."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from experiments._plots import pyplot, save_figure
from experiments.v_d_fixed import scene
from wbc._io import atomic_open, save_json
from wbc.promp import PRIORITY_ABLATIONS
from wbc.robots import _icub

SUMMARY_KIND = "wbc.experiments.v_d_fixed.summary"
SUMMARY_VERSION = 3

#: The paper's Table II (Sec. V-D): (left task error, right task error) [cm], (mean, std).
PAPER = {
    ("blue", "marker"): ((2.38, 0.91), (3.09, 1.22)),
    ("blue", "ball"): ((2.34, 0.96), (3.18, 1.10)),
    ("blue", "cake"): ((2.05, 0.71), (3.56, 1.45)),
    ("green", "marker"): ((2.21, 0.64), (1.70, 0.81)),
    ("green", "ball"): ((2.47, 0.89), (2.28, 1.26)),
    ("green", "cake"): ((2.97, 0.84), (3.85, 1.02)),
    ("red", "marker"): ((3.67, 0.76), (2.89, 1.66)),
    ("red", "ball"): ((2.82, 0.75), (2.43, 1.13)),
    ("red", "cake"): ((3.31, 1.26), (4.23, 1.62)),
}


def _ms(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and not math.isnan(x)], dtype=float)
    if not v.size:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


def stats(records: list[dict]) -> dict:
    """Error statistics and contact counts of one cell's reproductions (failed ones are
    left out of the errors; ``n_failed`` counts them)."""
    ok = [r for r in records if not r["failure"]]
    lm, ls = _ms([r["left_error_cm"] for r in ok])
    rm, rs = _ms([r["right_error_cm"] for r in ok])
    return {
        "n_reproductions": len(records),
        "n_failed": len(records) - len(ok),
        "left_error_cm_mean": lm,
        "left_error_cm_std": ls,
        "right_error_cm_mean": rm,
        "right_error_cm_std": rs,
        "n_touched": sum(bool(r["hand_table_contact"]) for r in ok),
        "n_contact_at_end": sum(bool(r["contact_at_end"]) for r in ok),
        "n_other_contacts": sum(bool(r["other_contacts"]) for r in ok),
        "other_contacts": sorted({g for r in ok for g in r["other_contacts"]}),
        "first_contact_s_mean": _ms(
            [r["first_contact_s"] for r in ok if r["first_contact_s"] is not None]
        )[0],
    }


def _fmt(mean: float, std: float) -> str:
    if math.isnan(mean):
        return "—"
    return f"{mean:.2f} ± {std:.2f}" if not math.isnan(std) else f"{mean:.2f}"


def variant_name(priorities: str, stochastic: bool) -> str:
    """``learned``, ``learned+sampled``, ``equal``, ...: a row of the ablation table."""
    return priorities + ("+sampled" if stochastic else "")


def markdown(rows: list[dict], sampled: list[dict] | None = None) -> str:
    """Table II laid out as in the paper, with the paper's numbers beside ours (and, when
    given, the sampled reproductions' errors beside the deterministic ones)."""
    s_of = {(r["contact"], r["object"]): r for r in sampled or []}
    extra = " | left, sampled | right, sampled" if s_of else ""
    lines = [
        "| Contact — Object | Left task err. [cm] ours | (paper) | Right task err. [cm] ours "
        f"| (paper){extra} | left hand touched table | in contact at end | other contacts |",
        "|---|---|---|---|---|" + ("---|---|" if s_of else "") + "---|---|---|",
    ]
    higher = {"left": 0, "right": 0}
    for r in rows:
        key = (r["contact"], r["object"])
        (pl, pls), (pr, prs) = PAPER[key]
        higher["left"] += bool(r["left_error_cm_mean"] > pl)
        higher["right"] += bool(r["right_error_cm_mean"] > pr)
        n = r["n_reproductions"] - r["n_failed"]
        cols = ""
        if s_of:
            q = s_of[key]
            cols = (
                f" | {_fmt(q['left_error_cm_mean'], q['left_error_cm_std'])}"
                f" | {_fmt(q['right_error_cm_mean'], q['right_error_cm_std'])}"
            )
        lines.append(
            f"| {r['contact'].capitalize()} — {r['object'].capitalize()} "
            f"| {_fmt(r['left_error_cm_mean'], r['left_error_cm_std'])} | ({pl:.2f} ± {pls:.2f}) "
            f"| {_fmt(r['right_error_cm_mean'], r['right_error_cm_std'])} | ({pr:.2f} ± {prs:.2f})"
            f"{cols} | {r['n_touched']}/{n} | {r['n_contact_at_end']}/{n} "
            f"| {', '.join(r['other_contacts']) or '—'} |"
        )
    n = {r["n_reproductions"] for r in rows}
    failed = sum(r["n_failed"] for r in rows)
    lines += [
        "",
        f"{'/'.join(map(str, sorted(n)))} reproductions per combination; {failed} failed in "
        "all. Errors: distance of the task point from its nominal target at the end of the "
        "primitive (left: the hand's contact point, target "
        f"{100 * scene.CONTACT_DEPTH:.1f} cm below the table top; right: the palm `r_gripper`). "
        f"Ours (deterministic) above the paper's mean: left {higher['left']}/{len(rows)}, "
        f"right {higher['right']}/{len(rows)} cells.",
    ]
    return "\n".join(lines) + "\n"


def aggregate(records: list[dict]) -> dict:
    """One variant over all cells: errors' mean ± std over every reproduction [cm], contact
    counts."""
    ok = [r for r in records if not r["failure"]]
    lm, ls = _ms([r["left_error_cm"] for r in ok])
    rm, rs = _ms([r["right_error_cm"] for r in ok])
    return {
        "n_reproductions": len(records),
        "n_failed": len(records) - len(ok),
        "left_error_cm_mean": lm,
        "left_error_cm_std": ls,
        "right_error_cm_mean": rm,
        "right_error_cm_std": rs,
        "sum_error_cm_mean": _ms([r["left_error_cm"] + r["right_error_cm"] for r in ok])[0],
        "n_touched": sum(bool(r["hand_table_contact"]) for r in ok),
        "n_contact_at_end": sum(bool(r["contact_at_end"]) for r in ok),
        # reproductions in which MuJoCo clipped a torque at some tick (issue 10)
        "n_saturated": sum(int(r.get("saturated_ticks") or 0) > 0 for r in ok),
    }


def _setup_title(label: str) -> str:
    return label or "base config"


def _window(points: list, margin: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """``(x range, y range reversed)`` [m] around top-view points (n, 2), for a top view
    with the robot's left (+y) on the left."""
    p = np.asarray(points)
    return (p[:, 0].min() - margin, p[:, 0].max() + margin), (
        p[:, 1].max() + margin,
        p[:, 1].min() - margin,
    )


def plot(setups: list[dict], path: Path, common: str = "") -> None:
    """Hand paths of every reproduction, one column per variant (priorities, sampled or
    not) and three rows per setup: the top view of the left hand around the contact
    locations (its contact point coloured by the location it goes to; open circles: the
    contact targets; filled triangles: where the left hand first touched the table; red
    crosses: the end of a left hand that never touched it), the top view of the right palm
    around the objects (crosses; its end points as dots coloured like the left hand's
    location), and the left contact point's height over time (triangles: the first
    contact). ``setups``: ``[{"label": str, "variants": {name: {(contact, object):
    records}}}]``; ``common``: what every setup shares (in the title)."""
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    names = []
    for s in setups:
        names += [n for n in s["variants"] if n not in names]
    names = sorted(names, key=_variant_order) or ["—"]
    n_setups = max(len(setups), 1)
    rows, cols = 3 * n_setups, len(names)
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(3.6 * cols + 0.6, 2.7 * rows + 0.6),
        squeeze=False,
        gridspec_kw={"height_ratios": [1.0, 1.0, 0.9] * n_setups},
    )
    (cx, cy), (hx, hy) = _icub.TABLE_CENTER, _icub.TABLE_HALF_SIZE
    left_pts = [scene.contact_target(c)[:2] for c in scene.CONTACTS]
    right_pts = [scene.object_target(o)[:2] for o in scene.OBJECTS]
    for s in setups:
        for runs in s["variants"].values():
            for recs in runs.values():
                for r in recs:
                    if r.get("left_path") is not None:
                        left_pts += list(np.asarray(r["left_path"])[-len(r["times"]) // 3 :, :2])
                        right_pts += list(np.asarray(r["right_path"])[:, :2])
    windows = (_window(left_pts, 0.03), _window(right_pts, 0.03))
    for si, s in enumerate(setups):
        for vi, name in enumerate(names):
            lview, rview, height = (axes[3 * si + k, vi] for k in range(3))
            for ax in (lview, rview):
                ax.add_patch(Rectangle((cy - hy, cx - hx), 2 * hy, 2 * hx, color="0.92", zorder=0))
            runs = s["variants"].get(name, {})
            recs_all = [r for recs in runs.values() for r in recs]
            for (contact, _obj), recs in runs.items():
                color = scene.COLORS[contact]
                for r in recs:
                    if r["failure"] or "left_path" not in r:
                        continue
                    xl, xr = np.asarray(r["left_path"]), np.asarray(r["right_path"])
                    lview.plot(xl[:, 1], xl[:, 0], color=color, lw=0.7, alpha=0.6)
                    rview.plot(xr[:, 1], xr[:, 0], color="0.45", lw=0.6, alpha=0.5)
                    rview.plot(xr[-1, 1], xr[-1, 0], "o", ms=3, color=color)
                    z = 100 * (xl[:, 2] - _icub.TABLE_HEIGHT)
                    height.plot(r["times"], z, color=color, lw=0.7, alpha=0.7)
                    if r.get("first_contact_point") is not None:
                        p = np.asarray(r["first_contact_point"])
                        kw = {"marker": "v", "ms": 6, "color": color, "mec": "k", "mew": 0.5}
                        lview.plot(p[1], p[0], ls="none", **kw)
                        t0 = r["first_contact_s"]
                        height.plot(t0, 100 * (p[2] - _icub.TABLE_HEIGHT), ls="none", **kw)
                    else:
                        lview.plot(xl[-1, 1], xl[-1, 0], "x", color="crimson", ms=7, mew=1.5)
            for c in scene.CONTACTS:
                g = scene.contact_target(c)
                lview.plot(g[1], g[0], "o", ms=12, mfc="none", mew=1.5, color=scene.COLORS[c])
            for o in scene.OBJECTS:
                g = scene.object_target(o)
                rview.plot(g[1], g[0], "kx", ms=9, mew=1.5)
                if vi == 0:
                    rview.annotate(o, (g[1], g[0]), textcoords="offset points", xytext=(5, 4))
            for ax, (xlim, ylim) in zip((lview, rview), windows):
                ax.set_xlim(*ylim)
                ax.set_ylim(*xlim)
                ax.set_aspect("equal", adjustable="box")
                ax.set_xlabel("y [m] (left is +y)", fontsize=8)
            a = aggregate(recs_all) if recs_all else None
            head = f"{_setup_title(s['label'])}\n" if len(setups) > 1 else ""
            if a:
                head += (
                    f"{name}: left {_fmt(a['left_error_cm_mean'], a['left_error_cm_std'])}, "
                    f"right {_fmt(a['right_error_cm_mean'], a['right_error_cm_std'])} cm\n"
                    f"touched {a['n_touched']}/{a['n_reproductions']}"
                    f", at end {a['n_contact_at_end']}/{a['n_reproductions']}"
                    f", failed {a['n_failed']}"
                )
            else:
                head += f"{name}: no runs"
                height.axis("off")
            lview.set_title(head, fontsize=8)
            height.axhline(0.0, color="k", lw=1)
            height.axhline(-100 * scene.CONTACT_DEPTH, color="k", ls="--", lw=0.8)
            height.set_xlabel("t [s]", fontsize=8)
            if vi == 0:
                lview.set_ylabel("left hand: x [m]", fontsize=8)
                rview.set_ylabel("right palm: x [m]", fontsize=8)
                height.set_ylabel("left contact point\nabove the table [cm]", fontsize=8)
            for ax in (lview, rview, height):
                ax.tick_params(labelsize=7)
                ax.grid(True, alpha=0.25)
    handles = [
        Line2D([], [], color=scene.COLORS[c], lw=1.5, label=f"left hand → {c}")
        for c in scene.CONTACTS
    ]
    handles += [
        Line2D([], [], color="0.45", lw=1, label="right palm (dot: its end)"),
        Line2D([], [], marker="o", mfc="none", color="k", ls="none", label="contact target"),
        Line2D([], [], marker="x", color="k", ls="none", label="object"),
        Line2D(
            [], [], marker="v", color="0.6", mec="k", ls="none", label="first touch of the table"
        ),
        Line2D([], [], marker="x", color="crimson", ls="none", label="never touched (end)"),
        Line2D([], [], color="k", ls="--", lw=0.8, label="contact target depth"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8)
    title = "Table II: nine contact × object combinations, never demonstrated together"
    fig.suptitle(title + (f"  ({common})" if common else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0.5 / fig.get_figheight(), 1, 1 - 0.3 / fig.get_figheight()))
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)


def plot_trace(tr: dict, path: Path) -> None:
    """The tasks' shares along one reproduction (learned solid, time-average dashed) beside
    the demonstrated position sd of the two primitives."""
    plt = pyplot()

    fig, (ax_s, ax_p, ax_d) = plt.subplots(1, 3, figsize=(16, 4.2))
    colors = {"left": "tab:blue", "right": "tab:red", "prior": "0.4"}
    n = int(tr["learned"].get("n_joints", 17))
    for mode, ls in (("learned", "-"), ("time_average", "--")):
        if mode not in tr:
            continue
        t = np.asarray(tr[mode]["times"])
        for name, share in tr[mode]["shares"].items():
            if name == "prior":
                continue
            # the part of its 3 directions the task leaves to the prior: 1 − n s_i / 3
            yielded = np.clip(1.0 - n * np.asarray(share) / 3.0, 1e-6, None)
            ax_s.plot(t, yielded, ls, color=colors.get(name, "k"), label=f"{name} ({mode})")
    ax_s.set_ylabel("1 − n·s_i / m_i  (yielded to the prior)")
    ax_s.set_title("part of each hand's directions the prior takes")
    learned = tr["learned"]
    for name, sd in learned["priority_sd"].items():
        g = np.asarray(learned["priority_times"][name])
        for a, ls in zip(range(3), ("-", "--", ":")):
            ax_p.plot(g, np.asarray(sd)[:, a], ls, color=colors[name], label=f"{name} {'xyz'[a]}")
    ax_p.set_yscale("log")
    ax_p.set_ylabel("priority sd, √diag [m/s²]")
    ax_p.set_title("learned priority covariance (smaller = more important)")
    t = np.asarray(learned["times"])
    for name, sd in learned["sd"].items():
        for a, ls in zip(range(3), ("-", "--", ":")):
            ax_d.plot(
                t, 100 * np.asarray(sd)[:, a], ls, color=colors[name], label=f"{name} {'xyz'[a]}"
            )
    ax_d.set_ylabel("demonstrated position sd [cm]")
    ax_d.set_title("spread of the two primitives")
    for ax in (ax_s, ax_p, ax_d):
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    setup = f" ({learned['setup']})" if learned.get("setup") else ""
    fig.suptitle(
        f"V-D priorities: {learned['contact']} — {learned['object']}, reproduction 0{setup}"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)


#: Config keys that say which cell a run is (not which setup): the variant, the
#: combination, the reproduction; and keys that never change a record.
CELL_KEYS = ("kind", "contact", "object", "rep", "priorities", "stochastic")
NOT_SETUP = (*CELL_KEYS, "out", "experiment", "defaults")
NOT_SETUP += ("n_reproductions", "ablations", "sampled", "trace", "media")


def _variant_order(name: str) -> tuple:
    base, _, sampled = name.partition("+")
    order = list(PRIORITY_ABLATIONS)
    return (bool(sampled), order.index(base) if base in order else len(order), name)


def group_runs(runs: list, cfg=None) -> list[dict]:
    """The runs grouped by setup: the config values that set a run apart from the others
    (:func:`experiments._app.variant_labels`, less the cell keys :data:`CELL_KEYS` and the
    counts). The setup of ``cfg`` (the base config, when it has runs) comes first, the
    others sorted by label.

    Returns ``[{"label": str, "config": dict (the first run's, less the cell keys),
    "variants": {name: {(contact, object): [records by rep]}}, "traces": {priorities:
    record}, "media": {name: Run}, "n_runs": int}]``."""
    from experiments._app import Run, variant_labels

    labels = variant_labels(runs, NOT_SETUP)
    base = None
    if cfg is not None and runs:
        from omegaconf import OmegaConf

        plain = OmegaConf.to_container(cfg, resolve=True)
        plain.pop("hydra", None)
        both = variant_labels([*runs, Run(plain, {}, (), Path("."), 0.0)], NOT_SETUP)
        base = next((labels[i] for i, b in enumerate(both[:-1]) if b == both[-1]), None)
    groups: dict[str, dict] = {}
    for run, label in zip(runs, labels):
        g = groups.setdefault(
            label,
            {
                "label": label,
                "config": {k: v for k, v in run.config.items() if k not in CELL_KEYS},
                "variants": {},
                "traces": {},
                "media": {},
                "n_runs": 0,
                "_reps": {},
            },
        )
        g["n_runs"] += 1
        c = run.config
        name = variant_name(c["priorities"], c["stochastic"])
        if c["kind"] == "trace":
            g["traces"][c["priorities"]] = run.record
            continue
        if c["kind"] == "media":
            g["media"][name] = run
            continue
        cell = (c["contact"], c["object"])
        g["_reps"].setdefault(name, {}).setdefault(cell, []).append((c["rep"], run.record))
    order = list(scene.CONTACTS), list(scene.OBJECTS)
    result = []
    for label in sorted(groups, key=lambda k: (k != base, k)):
        g = groups[label]
        reps = g.pop("_reps")
        for name in sorted(reps, key=_variant_order):
            cells = sorted(reps[name], key=lambda k: (order[0].index(k[0]), order[1].index(k[1])))
            g["variants"][name] = {
                cell: [r for _, r in sorted(reps[name][cell], key=lambda x: x[0])] for cell in cells
            }
        result.append(g)
    return result


def ablation_markdown(setups: list[dict]) -> str:
    """The priority ablation: per setup and variant, the errors over all its cells and in
    how many cells the learned (deterministic) priorities of the same setup beat it (lower
    left + right error)."""
    many = len(setups) > 1
    lines = [
        ("| setup " if many else "")
        + "| priorities | left err. [cm] | right err. [cm] | left + right [cm] "
        "| touched table | in contact at end | torque saturated | failed "
        "| cells where learned is better |",
        ("|---" if many else "") + "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in setups:
        base = s["variants"].get("learned")
        for name, runs in s["variants"].items():
            a = aggregate([r for recs in runs.values() for r in recs])
            better = "—"
            if base is not None and name != "learned":
                wins, n = 0, 0
                for key, recs in runs.items():
                    if key not in base:
                        continue
                    sb, sv = stats(base[key]), stats(recs)
                    eb = sb["left_error_cm_mean"] + sb["right_error_cm_mean"]
                    ev = sv["left_error_cm_mean"] + sv["right_error_cm_mean"]
                    wins += bool(eb < ev or (math.isnan(ev) and not math.isnan(eb)))
                    n += 1
                better = f"{wins}/{n}"
            lines.append(
                (f"| {_setup_title(s['label'])} " if many else "")
                + f"| {name} | {_fmt(a['left_error_cm_mean'], a['left_error_cm_std'])} "
                f"| {_fmt(a['right_error_cm_mean'], a['right_error_cm_std'])} "
                f"| {_fmt(a['sum_error_cm_mean'], math.nan)} "
                f"| {a['n_touched']}/{a['n_reproductions']} "
                f"| {a['n_contact_at_end']}/{a['n_reproductions']} "
                f"| {a['n_saturated']}/{a['n_reproductions']} | {a['n_failed']} | {better} |"
            )
    return "\n".join(lines) + "\n"


def _common(setups: list[dict]) -> str:
    """What every setup shares that a reader asks first: the solver and its options."""
    conf = setups[0]["config"] if setups else {}
    solver = conf.get("solver", {})
    if not solver or any("solver." in s["label"] for s in setups):
        return ""
    opts = ", ".join(f"{k}={v}" for k, v in sorted((solver.get("options") or {}).items()))
    return f"solver {solver.get('name')}" + (f" ({opts})" if opts else "")


def write_media(setup: dict, out: Path, slug: str = "", labelled: bool = False) -> list[Path]:
    """``frames<slug>.png`` (one row per variant of the setup's media runs, one column per
    frame time) and ``videos<slug>/<variant>.mp4`` (each media run's video, copied) under
    ``out``; returns the paths written. A media run whose files are missing or unreadable is
    named in the figure's title, not dropped silently."""
    from wbc._io import load_npz
    from wbc.errors import FileFormatError
    from wbc.viz import frames_grid

    rows, times, missing, paths = {}, None, [], []
    for name in sorted(setup["media"], key=_variant_order):
        run = setup["media"][name]
        r = run.record
        if r["failure"] or not r.get("frames"):
            missing.append(f"{name} (failed)")
            continue
        try:
            data = load_npz(Path(run.folder) / r["frames"], "V-D media frames")
            video = (Path(run.folder) / r["video"]).read_bytes()
        except (FileFormatError, OSError):
            missing.append(f"{name} (files missing)")
            continue
        label = (
            f"{name}\nleft {r['left_error_cm']:.1f} cm, right {r['right_error_cm']:.1f} cm"
            f"\n{'touched' if r['hand_table_contact'] else 'no touch'}"
        )
        rows[label] = data["frames"]
        times = data["times"]
        target = out / f"videos{slug}" / f"{name}.mp4"
        with atomic_open(target, "wb") as f:
            f.write(video)
        paths.append(target)
    if rows:
        run = next(iter(setup["media"].values()))
        c = run.config
        title = f"V-D, {c['contact']} — {c['object']}, reproduction {c['rep']}"
        if labelled:
            title += f" ({_setup_title(setup['label'])})"
        if missing:
            title += "; not shown: " + ", ".join(missing)
        path = out / f"frames{slug}.png"
        frames_grid(rows, path, titles=[f"t = {t:.2f} s" for t in times], suptitle=title, dpi=80)
        paths.insert(0, path)
    return paths


def report(cfg, runs: list, out: Path) -> list[Path]:
    """Table II, the ablation, the figures and ``summary.json`` from every run in ``out``
    (:func:`group_runs`: one section per setup); prints the tables; returns the paths
    written."""
    out = Path(out)
    setups = group_runs(runs, cfg)
    common = _common(setups)
    sections, summary_setups = [], []
    for s in setups:
        rows_of = {
            name: [{"contact": c, "object": o, **stats(recs)} for (c, o), recs in cells.items()]
            for name, cells in s["variants"].items()
        }
        main = "learned" if "learned" in rows_of else next(iter(rows_of), None)
        title = f"## {_setup_title(s['label'])}: Table II ({main} priorities)\n\n"
        if main is None:
            sections.append(title + "no reproductions\n")
        else:
            sections.append(title + markdown(rows_of[main], rows_of.get("learned+sampled")))
        summary_setups.append(
            {
                "label": s["label"],
                "config": s["config"],
                "n_runs": s["n_runs"],
                "variants": {
                    name: {
                        "cells": rows,
                        "all": aggregate(
                            [r for recs in s["variants"][name].values() for r in recs]
                        ),
                    }
                    for name, rows in rows_of.items()
                },
                "trace": s["traces"] or None,
                "media": {name: str(run.folder) for name, run in s["media"].items()} or None,
            }
        )
    ablation = ablation_markdown(setups)
    n_runs = sum(s["n_runs"] for s in setups)
    head = (
        "# Table II (paper Sec. V-D) on the simulated iCub\n\n"
        f"{n_runs} runs in {len(setups)} setup(s)" + (f"; {common}" if common else "") + ".\n\n"
    )
    text = head + "\n".join(sections) + "\n## Priority ablation (all cells)\n\n" + ablation
    paths = [out / "table2.md", out / "paths.png"]
    with atomic_open(paths[0], "w") as f:
        f.write(text)
    plot(setups, paths[1], common)
    traced = next((s for s in setups if "learned" in s["traces"]), None)
    if traced is not None:
        tr = dict(traced["traces"])
        if len(setups) > 1:
            tr["learned"] = {**tr["learned"], "setup": _setup_title(traced["label"])}
        plot_trace(tr, out / "priorities.png")
        paths.append(out / "priorities.png")
    media = [s for s in setups if s["media"]]
    for k, s in enumerate(media):
        slug = "" if k == 0 else "_" + (re.sub(r"[^\w.=-]+", "_", s["label"]) or str(k))
        paths += write_media(s, out, slug, len(setups) > 1)
    summary = {
        "n_runs": n_runs,
        "setups": summary_setups,
        "paper": {f"{c}-{o}": v for (c, o), v in PAPER.items()},
    }
    summary_path = save_json(
        out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION
    )
    paths.append(summary_path)
    print(text)
    return paths
