"""The figures of ``icub_v_b``'s report, each row in its own style (``_vb.styles``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from experiments import _vb
from experiments._plots import pyplot, save_figure
from experiments.icub_v_b import run

HAND_COLORS = {"left": (0.12, 0.47, 0.71, 1.0), "right": (0.84, 0.15, 0.16, 1.0)}


def _variant(row) -> str:
    c = row.config
    return f"{c['priorities']} {' > '.join(c['order'])} {c['limits']['kind']}"


def _styles(rows):
    return _vb.styles(rows, lambda r: r.config["solver"]["name"], _variant)


def plot_distance(rows, st, path: Path) -> Path:
    """Each hand's distance to its target over time, a line per row, the target times."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(15, 5.2), sharey=True)
    for ax, hand in zip(axes, run.HANDS, strict=True):
        for row in rows:
            r = row.ok[0]
            ax.plot(
                r["times"], 100 * np.asarray(r["distance"][hand]), label=row.label, **st[row.label]
            )
        due = rows[0].ok[0]["target_times"][hand]
        ax.axvline(due, color="k", ls="--", lw=0.8)
        ax.set_title(f"{hand} hand to its target (due at t = {due:g} s, dashed)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("distance [cm]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7)
    fig.suptitle("iCub, hip fixed: hand-to-target distance per row", fontsize=10)
    fig.tight_layout(rect=(0, 0.05 + 0.028 * (len(labels) // 3), 1, 1))
    return save_figure(fig, path)


def plot_shares(rows, st, path: Path) -> Path:
    """Each hand's weight share over time, a line per row of the base solver, beside each
    hand's demonstrated position sd."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(18, 4.6))
    for ax, hand in zip(axes[:2], run.HANDS, strict=True):
        for row in rows:
            r = row.ok[0]
            ax.plot(r["share_times"], r["shares"][f"{hand}_hand"], label=row.label, **st[row.label])
            ax.axvline(r["target_times"][hand], color="k", ls="--", lw=0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("share of the 17 joint-acceleration directions")
        ax.set_title(f"weight_shares: {hand} hand (its time dashed)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    r = rows[0].ok[0]
    for hand in run.HANDS:
        c = HAND_COLORS[hand]
        axes[2].semilogy(
            r["share_times"], 100 * np.asarray(r["hand_sd"][hand]), color=c, label=f"{hand} palm"
        )
        axes[2].axvline(r["target_times"][hand], color=c, ls="--", lw=0.8)
    axes[2].set_xlabel("t [s]")
    axes[2].set_ylabel("demonstrated position sd [cm] (rms over x, y, z)")
    axes[2].set_title("spread of each hand's demonstrations")
    axes[2].legend(fontsize=8)
    axes[2].grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def _view(r0: dict):
    """A camera 0.64 m in front of and above the middle of the two targets, looking at it,
    and the targets as markers (left blue, right red)."""
    from wbc.viz import Camera

    targets = {h: np.asarray(r0["targets"][h], dtype=float) for h in run.HANDS}
    centre = 0.5 * (targets["left"] + targets["right"])
    cam = Camera(lookat=tuple(centre), distance=0.64, azimuth=180.0, elevation=-38.7)
    return cam, [(targets[h], HAND_COLORS[h]) for h in run.HANDS]


def render(rows, path: Path) -> Path:
    """MuJoCo frames of ``rows`` side by side at each hand's target time and at the end,
    from in front of and above the two targets (left blue, right red)."""
    from wbc.robots import get_robot

    r0 = rows[0].ok[0]
    cam, marks = _view(r0)
    times = [*sorted(r0["target_times"].values()), float(r0["times"][-1])]
    return _vb.render_frames(
        get_robot(run.ROBOT),
        rows,
        times,
        path,
        camera=lambda t: cam,
        markers=lambda t: marks,
        title="iCub Sec. V-B: the hands at t₁, t₂ and the end; targets: left blue, right red",
    )


def videos(rows, folder: Path, **kw) -> list[Path]:
    """An MP4 per row, from the frames' camera, the targets marked; ``kw``: of
    :func:`experiments._vb.videos` (fps, size)."""
    from wbc.robots import get_robot

    cam, marks = _view(rows[0].ok[0])
    return _vb.videos(get_robot(run.ROBOT), rows, folder, camera=cam, markers=marks, **kw)


def plot_all(cfg: DictConfig, det, base, out: Path) -> list[Path]:
    """Every figure of the report from the deterministic rows that ran (``det``) and those
    of the base config's solver (``base``)."""
    written = [
        plot_distance(det, _styles(det), out / "distance.png"),
        plot_shares(base, _styles(base), out / "shares.png"),
    ]
    if cfg.frames:  # the frames of every row; a video per solver (the base priorities)
        learned = [row for row in det if row.config["priorities"] == cfg.priorities] or det
        written += [render(det, out / "frames.png"), *videos(learned, out / "videos")]
    return written
