"""Table III from the saved reproductions: the table, the figure, ``summary.json``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from experiments.table3 import scene
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.table3.summary"
SUMMARY_VERSION = 1
METHODS = ("before", "bayesian", "qp", "damped", "nullspace")

#: The paper's Table III (Sec. V-E), per primitive: avoidance rate before adaptation, after
#: adaptation, with the standard (λI) approaches; final end-effector error [cm] (mean, std)
#: after adaptation and with the standard approaches.
PAPER = {
    "bottle": {
        "before": 0.0,
        "after": 0.9,
        "std": 1.0,
        "err_after": (0.48, 0.23),
        "err_std": (12.83, 4.57),
    },
    "peg": {
        "before": 0.1,
        "after": 1.0,
        "std": 1.0,
        "err_after": (0.67, 0.23),
        "err_std": (3.21, 1.45),
    },
    "button": {
        "before": 0.3,
        "after": 1.0,
        "std": 1.0,
        "err_after": (0.45, 0.51),
        "err_std": (2.12, 1.53),
    },
}


def stats(records: list[dict]) -> dict:
    """Avoidance rate and final-error statistics of one run's reproductions.

    A reproduction whose solver or simulation failed counts as not avoiding and is left out
    of the error statistics (``n_failed`` says how many)."""
    avoided = [r["contact"] is False for r in records]
    errors = np.array(
        [r["final_error_cm"] for r in records if r["contact"] is not None], dtype=float
    )
    return {
        "n_reproductions": len(records),
        "n_failed": sum(r["contact"] is None for r in records),
        "avoidance_rate": float(np.mean(avoided)) if records else math.nan,
        "final_error_cm_mean": float(np.mean(errors)) if errors.size else math.nan,
        "final_error_cm_std": float(np.std(errors, ddof=1)) if errors.size > 1 else math.nan,
        "saturated_ticks": sum(int(r.get("saturated_ticks") or 0) for r in records),
    }


def summarise(runs: dict[tuple[str, str], list[dict]], lambdas: dict[str, float]) -> dict:
    """Rows of the table. ``runs`` maps (primitive, run key) to records; ``damped`` takes, per
    primitive, the λ in ``lambdas`` (chosen by :func:`tune_lambda`)."""
    rows = []
    for prim in scene.PRIMITIVES:
        for method in METHODS:
            recs = None
            for (p, key), r in runs.items():
                if p != prim or key.split("__")[0] != method:
                    continue
                if method == "damped" and f"lam={lambdas[prim]}" not in key.split("__"):
                    continue
                recs = r
            if recs is None:
                continue
            row = {"primitive": prim, "method": method, **stats(recs)}
            if method == "damped":
                row["lam"] = lambdas[prim]
            rows.append(row)
    return {"rows": rows}


def tune_lambda(runs: dict[tuple[str, str], list[dict]]) -> tuple[dict[str, float], list[dict]]:
    """Per primitive, the λ of ``damped`` with the smallest mean final error (the paper's
    tuning), and the whole sweep."""
    sweep = []
    for (prim, key), recs in runs.items():
        parts = key.split("__")
        if parts[0] != "damped":
            continue
        lam = float(next(p for p in parts if p.startswith("lam="))[4:])
        sweep.append({"primitive": prim, "lam": lam, **stats(recs)})
    best = {}
    for prim in scene.PRIMITIVES:
        cands = [
            s for s in sweep if s["primitive"] == prim and not math.isnan(s["final_error_cm_mean"])
        ]
        if cands:
            best[prim] = min(cands, key=lambda s: s["final_error_cm_mean"])["lam"]
    return best, sorted(sweep, key=lambda s: (s["primitive"], s["lam"]))


def _fmt(mean: float, std: float) -> str:
    if math.isnan(mean):
        return "—"
    return f"{mean:.2f} ± {std:.2f}" if not math.isnan(std) else f"{mean:.2f}"


def markdown(summary: dict) -> str:
    """Table III laid out as in the paper, ours beside the paper's numbers (in brackets)."""
    rows = {(r["primitive"], r["method"]): r for r in summary["rows"]}
    prims = scene.PRIMITIVES
    head = "| | " + " | ".join(p.capitalize() for p in prims) + " |\n|---|" + "---|" * len(prims)
    lines = ["**Obstacle avoidance rate** — ours (paper)", "", head]
    labels = {
        "before": ("Before adaptation", "before"),
        "bayesian": ("After adaptation: bayesian", "after"),
        "qp": ("After adaptation: qp", "after"),
        "damped": ("Std. approach: damped (λI, λ tuned)", "std"),
        "nullspace": ("Std. approach: nullspace (strict)", None),
    }
    for m in METHODS:
        label, key = labels[m]
        cells = []
        for p in prims:
            r = rows.get((p, m))
            ours = "—" if r is None else f"{r['avoidance_rate']:.1f}"
            paper = f" ({PAPER[p][key]:.1f})" if key else ""
            cells.append(ours + paper)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "**Final end-effector error [cm]**, mean ± std — ours (paper)", "", head]
    for m in METHODS:
        label, key = labels[m]
        cells = []
        for p in prims:
            r = rows.get((p, m))
            ours = "—" if r is None else _fmt(r["final_error_cm_mean"], r["final_error_cm_std"])
            pk = {"after": "err_after", "std": "err_std"}.get(key)
            paper = f" ({PAPER[p][pk][0]:.2f} ± {PAPER[p][pk][1]:.2f})" if pk else ""
            if m == "damped" and r is not None:
                ours += f" [λ = {r['lam']:g}]"
            cells.append(ours + paper)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    n = {r["n_reproductions"] for r in summary["rows"]}
    failed = sum(r["n_failed"] for r in summary["rows"])
    lines += [
        "",
        f"{'/'.join(map(str, sorted(n)))} reproductions per cell; "
        f"{failed} failed solves or simulations in all. The paper reports no "
        'strict-hierarchy row; its "Std. approaches" row is Σ_q = I, Σ_ẍ = λI '
        "(our `damped`).",
    ]
    return "\n".join(lines) + "\n"


def plot(runs: dict[tuple[str, str], list[dict]], summary: dict, path: Path) -> None:
    """End-effector paths with and without adaptation, the wall, the targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    chosen = {(r["primitive"], r["method"]): r for r in summary["rows"]}
    colors = {
        "before": "tab:red",
        "bayesian": "tab:blue",
        "damped": "tab:orange",
        "nullspace": "tab:purple",
    }
    fig, axes = plt.subplots(2, len(scene.PRIMITIVES), figsize=(15, 8.5), squeeze=False)
    for col, prim in enumerate(scene.PRIMITIVES):
        side, top = axes[0, col], axes[1, col]
        for (p, key), recs in runs.items():
            method = key.split("__")[0]
            if p != prim or method not in colors or (prim, method) not in chosen:
                continue
            if method == "damped" and f"lam={chosen[(prim, method)]['lam']}" not in key:
                continue
            for j, r in enumerate(recs):
                if "path" not in r:
                    continue
                x = np.asarray(r["path"])
                kw = dict(color=colors[method], lw=0.9, alpha=0.7, label=method if j == 0 else None)
                side.plot(x[:, 0], x[:, 2], **kw)
                top.plot(x[:, 0], x[:, 1], **kw)
        tgts = np.array(
            [
                r["target"]
                for (p, k), rs in runs.items()
                if p == prim and k.startswith("bayesian")
                for r in rs
            ]
        )
        if tgts.size:
            side.plot(tgts[:, 0], tgts[:, 2], "kx", ms=7, label="targets")
            top.plot(tgts[:, 0], tgts[:, 1], "kx", ms=7)
        (wx, wy, wz), (hx, hy, hz) = scene.WALL_POS, scene.WALL_HALF
        side.add_patch(Rectangle((wx - hx, wz - hz), 2 * hx, 2 * hz, color="0.35", alpha=0.8))
        top.add_patch(Rectangle((wx - hx, wy - hy), 2 * hx, 2 * hy, color="0.35", alpha=0.8))
        (cx, cy), a = scene.AREA_CENTER, scene.AREA_HALF
        top.add_patch(Rectangle((cx - a, cy - a), 2 * a, 2 * a, fill=False, ls="--", color="k"))
        side.axhline(0.0, color="0.5", lw=1)
        side.set_title(f"{prim}: side view (wall in grey)")
        side.set_xlabel("x [m]")
        side.set_ylabel("z [m]")
        top.set_title(f"{prim}: top view (object area dashed)")
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        for ax in (side, top):
            ax.set_aspect("equal", adjustable="datalim")
        if side.get_legend_handles_labels()[0]:
            side.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        "Table III: end-effector paths without adaptation (red) and with the avoidance "
        "primitive combined by each solver"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def write(out: Path, runs, config: dict) -> dict:
    """Tune λ, summarise, write ``summary.json``, ``table3.md`` and ``paths.png``."""
    lambdas, sweep = tune_lambda(runs)
    summary = summarise(runs, lambdas)
    summary.update(
        {"lambda_sweep": sweep, "lambda_chosen": lambdas, "paper": PAPER, "config": config}
    )
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    table = markdown(summary)
    with atomic_open(out / "table3.md", "w") as f:
        f.write("# Table III (paper Sec. V-E) on the simulated Panda\n\n" + table)
    plot(runs, summary, out / "paths.png")
    summary["markdown"] = table
    return summary
