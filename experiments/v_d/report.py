"""Table II from the saved reproductions: the table, the figure, ``summary.json``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from experiments.v_d import scene
from wbc._io import atomic_open, save_json
from wbc.robots import _icub

SUMMARY_KIND = "wbc.experiments.v_d.summary"
SUMMARY_VERSION = 2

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
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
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


def ablation_markdown(variants: dict[str, dict[tuple[str, str], list[dict]]]) -> str:
    """The priority ablation: per variant, the errors over all nine cells and how many cells
    the learned (deterministic) priorities beat it in (lower left + right error)."""
    base = variants.get("learned")
    lines = [
        "| priorities | left err. [cm] | right err. [cm] | left + right [cm] "
        "| touched table | in contact at end | torque saturated | failed "
        "| cells where learned is better |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, runs in variants.items():
        a = aggregate([r for recs in runs.values() for r in recs])
        better = "—"
        if base is not None and name != "learned":
            wins = 0
            for key, recs in runs.items():
                sb, sv = stats(base[key]), stats(recs)
                eb = sb["left_error_cm_mean"] + sb["right_error_cm_mean"]
                ev = sv["left_error_cm_mean"] + sv["right_error_cm_mean"]
                wins += bool(eb < ev or math.isnan(ev))
            better = f"{wins}/{len(runs)}"
        lines.append(
            f"| {name} | {_fmt(a['left_error_cm_mean'], a['left_error_cm_std'])} "
            f"| {_fmt(a['right_error_cm_mean'], a['right_error_cm_std'])} "
            f"| {a['sum_error_cm_mean']:.2f} | {a['n_touched']}/{a['n_reproductions']} "
            f"| {a['n_contact_at_end']}/{a['n_reproductions']} "
            f"| {a['n_saturated']}/{a['n_reproductions']} | {a['n_failed']} | {better} |"
        )
    return "\n".join(lines) + "\n"


def plot(runs: dict[tuple[str, str], list[dict]], path: Path) -> None:
    """Hand paths of every reproduction: top view and the left hand's height over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, (top, height) = plt.subplots(1, 2, figsize=(13, 5.5))
    (cx, cy), (hx, hy) = _icub.TABLE_CENTER, _icub.TABLE_HALF_SIZE
    top.add_patch(Rectangle((cy - hy, cx - hx), 2 * hy, 2 * hx, color="0.85", zorder=0))
    for (contact, _obj), recs in runs.items():
        color = scene.COLORS[contact]
        for r in recs:
            if "left_path" not in r:
                continue
            xl, xr = np.asarray(r["left_path"]), np.asarray(r["right_path"])
            top.plot(xl[:, 1], xl[:, 0], color=color, lw=0.6, alpha=0.6)
            top.plot(xr[:, 1], xr[:, 0], color="0.3", lw=0.6, alpha=0.4)
            height.plot(r["times"], 100 * (xl[:, 2] - _icub.TABLE_HEIGHT), color=color, lw=0.6)
    for name in scene.CONTACTS:
        g = scene.contact_target(name)
        top.plot(g[1], g[0], "o", ms=9, mfc="none", color=scene.COLORS[name], label=name)
    for name in scene.OBJECTS:
        g = scene.object_target(name)
        top.plot(g[1], g[0], "kx", ms=9)
        top.annotate(name, (g[1], g[0]), textcoords="offset points", xytext=(5, 5))
    top.invert_xaxis()
    top.set_xlabel("y [m] (left is +y)")
    top.set_ylabel("x [m] (forward)")
    top.set_title("top view: left contact point (coloured), right palm (grey)")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(loc="lower left", fontsize=8)
    height.axhline(0.0, color="k", lw=1)
    height.axhline(-100 * scene.CONTACT_DEPTH, color="k", ls="--", lw=0.8)
    height.set_xlabel("t [s]")
    height.set_ylabel("left contact point above the table top [cm]")
    height.set_title("left hand height (dashed: the contact target)")
    fig.suptitle("Table II: nine contact × object combinations, never demonstrated together")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def plot_trace(tr: dict, path: Path) -> None:
    """The tasks' shares along one reproduction (learned solid, time-average dashed) beside
    the demonstrated position sd of the two primitives."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig.suptitle(f"V-D priorities: {learned['contact']} — {learned['object']}, reproduction 0")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def write(
    out: Path,
    variants: dict[str, dict[tuple[str, str], list[dict]]],
    config: dict,
    trace: dict | None = None,
) -> dict:
    """Summarise, write ``summary.json``, ``table2.md``, ``paths.png`` (and, with a
    ``trace``, ``priorities.png``). ``variants``: {variant name: {(contact, object):
    records}}; the table is the ``learned`` (deterministic) variant's, with the
    ``learned+sampled`` one beside it when present."""
    rows_of = {
        name: [{"contact": c, "object": o, **stats(recs)} for (c, o), recs in runs.items()]
        for name, runs in variants.items()
    }
    main = "learned" if "learned" in variants else next(iter(variants))
    paper = {f"{c}-{o}": v for (c, o), v in PAPER.items()}
    summary = {"variants": rows_of, "paper": paper, "config": config, "trace": trace}
    summary["ablation"] = {
        name: aggregate([r for recs in runs.values() for r in recs])
        for name, runs in variants.items()
    }
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    table = markdown(rows_of[main], rows_of.get("learned+sampled"))
    ablation = ablation_markdown(variants)
    with atomic_open(out / "table2.md", "w") as f:
        f.write(
            f"# Table II (paper Sec. V-D) on the simulated iCub ({main} priorities)\n\n"
            + table
            + "\n## Priority ablation (all nine cells)\n\n"
            + ablation
        )
    plot(variants[main], out / "paths.png")
    if trace is not None:
        plot_trace(trace, out / "priorities.png")
    summary["markdown"] = table + "\n" + ablation
    return summary
