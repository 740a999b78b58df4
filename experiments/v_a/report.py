"""Sec. V-A results: ``summary.json``, ``v_a.md`` (the table) and the figures."""

from __future__ import annotations

from pathlib import Path

from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.v_a.summary"
SUMMARY_VERSION = 1
STRIDE = 10  # ticks between the per-time values kept in summary.json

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
    "n_failed",
    "failures",
    "peak_torque",
    "prior_scale",
    "robust",
    "perturbed",
    "priority",
    "ablation",
    "mean_error_avg",
    "mean_error_max",
    "std_ratio_median",
    "std_ratio_p10",
    "std_ratio_p90",
    "via_point",
    "via_index",
    "via_error_mean",
    "via_error_max",
    "via_std",
    "cond_error_avg",
    "cond_error_max",
    "joint",
    "wall_time_s",
)


def _mm(x) -> str:
    return "—" if x is None else f"{1e3 * x:.1f}"


def markdown(results: dict, solver: str) -> str:
    cases = results["cases"]
    lines = [
        f"Solver `{solver}`; {cases['reproduction'].get('n_reps', '')} end-effector errors in mm; "
        "std ratio = reproduced / demonstrated standard deviation (median [10 %, 90 %] over "
        "ticks and both axes).",
        "",
        "| case | mean error avg (max) [mm] | std ratio | via-point error mean (max) [mm] "
        "| error to conditioned mean [mm] | failed | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in cases.items():
        if "mean_error_avg" not in r:
            lines.append(f"| {name} | — | — | — | — | {r['n_failed']} | |")
            continue
        cond = "via_error_mean" in r
        ratio = (
            "—"
            if cond
            else f"{r['std_ratio_median']:.2f} [{r['std_ratio_p10']:.2f}, {r['std_ratio_p90']:.2f}]"
        )
        err = "—" if cond else f"{_mm(r['mean_error_avg'])} ({_mm(r['mean_error_max'])})"
        via = f"{_mm(r['via_error_mean'])} ({_mm(r['via_error_max'])})" if cond else "—"
        ce = f"{_mm(r['cond_error_avg'])}" if cond else "—"
        ablated = r.get("ablation", "learned") != "learned"
        paper = (
            "passes through"
            if cond
            else {"reproduction": "follows", "original": "worse", "robust": "better"}.get(name, "")
        )
        if ablated:
            paper = "(ablation)"
        label = name
        if cond:
            label = f"condition via {r['via_index']} (joint prior × {r['prior_scale']:g})"
        if ablated:
            stem = label.split(" (")[0].removesuffix("_" + r["ablation"])
            label = f"{stem}, priority {r['ablation']}"
        lines.append(f"| {label} | {err} | {ratio} | {via} | {ce} | {r['n_failed']} | {paper} |")
    j = cases["reproduction"].get("joint")
    if j:
        lines += [
            "",
            f"Joint space (reproduction): mean error {j['mean_error_avg']:.4f} rad avg "
            f"({j['mean_error_max']:.4f} max), std ratio {j['std_ratio_median']:.2f} "
            f"[{j['std_ratio_p10']:.2f}, {j['std_ratio_p90']:.2f}].",
        ]
    return "\n".join(lines) + "\n"


def plot(results: dict, path: Path) -> None:
    """Fig. 3 of the paper: x(t), y(t) of the end effector, demonstrated mean ± 2σ (blue),
    reproductions; rows: reproduction, the two conditionings, robust vs original."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = results["times"]
    mu, sd = results["reference"]["mean"], results["reference"]["std"]
    cases = results["cases"]
    learned = [
        k
        for k in cases
        if k.startswith("condition") and cases[k].get("ablation", "learned") == "learned"
    ]
    # the joint prior as learned (× 1) where it was run, else the first scales
    cond = [k for k in learned if cases[k]["prior_scale"] == 1.0] or learned
    rows = [("reproduction", ["reproduction"])] + [(k, [k]) for k in cond[:2]]
    rows.append(("robust vs original", ["original", "robust"]))
    colors = {"reproduction": "goldenrod", "original": "0.45", "robust": "tab:green"}
    fig, axes = plt.subplots(len(rows), 2, figsize=(11, 2.6 * len(rows)), squeeze=False)
    for r, (title, names) in enumerate(rows):
        for a in range(2):
            ax = axes[r, a]
            ax.fill_between(
                t,
                mu[:, a] - 2 * sd[:, a],
                mu[:, a] + 2 * sd[:, a],
                color="tab:blue",
                alpha=0.25,
                lw=0,
                label="demonstrated ±2σ",
            )
            ax.plot(t, mu[:, a], color="tab:blue", lw=1.5)
            for tv, pv in zip([0.33, 1.0], results["demo_via"].mean(0)):
                ax.plot(tv, pv[a], "s", mfc="none", mec="k", ms=7)
            for name in names:
                c = cases[name]
                if "mean" not in c:
                    continue
                col = colors.get(name, "tab:red")
                if name.startswith("condition"):
                    j = c["via_index"]
                    cm, cs = results["conditioned"][j]
                    ax.fill_between(
                        t,
                        cm[:, a] - 2 * cs[:, a],
                        cm[:, a] + 2 * cs[:, a],
                        color="tab:red",
                        alpha=0.15,
                        lw=0,
                        label="conditioned ±2σ",
                    )
                    ax.plot(
                        results["times"][int(round(0.66 / (t[1] - t[0])))],
                        c["via_point"][a],
                        "s",
                        mfc="none",
                        mec="tab:red",
                        ms=9,
                        mew=2,
                    )
                for x in c["paths"][:10]:
                    ax.plot(t, x[:, a], color=col, lw=0.6, alpha=0.5)
                ax.plot(t, c["mean"][:, a], color=col, lw=2, label=f"{name} mean")
            ax.set_title(f"{title}: end effector {'xy'[a]}", fontsize=9)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{'xy'[a]} [m]")
            if r == 0 or a == 0:
                ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def plot_plane(results: dict, path: Path) -> None:
    """The end-effector paths in the x-y plane: demonstrations, reproductions' means."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5.5))
    for j, x in enumerate(results["demo_x"]):
        ax.plot(
            x[:, 0],
            x[:, 1],
            color="tab:blue",
            lw=0.8,
            alpha=0.6,
            label="demonstrations" if j == 0 else None,
        )
    cols = iter(
        ["goldenrod", "tab:red", "tab:purple", "tab:orange", "tab:brown", "0.45", "tab:green"]
    )
    for name, c in results["cases"].items():
        if "mean" in c and c.get("ablation", "learned") == "learned":
            ax.plot(c["mean"][:, 0], c["mean"][:, 1], lw=2, color=next(cols), label=name)
    v = results["vias"]
    ax.plot(v[:, 0], v[:, 1], "rs", mfc="none", ms=10, mew=2, label="new via-points (0.66 s)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7)
    ax.set_title("Sec. V-A: end-effector paths (7-link planar arm)")
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def plot_priority(results: dict, path: Path) -> None:
    """The end-effector task's share of the end-effector acceleration over time (``task_share``
    along the first reproduction of each case), beside the task ProMP's position sd
    (demonstrated, and conditioned on each via-point): the priority follows the spread."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases, ts = results["cases"], results["share_times"]
    stems = ["reproduction"] + [
        k for k in cases if k.startswith("condition") and cases[k]["prior_scale"] == 1.0
    ]
    stems = [k for k in stems if cases[k].get("ablation", "learned") == "learned"]
    colors = dict(zip(stems, ["goldenrod", "tab:red", "tab:purple", "tab:brown"]))
    styles = {"learned": "-", "literal": "--", "time_average": ":"}
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4))
    for stem in stems:
        for mode, ls in styles.items():
            name = stem if mode == "learned" else f"{stem}_{mode}"
            if name in cases and "task_share" in cases[name]:
                ax.plot(ts, cases[name]["task_share"], ls, color=colors[stem], label=name)
    ax.axvline(0.33, color="0.6", lw=0.8)
    ax.axvline(0.66, color="tab:red", lw=0.8)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("task share of the ee acceleration")
    ax.set_title("end-effector task vs joint prior (× 1): share tr(W)/2", fontsize=9)
    ax.legend(fontsize=6, loc="lower left", ncol=3)
    t, sd = results["times"], results["reference"]["std"]
    bx.semilogy(t, 1e3 * sd.max(axis=1), color="tab:blue", label="demonstrated (task ProMP)")
    for j, (_, csd) in enumerate(results["conditioned"]):
        bx.semilogy(
            t,
            1e3 * csd.max(axis=1),
            color=["tab:red", "tab:purple"][j % 2],
            label=f"conditioned on via-point {j}",
        )
    bx.set_xlabel("t [s]")
    bx.set_ylabel("position sd, larger axis [mm]")
    bx.set_title("the task's spread (what its priority follows)", fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def write(out: Path, results: dict, config: dict) -> dict:
    out = Path(out)
    cases = {}
    for name, r in results["cases"].items():
        c = {k: r[k] for k in _SCALARS if k in r}
        if "mean_error" in r:
            c["mean_error_per_time"] = r["mean_error"][::STRIDE]
            c["std_ratio_per_time"] = r["std_ratio"][::STRIDE]
            c["mean_path"] = r["mean"][::STRIDE]
        if "joint_gamma_median" in r:
            c["joint_gamma_median"] = r["joint_gamma_median"]
        if "task_share" in r:
            c["task_share"] = r["task_share"]
        cases[name] = c
    table = markdown(results, str(config["solver"]["name"]))
    summary = {
        "config": config,
        "times": results["times"][::STRIDE],
        "demonstrated_mean": results["reference"]["mean"][::STRIDE],
        "demonstrated_std": results["reference"]["std"][::STRIDE],
        "via_points": results["vias"],
        "share_times": results["share_times"],
        "cases": cases,
        "paper": PAPER,
        "markdown": table,
        "wall_time_s": results["wall_time_s"],
    }
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    with atomic_open(out / "v_a.md", "w") as f:
        f.write("# Sec. V-A on the 7-link planar arm\n\n" + table)
    plot(results, out / "fig3.png")
    plot_plane(results, out / "paths.png")
    plot_priority(results, out / "priority.png")
    return summary
