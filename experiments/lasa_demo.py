"""LASA demonstration: ProMPs learned from human handwriting, reproduced by their controller.

For each shape of the LASA handwriting data set (7 human demonstrations, 2-D positions [mm]):
fit a ProMP, run ``n`` closed-loop rollouts of the stochastic feedback controller (math.md §3)
on the double integrator, and compare the reproduced distribution with the learned one and
with the demonstrations. Prints a table, writes ``summary.json`` and ``lasa.png`` to the
output folder.

    python -m experiments.lasa_demo                       # default shapes, 500 rollouts
    python -m experiments.lasa_demo --shapes Angle GShape --rollouts 2000 --dt 5e-4
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from wbc._io import save_json
from wbc.errors import WbcError
from wbc.promp import ProMP, ProMPController, rollout
from wbc.promp.lasa import available_shapes, load_shape

DEFAULT_SHAPES = ("Angle", "CShape", "GShape", "Sshape")
SUMMARY_KIND = "wbc.experiments.lasa_demo"
SUMMARY_VERSION = 1


def reproduce(shape: str, *, n_basis: int, dt: float, n_rollouts: int, seed: int) -> dict:
    """Fit, roll out, and compare; returns the metrics and the curves for the figure."""
    demos = load_shape(shape)
    pm = ProMP.fit(demos, n_basis=n_basis)
    ctrl = ProMPController(pm, dt)
    times, Y = rollout(ctrl, n_rollouts, np.random.default_rng(seed))
    d = pm.n_dims
    mu, cov = pm.mean(times), pm.cov(times)  # (T, 2d), (T, 2d, 2d)
    sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))[:, :d]  # (T, d) position sd [mm]
    rep_mean = Y[:, :, :d].mean(axis=0)  # (T, d)
    rep_sd = Y[:, :, :d].std(axis=0, ddof=1)
    # demonstrations resampled on the same phase grid
    z = times / pm.duration
    demo_pos = np.stack(
        [
            np.column_stack([np.interp(z, (t - t[0]) / (t[-1] - t[0]), x[:, i]) for i in range(d)])
            for t, x in demos
        ]
    )  # (7, T, d)
    inside = np.abs(demo_pos - rep_mean) <= 2.0 * rep_sd
    return {
        "shape": shape,
        "n_demos": len(demos),
        "duration_s": pm.duration,
        "mean_error_mm": float(np.max(np.linalg.norm(rep_mean - mu[:, :d], axis=1))),
        "mean_error_in_sd": float(np.max(np.abs(rep_mean - mu[:, :d]) / sd)),
        "sd_ratio_min": float(np.min(rep_sd / sd)),
        "sd_ratio_max": float(np.max(rep_sd / sd)),
        "demo_within_2sd": float(inside.mean()),
        "final_error_mm": float(np.linalg.norm(rep_mean[-1] - demo_pos[:, -1].mean(axis=0))),
        "_curves": (times, mu[:, :d], sd, rep_mean, rep_sd, demo_pos, Y[:10, :, :d]),
    }


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(results), figsize=(4 * len(results), 10), squeeze=False)
    for col, r in enumerate(results):
        times, mu, sd, rm, rsd, demos, samples = r["_curves"]
        ax = axes[0, col]
        for x in demos:
            ax.plot(x[:, 0], x[:, 1], color="0.6", lw=1)
        for x in samples:
            ax.plot(x[:, 0], x[:, 1], color="tab:blue", lw=0.5, alpha=0.5)
        ax.plot(mu[:, 0], mu[:, 1], "k--", lw=1.5, label="ProMP mean")
        ax.plot(rm[:, 0], rm[:, 1], color="tab:red", lw=1.5, label="reproduced mean")
        ax.set_title(r["shape"])
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_aspect("equal", adjustable="datalim")
        for i, name in enumerate(("x", "y")):
            ax = axes[1 + i, col]
            ax.fill_between(
                times,
                mu[:, i] - 2 * sd[:, i],
                mu[:, i] + 2 * sd[:, i],
                color="0.8",
                label="learned ±2σ",
            )
            for x in demos:
                ax.plot(times, x[:, i], color="0.45", lw=0.8)
            ax.plot(times, rm[:, i], color="tab:red", lw=1.5, label="reproduced mean")
            ax.plot(times, rm[:, i] - 2 * rsd[:, i], color="tab:red", lw=0.8, ls=":")
            ax.plot(
                times,
                rm[:, i] + 2 * rsd[:, i],
                color="tab:red",
                lw=0.8,
                ls=":",
                label="reproduced ±2σ",
            )
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{name} [mm]")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 0].legend(loc="best", fontsize=8)
    fig.suptitle("LASA: demonstrations (grey), learned ProMP and its controller's reproduction")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--shapes",
        nargs="+",
        default=list(DEFAULT_SHAPES),
        help=f"LASA shapes (any of: {', '.join(available_shapes())})",
    )
    ap.add_argument("--rollouts", type=int, default=500, help="closed-loop rollouts per shape")
    ap.add_argument("--dt", type=float, default=1e-3, help="control step [s]")
    ap.add_argument("--n-basis", type=int, default=20, help="basis functions per dimension")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results/lasa"), help="output folder")
    args = ap.parse_args(argv)
    try:
        results = []
        for i, shape in enumerate(args.shapes):
            t0 = time.perf_counter()
            print(
                f"[{i + 1}/{len(args.shapes)}] {shape}: fitting and {args.rollouts} rollouts "
                f"at dt = {args.dt:g} s ...",
                end="",
                flush=True,
            )
            results.append(
                reproduce(
                    shape,
                    n_basis=args.n_basis,
                    dt=args.dt,
                    n_rollouts=args.rollouts,
                    seed=args.seed + i,
                )
            )
            print(f" {time.perf_counter() - t0:.1f} s", flush=True)
    except WbcError as exc:
        print(f"\nerror: {exc}", file=sys.stderr)
        return 2
    cols = (
        "shape",
        "mean_error_mm",
        "mean_error_in_sd",
        "sd_ratio_min",
        "sd_ratio_max",
        "demo_within_2sd",
    )
    print("\n| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
    for r in results:
        print(
            "| " + " | ".join(r[c] if isinstance(r[c], str) else f"{r[c]:.3f}" for c in cols) + " |"
        )
    fig = args.out / "lasa.png"
    plot(results, fig)
    summary = save_json(
        args.out / "summary.json",
        {
            "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
            "rows": [{k: v for k, v in r.items() if not k.startswith("_")} for r in results],
        },
        kind=SUMMARY_KIND,
        version=SUMMARY_VERSION,
    )
    print(
        f"\nmean_error_in_sd: largest distance of the reproduced mean from the ProMP mean, in "
        f"ProMP standard deviations;\nsd_ratio: reproduced / learned standard deviation "
        f"(1 = exact);\ndemo_within_2sd: share of demonstration samples inside the "
        f"reproduced ±2σ band.\nwrote {fig} and {summary}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
