"""iCub Sec. V-B for every solver: ``python -m experiments.icub_v_b [--solvers ...] [overrides]``.

Runs :func:`experiments.icub_v_b.run.run` for each solver (default: bayesian, damped,
nullspace in both task orders, qp with the joint-range and torque limits of
``run.DamperLimits``, hqp in both orders with the same limits and once with the one-step
``RobotLimits``; an override ``solver=<name>`` runs that one only), for
``bayesian`` also the priority ablations (``time_average``, ``equal``, ``literal``) and
``trials`` runs with sampled commands, then writes ``<out>/summary.json`` (versioned, with
the configurations), ``<out>/icub_v_b.md`` (the table), ``<out>/distance.png`` (each
hand's distance to its target over time, per row) and ``<out>/shares.png`` (each task's
share of the command over time beside each hand's demonstrated spread); with ``--frames``
(or ``render=true``) also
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
from wbc.promp import PRIORITY_ABLATIONS

SOLVERS = ("bayesian", "damped", "nullspace", "qp", "hqp")
# qp and hqp run with the joint-range and torque limits (run.DamperLimits); hqp's band width
# 1e-5: at daqp's default 1e-9 a level below an active limit is not found (docs/results.md)
LIMITED = ["limits.kind=damper"]
HQP = ["+solver.options.tol=1e-5", *LIMITED]
SUMMARY_KIND = "wbc.experiments.icub_v_b.summary"
SUMMARY_VERSION = 2
SERIES = ("q", "times", "distance", "shares", "share_times", "hand_sd")


def compose_cfg(overrides: list[str]):
    return compose_config("icub_v_b", overrides)


def markdown(records: dict[str, dict], sampled: list[dict] | None = None) -> str:
    """One row per run (each hand at its own time, the other hand then, torque, torso) and
    the mean ± sd over the sampled runs."""
    lines = [
        "| run | left hand at t₁: error [cm] | right hand at t₁ [cm] | right hand at t₂: "
        "error [cm] | left hand at t₂ [cm] | peak \\|τ\\|/τ_max (joint), saturated ticks "
        "| torso Δq max [°] | past a limit [°] "
        "| solve [µs] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in records.items():
        if r["failure"]:
            lines.append(f"| {name} | failed: {r['failure']} | | | | | | | |")
            continue
        e, o = r["error_at_time"], r["other_at_time"]
        cells = [
            f"{100 * e['left']:.2f}",
            f"{100 * o['left']:.1f}",
            f"{100 * e['right']:.2f}",
            f"{100 * o['right']:.1f}",
            f"{r['peak_torque_ratio']:.2f} ({r['peak_torque_joint']}), "
            f"{r['limits']['saturated_ticks']}",
            f"{max(r['torso_max_dq_deg'].values()):.1f}",
            f"{r['past_limit_deg']:.2f}",
            f"{r['mean_solve_time_us']:.0f}",
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    ok = [r for r in sampled or [] if not r["failure"]]
    if ok:

        def ms(key, hand, scale=100.0, nd=2):
            v = scale * np.array([r[key][hand] for r in ok])
            return f"{v.mean():.{nd}f} ± {v.std():.{nd}f}"

        lines.append(
            f"| bayesian, learned, sampled ({len(ok)} of {len(sampled)}, mean ± sd) | "
            f"{ms('error_at_time', 'left')} | {ms('other_at_time', 'left', nd=1)} | "
            f"{ms('error_at_time', 'right')} | {ms('other_at_time', 'right', nd=1)} | | | | |"
        )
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
    ncols = min(4, len(ok))
    nrows = -(-len(ok) // ncols)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(4.2 * ncols, 3.4 * nrows), squeeze=False, sharey=True
    )
    for ax in axes.flat[len(ok) :]:
        ax.set_visible(False)
    colors = {"left": "tab:blue", "right": "tab:red"}
    for ax, (s, r) in zip(axes.flat, ok.items()):
        for h in run.HANDS:
            ax.plot(r["times"], 100 * np.asarray(r["distance"][h]), color=colors[h], label=h)
            ax.axvline(r["target_times"][h], color=colors[h], ls="--", lw=0.8)
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("hand to its target [cm]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle("iCub, hip fixed: hand-to-target distance, target times (dashed)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_shares(records: dict[str, dict], path: Path) -> None:
    """Each task's share of the command over time (bayesian: learned solid, equal dashed)
    beside each hand's demonstrated position sd."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4))
    colors = {"left_hand": "tab:blue", "right_hand": "tab:red", "posture": "tab:olive"}
    colors["prior"] = "tab:gray"
    for name, ls in (("bayesian, learned", "-"), ("bayesian, equal", "--")):
        r = records.get(name)
        if r is None or r["failure"]:
            continue
        for key, sh in r["shares"].items():
            label = f"{key} ({name.split(', ')[1]})"
            a1.plot(r["share_times"], sh, ls, color=colors.get(key, "k"), label=label)
    a1.set_xlabel("t [s]")
    a1.set_ylabel("share of the 17 joint-acceleration directions")
    a1.set_title("weight_shares along the reproduced motion")
    a1.legend(fontsize=7, ncol=2)
    a1.grid(True, alpha=0.3)
    r = records.get("bayesian, learned")
    if r is not None and not r["failure"]:
        for h, key in (("left", "left_hand"), ("right", "right_hand")):
            a2.semilogy(
                r["share_times"],
                100 * np.asarray(r["hand_sd"][h]),
                color=colors[key],
                label=f"{h} palm",
            )
            a2.axvline(r["target_times"][h], color=colors[key], ls="--", lw=0.8)
    a2.set_xlabel("t [s]")
    a2.set_ylabel("demonstrated position sd [cm] (rms over x, y, z)")
    a2.set_title("spread of each hand's demonstrations")
    a2.legend(fontsize=8)
    a2.grid(True, which="both", alpha=0.3)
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
        cfgs = {}
        for s in solvers:
            if s == "nullspace":
                cfgs["nullspace (left > right)"] = compose_cfg(["solver=nullspace", *overrides])
                cfgs["nullspace (right > left)"] = compose_cfg(
                    ["solver=nullspace", "order=[right,left]", *overrides]
                )
            elif s == "hqp":
                for order in ("left,right", "right,left"):
                    c = compose_cfg(["solver=hqp", f"order=[{order}]", *HQP, *overrides])
                    cfgs[f"hqp ({order.replace(',', ' > ')}), damper limits"] = c
                cfgs["hqp (left > right), one_step limits"] = compose_cfg(
                    ["solver=hqp", "+solver.options.tol=1e-5", "limits.kind=one_step", *overrides]
                )
            elif s == "qp":
                cfgs["qp, damper limits"] = compose_cfg(["solver=qp", *LIMITED, *overrides])
            else:
                cfgs["bayesian, learned" if s == "bayesian" else s] = compose_cfg(
                    [f"solver={s}", *overrides]
                )
        if "bayesian" in solvers:
            for mode in PRIORITY_ABLATIONS[1:]:
                cfgs[f"bayesian, {mode}"] = compose_cfg(
                    ["solver=bayesian", f"priorities={mode}", *overrides]
                )
        for c in cfgs.values():
            run.check_config(c)
        records = {s: run.run(c) for s, c in cfgs.items()}
        first = next(iter(cfgs.values()))
        sampled = []
        if "bayesian" in solvers:
            for k in range(int(first.trials)):
                c = compose_cfg(["solver=bayesian", "stochastic=true", f"trial={k}", *overrides])
                sampled.append(run.run(c))
        out = Path(first.out)
        table = markdown(records, sampled)
        summary = {
            "config": {s: OmegaConf.to_container(c, resolve=True) for s, c in cfgs.items()},
            "argv": sys.argv[1:] if argv is None else argv,
            "results": {
                s: {k: v for k, v in r.items() if k not in SERIES} for s, r in records.items()
            },
            "sampled": [{k: v for k, v in r.items() if k not in SERIES} for r in sampled],
            "distance": {
                s: {"times": r["times"][::10], **{h: r["distance"][h][::10] for h in run.HANDS}}
                for s, r in records.items()
                if not r["failure"]
            },
            "shares": {
                s: {"times": r["share_times"], **r["shares"]}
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
        plot_shares(records, out / "shares.png")
        written = ["summary.json", "icub_v_b.md", "distance.png", "shares.png"]
        ok = [s for s in records if not records[s]["failure"]]
        if (args.frames or bool(first.render)) and ok:
            render_frames(
                records["bayesian, learned" if "bayesian, learned" in ok else ok[0]],
                out / "frames.png",
            )
            written.append("frames.png")
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + table)
    print(f"wrote {out}/{', '.join(written)} ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
