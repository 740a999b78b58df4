"""Table I experiment: ``summary.json``, ``singularity.md`` and ``singularity.png``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.singularity.summary"
SUMMARY_VERSION = 1
KEYS = (
    "peak_qdd",
    "peak_tau",
    "ee_error_rms",
    "ee_error_at_peak",
    "posture_error_rms",
    "min_sigma_J",
    "radius_max",
    "failure",
    "solver",
    "weighting",
    "options",
)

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
    lines = [
        "| reach [m] | method | peak \\|q̈\\| [rad/s²] | peak \\|τ\\| [N m] | ee error rms "
        "[mm] | ee error at 1 s [mm] | posture error rms [rad] | min σ(J) | failed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (reach, name), r in runs.items():
        fail = r["failure"].split(":")[0] if r["failure"] else ""
        lines.append(
            f"| {reach:.2f} | {name} | {_f(r.get('peak_qdd'))} | {_f(r.get('peak_tau'))} | "
            f"{_f(r.get('ee_error_rms'), 1e3)} | {_f(r.get('ee_error_at_peak'), 1e3)} | "
            f"{_f(r.get('posture_error_rms'), 1, '.3f')} | {_f(r.get('min_sigma_J'), 1, '.4f')} "
            f"| {fail or 'no'} |"
        )
    n_fail = sum(bool(r["failure"]) for r in runs.values())
    lines += ["", f"{n_fail} of {len(runs)} runs failed (caught, counted)."]
    return "\n".join(lines) + "\n"


def plot(runs: dict, norms: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reaches = sorted({k[0] for k in runs})
    fig, axes = plt.subplots(1, len(reaches) + 1, figsize=(4.6 * (len(reaches) + 1), 4))
    ax = axes[0]
    for key in ("J+", "M-1 weighted", "Bayesian"):
        ax.loglog(norms["sigma_min"], norms[key], label=key)
    ax.set_xlabel("smallest singular value of J")
    ax.set_ylabel("‖generalised inverse‖₂")
    ax.set_title(f"Table I inverses (Bayesian: Σ_q = I, Σ_ẍ = {norms['lam']:g} I)", fontsize=9)
    ax.legend(fontsize=8)
    for ax, reach in zip(axes[1:], reaches):
        for (r_, name), r in runs.items():
            if r_ != reach:
                continue
            if "qdd_norm" in r:
                ax.semilogy(r["times"], r["qdd_norm"], lw=1, label=name)
            else:
                ax.plot([], [], label=f"{name} (failed)")
        ax.set_title(f"target {reach:.2f} m from the base (arm 3 m)", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("‖q̈‖ [rad/s²]")
        ax.legend(fontsize=6)
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def write(out: Path, runs: dict, norms: dict, config: dict) -> dict:
    out = Path(out)
    table = markdown(runs)
    rows = [
        {"reach": k[0], "method": k[1], **{x: r[x] for x in KEYS if x in r}}
        for k, r in runs.items()
    ]
    summary = {
        "config": config,
        "rows": rows,
        "pseudo_inverse_norms": {k: np.asarray(v) for k, v in norms.items()},
        "paper": PAPER,
        "markdown": table,
    }
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    with atomic_open(out / "singularity.md", "w") as f:
        f.write("# Table I / Sec. IV: prioritisation near singularities (3-link arm)\n\n" + table)
    plot(runs, norms, out / "singularity.png")
    return summary
