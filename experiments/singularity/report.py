"""Table I experiment: ``summary.json``, ``singularity.md`` and ``singularity.png``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from experiments._plots import pyplot, save_figure
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.singularity.summary"
SUMMARY_VERSION = 2  # 2: rows carry "case"; pseudo_inverse_norms keyed by case
KEYS = (
    "peak_qdd",
    "peak_tau",
    "peak_qdd_per_joint",
    "peak_tau_per_joint",
    "qdd_rms",
    "tau_rms",
    "ee_error_rms",
    "ee_error_at_peak",
    "task2_error_rms",
    "task2_unit",
    "min_sigma_J",
    "radius_max",
    "failure",
    "solver",
    "weighting",
    "options",
)
#: the pairs compared in the weighting table: (Σ_q = I, Σ_q = M⁻¹)
WEIGHTING_PAIRS = (("nullspace_I", "nullspace_Minv"), ("bayesian_I", "bayesian_Minv"))

#: Paper Sec. IV / Table I (qualitative): the strict approaches use the un-regularised
#: generalised inverse J⁺ = Jᵀ(JJᵀ)⁻¹ (Σ_q = I) or M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹ (Σ_q = M⁻¹); that is
#: numerically unstable at singular configurations; the Bayesian inverse
#: Σ_q Jᵀ(Σ_ẍ + J Σ_q Jᵀ)⁻¹ is regularised by the task covariance (λI = a fixed covariance).
PAPER = (
    "Table I: J+ = J^T (J J^T)^-1 (Sigma_q = I), M^-1 J^T (J M^-1 J^T)^-1 (Sigma_q = M^-1), "
    "Bayesian Sigma_q J^T (Sigma_x + J Sigma_q J^T)^-1. Sec. IV: not regularising the inverse "
    "makes it numerically unstable at singular configurations; lambda I regularisation is a "
    "fixed task covariance."
)


def _f(x, scale=1.0, fmt=".1f"):
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{scale * x:{fmt}}"


def markdown(runs: dict) -> str:
    """The results table: one row per (case, reach, method)."""
    lines = [
        "| case | reach [m] | method | peak \\|q̈\\| [rad/s²] | peak \\|τ\\| [N m] | rms τ [N m] "
        "| ee error rms [mm] | ee error at 1 s [mm] | task-2 error rms | min σ(J) | failed |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (case, reach, name), r in runs.items():
        fail = r["failure"].split(":")[0] if r["failure"] else ""
        t2 = _f(r.get("task2_error_rms"), 1, ".3f")
        if "task2_unit" in r:
            t2 += f" {r['task2_unit']}"
        lines.append(
            f"| {case} | {reach:.2f} | {name} | {_f(r.get('peak_qdd'))} | "
            f"{_f(r.get('peak_tau'))} | {_f(r.get('tau_rms'))} | "
            f"{_f(r.get('ee_error_rms'), 1e3)} | {_f(r.get('ee_error_at_peak'), 1e3)} | "
            f"{t2} | {_f(r.get('min_sigma_J'), 1, '.4f')} | {fail or 'no'} |"
        )
    n_fail = sum(bool(r["failure"]) for r in runs.values())
    lines += ["", f"{n_fail} of {len(runs)} runs failed (caught, counted)."]
    return "\n".join(lines) + "\n"


def weighting_table(runs: dict) -> str:
    """Σ_q = I against M⁻¹: per joint peak |q̈| and |τ| of each pair that both finished."""
    lines = []
    for case, reach, name in runs:
        for a, b in WEIGHTING_PAIRS:
            if name != a or (case, reach, b) not in runs:
                continue
            ra, rb = runs[(case, reach, a)], runs[(case, reach, b)]
            if ra["failure"] or rb["failure"]:
                continue
            if not lines:
                lines = [
                    "| case | reach [m] | method | peak \\|q̈_j\\| per joint [rad/s²] | "
                    "peak \\|τ_j\\| per joint [N m] |",
                    "|---|---|---|---|---|",
                ]
            for n, r in ((a, ra), (b, rb)):
                qdd = ", ".join(f"{v:.1f}" for v in r["peak_qdd_per_joint"])
                tau = ", ".join(f"{v:.0f}" for v in r["peak_tau_per_joint"])
                lines.append(f"| {case} | {reach:.2f} | {n} | {qdd} | {tau} |")
    return ("\n".join(lines) + "\n") if lines else ""


def plot(runs: dict, norms: dict, path: Path) -> None:
    """One row per case: Table I's inverses for its robot, then ‖q̈‖(t) per reach."""
    plt = pyplot()

    cases = list(dict.fromkeys(k[0] for k in runs))
    ncol = 1 + max(len({k[1] for k in runs if k[0] == c}) for c in cases)
    fig, axes = plt.subplots(len(cases), ncol, figsize=(4.6 * ncol, 4 * len(cases)), squeeze=False)
    for row, case in zip(axes, cases):
        ax, nm = row[0], norms[case]
        for key in ("J+", "M-1 weighted", "Bayesian"):
            ax.loglog(nm["sigma_min"], nm[key], label=key)
        ax.set_xlabel("smallest singular value of J")
        ax.set_ylabel("‖generalised inverse‖₂")
        ax.set_title(f"{case}: Table I inverses (Bayesian: Σ_ẍ = {nm['lam']:g} I)", fontsize=9)
        ax.legend(fontsize=8)
        reaches = sorted({k[1] for k in runs if k[0] == case})
        for ax in row[1 + len(reaches) :]:
            ax.axis("off")
        for ax, reach in zip(row[1:], reaches):
            for (c_, r_, name), r in runs.items():
                if (c_, r_) != (case, reach):
                    continue
                if "qdd_norm" in r:
                    ax.semilogy(r["times"], r["qdd_norm"], lw=1, label=name)
                else:
                    ax.plot([], [], label=f"{name} (failed)")
            ax.set_title(f"{case}: target {reach:.2f} m from the base", fontsize=9)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("‖q̈‖ [rad/s²]")
            ax.legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, path)


def write(out: Path, runs: dict, norms: dict, config: dict) -> dict:
    """``norms``: case → :func:`~experiments.singularity.run.pseudo_inverse_norms` (+ ``lam``)."""
    out = Path(out)
    table = markdown(runs)
    wtable = weighting_table(runs)
    rows = [
        {"case": k[0], "reach": k[1], "method": k[2], **{x: r[x] for x in KEYS if x in r}}
        for k, r in runs.items()
    ]
    summary = {
        "config": config,
        "rows": rows,
        "pseudo_inverse_norms": {
            c: {k: np.asarray(v) for k, v in nm.items()} for c, nm in norms.items()
        },
        "paper": PAPER,
        "markdown": table,
        "weighting_markdown": wtable,
    }
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    with atomic_open(out / "singularity.md", "w") as f:
        f.write("# Table I / Sec. IV: prioritisation near singularities (planar arms)\n\n" + table)
        if wtable:
            f.write("\n## Σ_q = I against Σ_q = M⁻¹, per joint\n\n" + wtable)
    plot(runs, norms, out / "singularity.png")
    return summary
