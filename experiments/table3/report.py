"""Table III from the saved reproductions: the table, the figure, ``summary.json``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from experiments.table3 import scene
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.table3.summary"
SUMMARY_VERSION = 2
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


def variant(records: list[dict]) -> dict:
    """What distinguishes a run: method, priority, sampled, mismatch, seed, λ (damped)."""
    r = records[0]
    out = {
        "method": r["method"],
        "robust": bool(r.get("robust", False)),
        "priority": r.get("priority", "learned"),
        "sampled": bool(r.get("stochastic", False)),
        "mismatch": bool(r.get("mismatch", False)),
        "seed": int(r.get("seed", 0)),
    }
    if r["method"] == "damped":
        out["lam"] = float(r["options"]["lam"])
    return out


def tune_lambda(runs: dict[tuple[str, str], list[dict]]) -> tuple[dict, list[dict]]:
    """Per (primitive, mismatch), the λ of ``damped`` with the smallest mean final error over
    the damped runs in ``runs`` (the caller passes the tuning runs only: reproductions other
    than the scored ones), and that sweep."""
    sweep = []
    for (prim, _), recs in runs.items():
        v = variant(recs)
        if v["method"] != "damped":
            continue
        sweep.append({"primitive": prim, **v, **stats(recs)})
    best = {}
    for prim in scene.PRIMITIVES:
        for mm in (False, True):
            cands = [
                s
                for s in sweep
                if s["primitive"] == prim
                and s["mismatch"] == mm
                and not math.isnan(s["final_error_cm_mean"])
            ]
            if cands:
                best[(prim, mm)] = min(cands, key=lambda s: s["final_error_cm_mean"])["lam"]
    return best, sorted(sweep, key=lambda s: (s["primitive"], s["mismatch"], s["lam"]))


def summarise(runs: dict[tuple[str, str], list[dict]], tune_seed: int | None) -> dict:
    """Rows of the tables: one per scored run (seed other than ``tune_seed``), with its
    variant and statistics; the runs of ``tune_seed`` make the λ sweep (``lambda_sweep``)
    and choose the λ of the scored damped rows (``lambda_chosen``, per primitive and plant)."""
    tuning = {k: r for k, r in runs.items() if variant(r)["seed"] == tune_seed}
    lam, sweep = tune_lambda(tuning)
    rows = []
    scored = {
        (prim, tuple(sorted(variant(r).items()))): r
        for (prim, _), r in runs.items()
        if variant(r)["seed"] != tune_seed
    }
    for (prim, key), recs in scored.items():
        v = dict(key)
        row = {"primitive": prim, **v, **stats(recs)}
        det = scored.get((prim, tuple(sorted({**v, "sampled": False}.items()))))
        if v["sampled"] and det is not None:
            row["sampled_path_deviation_mm"] = path_deviation_mm(recs, det)
        rows.append(row)
    order = {m: i for i, m in enumerate(METHODS)}
    rows.sort(
        key=lambda r: (
            r["primitive"],
            r["mismatch"],
            order.get(r["method"], 99),
            not r["robust"],
            r["sampled"],
            r["priority"],
            r.get("lam", 0.0),
        )
    )
    chosen = [{"primitive": p, "mismatch": mm, "lam": v} for (p, mm), v in sorted(lam.items())]
    return {"rows": rows, "lambda_sweep": sweep, "lambda_chosen": chosen}


def path_deviation_mm(sampled: list[dict], det: list[dict]) -> float:
    """The largest distance [mm] between a sampled reproduction's end-effector path and the
    deterministic one of the same object, over time and reproductions (nan if none pairs)."""
    devs = []
    for a, b in zip(sampled, det):
        if "path" in a and "path" in b and np.shape(a["path"]) == np.shape(b["path"]):
            d = np.linalg.norm(np.subtract(a["path"], b["path"]), axis=1)
            devs.append(1000.0 * float(d.max()))
    return max(devs) if devs else math.nan


def find(summary: dict, prim: str, method: str, **want) -> dict | None:
    """The scored row of ``prim`` and ``method`` with ``want`` (defaults: learned priority,
    deterministic, nominal plant, robust tracking for the ProMP methods; damped: the λ chosen
    on the tuning reproductions)."""
    promp = method in ("before", "bayesian", "qp")
    want = {"priority": "learned", "sampled": False, "mismatch": False, "robust": promp, **want}
    if method == "damped" and "lam" not in want:
        lam = {c["mismatch"]: c["lam"] for c in summary["lambda_chosen"] if c["primitive"] == prim}
        if want["mismatch"] not in lam:
            return None
        want["lam"] = lam[want["mismatch"]]
    for r in summary["rows"]:
        if r["primitive"] == prim and r["method"] == method:
            if all(r.get(k) == v for k, v in want.items()):
                return r
    return None


def _fmt(mean: float, std: float) -> str:
    if math.isnan(mean):
        return "—"
    return f"{mean:.2f} ± {std:.2f}" if not math.isnan(std) else f"{mean:.2f}"


def _cell(r: dict | None) -> str:
    """``avoidance rate · error mean ± std [cm]`` of a row."""
    if r is None:
        return "—"
    fails = f" ({r['n_failed']} failed)" if r["n_failed"] else ""
    return (
        f"{r['avoidance_rate']:.1f} · "
        f"{_fmt(r['final_error_cm_mean'], r['final_error_cm_std'])}{fails}"
    )


#: Rows of the main table: label, method, selection, key of the paper's number.
MAIN_ROWS = (
    ("Before adaptation", "before", {}, "before"),
    ("After adaptation: bayesian", "bayesian", {}, "after"),
    ("After adaptation: bayesian, sampled", "bayesian", {"sampled": True}, "after"),
    ("After adaptation: qp", "qp", {}, "after"),
    ("After adaptation: qp, sampled", "qp", {"sampled": True}, "after"),
    ("Std. approach: damped (λI, λ tuned on other reproductions)", "damped", {}, "std"),
    ("Std. approach: nullspace (strict)", "nullspace", {}, None),
    ("bayesian without robust tracking", "bayesian", {"robust": False}, None),
)

#: Rows of the priority-ablation table.
ABLATION_LABELS = {
    "learned": "learned, time-varying (default)",
    "time_average": "time average (fixed in time)",
    "equal": "equal",
    "literal": "literal Σ_u/dt",
}


def markdown(summary: dict) -> str:
    """Table III laid out as in the paper, ours beside the paper's numbers (in brackets), then
    the priority ablation, the model mismatch and the λ sweep."""
    prims = scene.PRIMITIVES
    head = "| | " + " | ".join(p.capitalize() for p in prims) + " |\n|---|" + "---|" * len(prims)
    lines = ["**Obstacle avoidance rate** — ours (paper)", "", head]
    for label, m, sel, key in MAIN_ROWS:
        cells = []
        for p in prims:
            r = find(summary, p, m, **sel)
            ours = "—" if r is None else f"{r['avoidance_rate']:.1f}"
            paper = f" ({PAPER[p][key]:.1f})" if key else ""
            cells.append(ours + paper)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "**Final end-effector error [cm]**, mean ± std — ours (paper)", "", head]
    for label, m, sel, key in MAIN_ROWS:
        cells = []
        for p in prims:
            r = find(summary, p, m, **sel)
            ours = "—" if r is None else _fmt(r["final_error_cm_mean"], r["final_error_cm_std"])
            pk = {"after": "err_after", "std": "err_std"}.get(key)
            paper = f" ({PAPER[p][pk][0]:.2f} ± {PAPER[p][pk][1]:.2f})" if pk else ""
            if m == "damped" and r is not None:
                ours += f" [λ = {r['lam']:g}]"
            cells.append(ours + paper)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    scored = summary["rows"]
    n = {r["n_reproductions"] for r in scored}
    failed = sum(r["n_failed"] for r in scored)
    devs = [r["sampled_path_deviation_mm"] for r in scored if "sampled_path_deviation_mm" in r]
    devs = [d for d in devs if not math.isnan(d)]
    sampled = (
        f" Sampled: the commands drawn from the ProMP controllers' Gaussians (seeded per "
        f"reproduction); their paths stay within {max(devs):.2f} mm of the deterministic "
        "ones (largest distance over time, reproductions, rows)."
        if devs
        else ""
    )
    lines += [
        "",
        f"{'/'.join(map(str, sorted(n)))} reproductions per cell; "
        f"{failed} failed solves or simulations in all. Prior: `DefaultPrior` "
        "N(−k_d q̇, σ² I) (a damping prior, not a learned joint-space ProMP). The paper "
        'reports no strict-hierarchy row; its "Std. approaches" row is Σ_q = I, Σ_ẍ = λI '
        f"(our `damped`).{sampled}",
    ]
    cell_head = "avoidance rate · final error [cm] (mean ± std)"
    for title, mm, robust, methods in (
        ("**Priority ablation** (nominal plant)", False, True, ("bayesian", "qp")),
        ("**Priority ablation, model mismatch**", True, True, ("bayesian",)),
        (
            "**Priority ablation without robust tracking** (nominal plant)",
            False,
            False,
            ("bayesian",),
        ),
    ):
        lines += ["", f"{title} — {cell_head}", "", head]
        for m in methods:
            for a, label in ABLATION_LABELS.items():
                cells = [
                    _cell(find(summary, p, m, priority=a, mismatch=mm, robust=robust))
                    for p in prims
                ]
                lines.append(f"| {m}: {label} | " + " | ".join(cells) + " |")
    lines += ["", f"**Model mismatch** (plant ≠ controller's model) — {cell_head}", "", head]
    for label, m, sel, _ in MAIN_ROWS:
        cells = []
        for p in prims:
            r = find(summary, p, m, mismatch=True, **sel)
            lam = f" [λ = {r['lam']:g}]" if r is not None and m == "damped" else ""
            cells.append(_cell(r) + lam)
        if any(c != "—" for c in cells):  # rows not run on the mismatched plant: left out
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    sweep = summary["lambda_sweep"]
    if sweep:
        lams = sorted({s["lam"] for s in sweep})
        lines += [
            "",
            "**λ sweep of damped on the tuning reproductions** (other objects than the scored "
            f"ones) — {cell_head}",
            "",
            "| primitive, plant | " + " | ".join(f"λ = {v:g}" for v in lams) + " |",
            "|---|" + "---|" * len(lams),
        ]
        for p in prims:
            for mm in (False, True):
                by = {s["lam"]: s for s in sweep if s["primitive"] == p and s["mismatch"] == mm}
                if by:
                    cells = [_cell(by.get(v)) for v in lams]
                    plant = "mismatch" if mm else "nominal"
                    lines.append(f"| {p}, {plant} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(runs: dict[tuple[str, str], list[dict]], summary: dict, path: Path) -> None:
    """End-effector paths with and without adaptation, the wall, the targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    colors = {
        "before": "tab:red",
        "bayesian": "tab:blue",
        "damped": "tab:orange",
        "nullspace": "tab:purple",
    }
    fig, axes = plt.subplots(2, len(scene.PRIMITIVES), figsize=(15, 8.5), squeeze=False)
    for col, prim in enumerate(scene.PRIMITIVES):
        side, top = axes[0, col], axes[1, col]
        for method, color in colors.items():
            row = find(summary, prim, method)
            if row is None:
                continue
            recs = next(
                (
                    r
                    for (p, _), r in runs.items()
                    if p == prim and {**variant(r), "primitive": p}.items() <= row.items()
                ),
                [],
            )
            for j, r in enumerate(recs):
                if "path" not in r:
                    continue
                x = np.asarray(r["path"])
                kw = dict(color=color, lw=0.9, alpha=0.7, label=method if j == 0 else None)
                side.plot(x[:, 0], x[:, 2], **kw)
                top.plot(x[:, 0], x[:, 1], **kw)
        tgts = np.array(
            [
                r["target"]
                for r in next(
                    (
                        rs
                        for (p, _), rs in runs.items()
                        if p == prim and rs[0]["method"] == "bayesian"
                    ),
                    [],
                )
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
        "primitive combined by each solver (nominal plant, deterministic, learned priorities)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def write(out: Path, runs, config: dict) -> dict:
    """Tune λ on the runs of ``config["tune_seed"]``, summarise the others, write
    ``summary.json``, ``table3.md`` and ``paths.png``."""
    summary = summarise(runs, config.get("tune_seed"))
    summary.update({"paper": PAPER, "config": config})
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    table = markdown(summary)
    with atomic_open(out / "table3.md", "w") as f:
        f.write("# Table III (paper Sec. V-E) on the simulated Panda\n\n" + table)
    plot(runs, summary, out / "paths.png")
    summary["markdown"] = table
    return summary
