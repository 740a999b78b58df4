"""Sec. V-B for every solver: ``python -m experiments.v_b [--solvers ...] [overrides]``.

Runs :func:`experiments.v_b.run.run` for each solver (default: bayesian, qp, damped,
nullspace; an override ``solver=<name>`` runs that one only), then, for ``bayesian``, the
priority ablations (``time_average``, ``equal``, ``literal``) and ``trials`` runs with the
hip's commands sampled (``stochastic``), then writes``
``<out>/summary.json`` (versioned, with the configurations), ``<out>/v_b.md`` (the table),
``<out>/shares.png`` (the hip's per-direction share and each task's weight share over
time, beside the hip primitive's demonstrated spread),
``<out>/errors.png`` (the three task errors over time, per solver) and ``<out>/robot.png``
(the robot at a few times with the hand targets and the hip path, as the paper's Fig. 5).
Extra arguments are Hydra overrides of ``experiments/conf/v_b.yaml`` (e.g. ``dt=0.002``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from experiments._common import compose_config
from experiments.v_b import run
from wbc._io import atomic_open, save_json
from wbc.errors import WbcError
from wbc.promp import PRIORITY_ABLATIONS

SOLVERS = ("bayesian", "qp", "damped", "nullspace")
SUMMARY_KIND = "wbc.experiments.v_b.summary"
SUMMARY_VERSION = 2
KEYS = ("hip", "hip_height", "left_hand", "right_hand")
CHAINS = (
    ("torso_link1", "torso_link2", "torso_link3", "hip"),
    ("hip", "left_link2", "left_link3", "left_link4", "left_link5", "left_hand"),
    ("hip", "right_link2", "right_link3", "right_link4", "right_link5", "right_hand"),
)


def compose_cfg(overrides: list[str]):
    return compose_config("v_b", overrides)


def row_name(r: dict) -> str:
    """``solver``, ``solver, priorities`` or ``solver, priorities, sampled``."""
    name = r["solver"] if r["priorities"] == "learned" else f"{r['solver']}, {r['priorities']}"
    if r["priorities"] == "learned" and r["solver"] == "bayesian":
        name = "bayesian, learned"
    return name


def markdown(records: dict[str, dict], sampled: list[dict] | None = None) -> str:
    """The table: final / max error [cm] of each task, one row per run, and the mean ± sd
    over the sampled runs."""
    lines = [
        "| run | hip to the primitive mean: final / max [cm] | hip height: final / max [cm] "
        "| left hand: final / max [cm] | right hand: final / max [cm] | solve [µs] "
        "| saturated ticks |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in records.items():
        if r["failure"]:
            lines.append(f"| {name} | failed: {r['failure']} | | | | | |")
            continue
        cells = [f"{100 * r['final_error'][k]:.2f} / {100 * r['max_error'][k]:.2f}" for k in KEYS]
        sat = r["limits"]["saturated_ticks"]
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {r['mean_solve_time_us']:.0f} | {sat} |"
        )
    ok = [r for r in sampled or [] if not r["failure"]]
    if ok:
        cells = []
        for k in KEYS:
            f = 100 * np.array([r["final_error"][k] for r in ok])
            m = 100 * np.array([r["max_error"][k] for r in ok])
            cells.append(f"{f.mean():.2f} ± {f.std():.2f} / {m.mean():.2f} ± {m.std():.2f}")
        solve = np.mean([r["mean_solve_time_us"] for r in ok])
        sat = sum(r["limits"]["saturated_ticks"] for r in ok)
        lines.append(
            f"| bayesian, learned, sampled ({len(ok)} of {len(sampled)} runs, mean ± sd) | "
            + " | ".join(cells)
            + f" | {solve:.0f} | {sat} |"
        )
    return "\n".join(lines) + "\n"


def _save(fig, path: Path) -> None:
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)


def plot_errors(records: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = (
        ("hip", "hip to the primitive mean"),
        ("hip_height", "hip height − 2.5 m"),
        ("left_hand", "left hand to (−2, 6)"),
        ("right_hand", "right hand to (2, 6)"),
    )
    fig, axes = plt.subplots(1, len(keys), figsize=(16, 3.8))
    for s, r in records.items():
        if r["failure"] or r["priorities"] not in ("learned", "equal"):
            continue
        for ax, (k, _) in zip(axes, keys):
            ax.semilogy(r["times"], np.maximum(1e3 * np.asarray(r["errors"][k]), 1e-6), label=s)
    for ax, (_, title) in zip(axes, keys):
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("error [mm]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_shares(records: dict[str, dict], path: Path) -> None:
    """The hip's yield per direction (1 − its per-direction share) over time for the
    bayesian rows, each task's weight share (learned), and the hip primitive's demonstrated
    sd in x and y."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a0, a1, a2) = plt.subplots(1, 3, figsize=(17, 4))
    styles = {"learned": "-", "time_average": ":", "equal": "--", "literal": "-."}
    for mode, ls in styles.items():
        r = records.get(f"bayesian, {mode}")
        if r is None or r["failure"]:
            continue
        ds = np.asarray(r["hip_direction_share"])
        a0.semilogy(r["share_times"], 1 - ds[:, 0], ls, color="tab:red", label=f"x ({mode})")
        a0.semilogy(r["share_times"], 1 - ds[:, 1], ls, color="tab:purple", label=f"y ({mode})")
    a0.set_xlabel("t [s]")
    a0.set_ylabel("1 − hip share per direction")
    a0.set_title("how much the hip yields, per direction")
    a0.legend(fontsize=7, ncol=2)
    a0.grid(True, which="both", alpha=0.3)
    colors = {"hip": "tab:red", "left_hand": "tab:blue", "right_hand": "tab:green"}
    colors["prior"] = "tab:gray"
    r = records.get("bayesian, learned")
    if r is not None and not r["failure"]:
        for key, sh in r["shares"].items():
            a1.plot(r["share_times"], sh, color=colors.get(key, "k"), label=key)
        sd = 100 * np.asarray(r["hip_sd"])
        a2.plot(r["share_times"], sd[:, 0], color="tab:red", label="hip x")
        a2.plot(r["share_times"], sd[:, 1], color="tab:purple", label="hip y (height)")
    a1.set_xlabel("t [s]")
    a1.set_ylabel("share of the 13 joint-acceleration directions")
    a1.set_title("weight_shares (bayesian, learned)")
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    a2.set_xlabel("t [s]")
    a2.set_ylabel("demonstrated position sd [cm]")
    a2.set_title("hip primitive: spread of the demonstrations")
    a2.legend(fontsize=8)
    a2.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_robot(record: dict, path: Path, n_frames: int = 5) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wbc.robots import get_robot

    model = get_robot(run.ROBOT).model
    q = np.asarray(record["q"])
    idx = np.linspace(0, q.shape[0] - 1, n_frames).round().astype(int)
    fig, ax = plt.subplots(figsize=(7, 7))
    cmap = plt.get_cmap("viridis")
    for j, k in enumerate(idx):
        model.update(q[k], np.zeros(model.nv))
        color = cmap(j / max(n_frames - 1, 1))
        for chain in CHAINS:
            pts = np.array([model.frame_position(f)[:2] for f in chain])
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                "-o",
                color=color,
                ms=3,
                lw=2,
                label=f"t = {record['times'][k]:.2f} s" if chain is CHAINS[0] else None,
            )
    mean, std = np.asarray(record["hip_mean"]), np.asarray(record["hip_std"])
    ax.fill_between(
        mean[:, 0],
        mean[:, 1] - 2 * std[:, 1],
        mean[:, 1] + 2 * std[:, 1],
        color="tab:orange",
        alpha=0.3,
        label="hip primitive ±2σ",
    )
    hp = np.asarray(record["hip_path"])
    ax.plot(hp[:, 0], hp[:, 1], color="tab:red", lw=1.5, label="hip path")
    for name, tgt in record["targets"].items():
        ax.plot(*tgt, "kx", ms=12, mew=2, label="hand targets" if name == "left_hand" else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Sec. V-B ({record['solver']}): hip primitive + two expert attractors")
    ax.legend(fontsize=8, loc="center right")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    ap.add_argument("--out", default=None, help="output folder (default: the config's out)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of experiments/conf/v_b.yaml")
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
        records = {name: run.run(c) for name, c in cfgs.items()}
        sampled = []
        if "bayesian" in solvers:
            base = next(iter(cfgs.values()))
            for k in range(int(base.trials)):
                c = compose_cfg(["solver=bayesian", "stochastic=true", f"trial={k}", *overrides])
                sampled.append(run.run(c))
        out = Path(next(iter(cfgs.values())).out)
        table = markdown(records, sampled)
        keep = ("q", "errors", "times", "shares", "share_times", "hip_sd", "hip_direction_share")
        summary = {
            "config": {s: OmegaConf.to_container(c, resolve=True) for s, c in cfgs.items()},
            "argv": sys.argv[1:] if argv is None else argv,
            "results": {
                s: {k: v for k, v in r.items() if k not in keep} for s, r in records.items()
            },
            "sampled": [{k: v for k, v in r.items() if k not in keep} for r in sampled],
            "errors": {
                s: {"times": r["times"][::10], **{k: v[::10] for k, v in r["errors"].items()}}
                for s, r in records.items()
                if not r["failure"]
            },
            "shares": {
                s: {
                    "times": r["share_times"],
                    "hip_sd": r["hip_sd"],
                    "hip_direction_share": r["hip_direction_share"],
                    **r["shares"],
                }
                for s, r in records.items()
                if not r["failure"]
            },
            "markdown": table,
        }
        save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
        with atomic_open(out / "v_b.md", "w") as f:
            f.write("# Sec. V-B: hip primitive + two expert attractors (13-DoF planar)\n\n")
            f.write(table)
        plot_errors(records, out / "errors.png")
        plot_shares(records, out / "shares.png")
        ok = [s for s in records if not records[s]["failure"]]
        if ok:
            best = "bayesian, learned" if "bayesian, learned" in ok else ok[0]
            plot_robot(records[best], out / "robot.png")
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n" + table)
    print(
        f"wrote {out}/summary.json, v_b.md, errors.png, shares.png, robot.png "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
