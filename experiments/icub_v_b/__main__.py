"""iCub Sec. V-B for every solver: ``python -m experiments.icub_v_b [--solvers ...] [overrides]``.

Runs :func:`experiments.icub_v_b.run.run` for each solver (default: bayesian, qp, damped,
nullspace; an override ``solver=<name>`` runs that one only), then writes
``<out>/summary.json`` (versioned, with the configurations), ``<out>/icub_v_b.md`` (the
table) and ``<out>/distance.png`` (each hand's distance to its target over time, per solver,
with the importance schedule); with ``--frames`` (or ``render=true``) also
``<out>/frames.png``, MuJoCo renderings of the first run at a few times (``MUJOCO_GL=egl``).
Extra arguments are Hydra overrides of ``experiments/conf/icub_v_b.yaml``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from experiments._common import compose_config
from experiments.icub_v_b import run
from wbc._io import atomic_open, save_json
from wbc.errors import WbcError

SOLVERS = ("bayesian", "qp", "damped", "nullspace")
SUMMARY_KIND = "wbc.experiments.icub_v_b.summary"
SUMMARY_VERSION = 1


def compose_cfg(overrides: list[str]):
    return compose_config("icub_v_b", overrides)


def markdown(records: dict[str, dict]) -> str:
    lines = [
        "| solver | left hand at t₁: error [cm] | right hand at t₁ [cm] | right hand at t₂: "
        "error [cm] | left hand at t₂ [cm] | peak \\|τ\\|/τ_max (joint) | torso Δq max [°] "
        "| head Δx max [cm] | solve [µs] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s, r in records.items():
        if r["failure"]:
            lines.append(f"| {s} | failed: {r['failure']} | | | | | | | |")
            continue
        e, o = r["error_at_time"], r["other_at_time"]
        cells = [
            f"{100 * e['left']:.2f}",
            f"{100 * o['left']:.1f}",
            f"{100 * e['right']:.2f}",
            f"{100 * o['right']:.1f}",
            f"{r['peak_torque_ratio']:.2f} ({r['peak_torque_joint']})",
            f"{max(r['torso_max_dq_deg'].values()):.1f}",
            f"{100 * r['head_max_displacement']:.1f}",
            f"{r['mean_solve_time_us']:.0f}",
        ]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _save(fig, path: Path) -> None:
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)


def plot_distance(records: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = {s: r for s, r in records.items() if not r["failure"]}
    if not ok:
        return
    fig, axes = plt.subplots(1, len(ok), figsize=(4.2 * len(ok), 3.8), squeeze=False)
    colors = {"left": "tab:blue", "right": "tab:red"}
    for ax, (s, r) in zip(axes[0], ok.items()):
        twin = ax.twinx()
        for h in run.HANDS:
            ax.plot(r["times"], 100 * np.asarray(r["distance"][h]), color=colors[h], label=h)
            twin.semilogy(r["times"], r["cov"][h], color=colors[h], ls=":", lw=1)
            ax.axvline(r["target_times"][h], color=colors[h], ls="--", lw=0.8)
        ax.set_title(s)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("hand to its target [cm]")
        twin.set_ylabel("attractor covariance [m²/s⁴] (dotted)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        "iCub, hip fixed: hand-to-target distance (solid), importance schedule (dotted), "
        "target times (dashed)",
        fontsize=10,
    )
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def render_frames(record: dict, path: Path, times=(0.0, 1.0, 2.0, 2.9)) -> None:
    """MuJoCo renderings of the run's joint path at ``times`` [s] (camera ``front``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wbc.robots import get_robot

    robot = get_robot(run.ROBOT)
    plant = robot.plant()
    q = np.asarray(record["q"])
    t = np.asarray(record["times"])
    fig, axes = plt.subplots(1, len(times), figsize=(4 * len(times), 3.3))
    for ax, tt in zip(axes, times):
        k = int(np.argmin(np.abs(t - tt)))
        plant.reset(q[k], np.zeros(q.shape[1]))
        ax.imshow(plant.render("front", 480, 360))
        ax.set_title(f"t = {t[k]:.2f} s", fontsize=9)
        ax.axis("off")
    fig.suptitle(f"iCub Sec. V-B ({record['solver']})", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    ap.add_argument("--out", default=None, help="output folder (default: the config's out)")
    ap.add_argument("--frames", action="store_true", help="also render MuJoCo frames")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of conf/icub_v_b.yaml")
    args = ap.parse_args(argv)
    overrides = list(args.overrides)
    solvers = args.solvers
    picked = [o for o in overrides if o.startswith("solver=")]
    if picked:
        solvers = [picked[-1].split("=", 1)[1]]
        overrides = [o for o in overrides if not o.startswith("solver=")]
    if args.out:
        overrides.append(f"out={args.out}")
    t0 = time.perf_counter()
    try:
        cfgs = {s: compose_cfg([f"solver={s}", *overrides]) for s in solvers}
        for c in cfgs.values():
            run.check_config(c)
        records = {s: run.run(c) for s, c in cfgs.items()}
        first = next(iter(cfgs.values()))
        out = Path(first.out)
        table = markdown(records)
        series = ("times", "distance", "cov")
        summary = {
            "config": {s: OmegaConf.to_container(c, resolve=True) for s, c in cfgs.items()},
            "argv": sys.argv[1:] if argv is None else argv,
            "results": {
                s: {k: v for k, v in r.items() if k not in ("q", *series)}
                for s, r in records.items()
            },
            "distance": {
                s: {"times": r["times"][::10], **{h: r["distance"][h][::10] for h in run.HANDS}}
                for s, r in records.items()
                if not r["failure"]
            },
            "markdown": table,
        }
        save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
        with atomic_open(out / "icub_v_b.md", "w") as f:
            f.write(
                "# Sec. V-B on the iCub: two hand targets at different times, hip fixed\n\n"
                f"t₁ = {first.hands.left.time} s (left), t₂ = {first.hands.right.time} s "
                "(right); distances are of the palm frames to their targets.\n\n"
            )
            f.write(table)
        plot_distance(records, out / "distance.png")
        written = ["summary.json", "icub_v_b.md", "distance.png"]
        ok = [s for s in records if not records[s]["failure"]]
        if (args.frames or bool(first.render)) and ok:
            render_frames(records["bayesian" if "bayesian" in ok else ok[0]], out / "frames.png")
            written.append("frames.png")
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + table)
    print(f"wrote {out}/{', '.join(written)} ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
