"""The figures of ``v_b``'s report, every row in its own style (:func:`experiments._vb.styles`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from experiments import _vb
from experiments._plots import pyplot, save_figure
from experiments.v_b import run

CHAINS = (
    ("torso_link1", "torso_link2", "torso_link3", "hip"),
    ("hip", "left_link2", "left_link3", "left_link4", "left_link5", "left_hand"),
    ("hip", "right_link2", "right_link3", "right_link4", "right_link5", "right_hand"),
)
ERRORS = (
    ("hip", "hip to the primitive mean"),
    ("hip_height", "hip height − 2.5 m"),
    ("left_hand", "left hand to its target"),
    ("right_hand", "right hand to its target"),
)


def _styles(rows):
    return _vb.styles(rows, lambda r: r.config["solver"]["name"], lambda r: r.config["priorities"])


def plot_errors(rows, st, path: Path) -> Path:
    """The four task errors over time [mm] (log scale), a line per deterministic row."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(ERRORS), figsize=(18, 4.6))
    for row in rows:
        r = row.ok[0]
        for ax, (k, _) in zip(axes, ERRORS, strict=True):
            e = np.maximum(1e3 * np.asarray(r["errors"][k]), 1e-6)
            ax.semilogy(r["times"], e, label=row.label, **st[row.label])
    for ax, (_, title) in zip(axes, ERRORS, strict=True):
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("error [mm]")
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8)
    fig.tight_layout(rect=(0, 0.06 + 0.03 * (len(labels) // 4), 1, 1))
    return save_figure(fig, path)


def plot_shares(rows, st, path: Path) -> Path:
    """How much the hip yields per direction (1 − its share, x and height) for each row of
    the base solver, each task's weight share (its learned row), the demonstrated spread."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(21, 4.4))
    a0, a1, a2, a3 = axes
    for row in rows:
        r = row.ok[0]
        ds = np.asarray(r["hip_direction_share"])
        a0.semilogy(r["share_times"], 1 - ds[:, 0], label=row.label, **st[row.label])
        a1.semilogy(r["share_times"], 1 - ds[:, 1], label=row.label, **st[row.label])
    for ax, what in ((a0, "x"), (a1, "height (y)")):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"1 − hip share, {what}")
        ax.set_title(f"how much the hip yields in {what}")
        ax.grid(True, which="both", alpha=0.3)
    a0.legend(fontsize=7)
    learned = [row for row in rows if row.config["priorities"] == "learned"]
    colors = {"hip": "tab:red", "left_hand": "tab:blue", "right_hand": "tab:green"}
    for k, row in enumerate(learned):
        r = row.ok[0]
        ls = _vb.LINESTYLES[k % len(_vb.LINESTYLES)]
        for j, (key, sh) in enumerate(r["shares"].items()):
            c = colors.get(key, "tab:gray")
            kw = {"marker": _vb.MARKERS[j], "markevery": (0.02 + 0.05 * j, 0.2)}
            a2.plot(r["share_times"], sh, ls=ls, color=c, label=f"{key} ({row.label})", **kw)
        sd = 100 * np.asarray(r["hip_sd"])
        a3.plot(r["share_times"], sd[:, 0], ls=ls, color="tab:red", label=f"hip x ({row.label})")
        a3.plot(r["share_times"], sd[:, 1], ls=ls, color="tab:purple", label=f"hip y ({row.label})")
    a2.set_xlabel("t [s]")
    a2.set_ylabel("share of the 13 joint-acceleration directions")
    a2.set_title("weight_shares, learned priorities")
    a2.legend(fontsize=7)
    a2.grid(True, alpha=0.3)
    a3.set_xlabel("t [s]")
    a3.set_ylabel("demonstrated position sd [cm]")
    a3.set_title("hip primitive: spread of the demonstrations")
    a3.legend(fontsize=7)
    a3.grid(True, alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def _band(ax, r: dict, **kw) -> np.ndarray:
    """The hip primitive's ±2σ band in height along its mean path; returns the mean (K, 2)."""
    mean, std = np.asarray(r["hip_mean"]), np.asarray(r["hip_std"])
    ax.fill_between(mean[:, 0], mean[:, 1] - 2 * std[:, 1], mean[:, 1] + 2 * std[:, 1], **kw)
    return mean


def plot_robot(rows, paths, st, path: Path, n_frames: int = 5) -> Path:
    """Top: the robot at ``n_frames`` times, a panel per row of ``rows`` (one per solver),
    the hand targets, the hip primitive's ±2σ band; bottom: every row of ``paths``' hip path
    against the primitive (close up), each in its style."""
    from wbc.robots import get_robot

    plt = pyplot()
    model = get_robot(run.ROBOT).model
    n = max(len(rows), 1)
    fig = plt.figure(figsize=(max(4.2 * n, 10), 9.5))
    grid = fig.add_gridspec(2, n, height_ratios=(1.3, 1))
    cmap = plt.get_cmap("viridis")
    top = [fig.add_subplot(grid[0, i]) for i in range(n)]
    for ax, row in zip(top, rows, strict=False):
        r = row.ok[0]
        q = np.asarray(r["q"])
        idx = np.linspace(0, q.shape[0] - 1, n_frames).round().astype(int)
        for j, k in enumerate(idx):
            model.update(q[k], np.zeros(model.nv))
            color = cmap(j / max(n_frames - 1, 1))
            for chain in CHAINS:
                pts = np.array([model.frame_position(f)[:2] for f in chain])
                lab = f"t = {r['times'][k]:.2f} s" if chain is CHAINS[0] else None
                ax.plot(pts[:, 0], pts[:, 1], "-o", color=color, ms=2, lw=1.5, label=lab)
        _band(ax, r, color="tab:orange", alpha=0.3, label="hip primitive ±2σ")
        for name, tgt in r["targets"].items():
            ax.plot(*tgt, "kx", ms=10, mew=2, label="hand targets" if name == "left_hand" else None)
        ax.set_aspect("equal")
        ax.set_title(row.label, fontsize=9, color=st[row.label]["color"])
        ax.grid(True, alpha=0.3)
    if top and rows:
        top[0].legend(fontsize=7, loc="lower left")
    bottom = fig.add_subplot(grid[1, :])
    band = False
    for row in paths:
        r = row.ok[0]
        if not band:
            mean = _band(bottom, r, color="0.8", label="hip primitive ±2σ (height)")
            bottom.plot(mean[:, 0], mean[:, 1], color="k", ls="--", lw=1, label="its mean")
            band = True
        hp = np.asarray(r["hip_path"])
        bottom.plot(hp[:, 0], hp[:, 1], label=row.label, **st[row.label])
    bottom.set_xlabel("hip x [m]")
    bottom.set_ylabel("hip y [m]")
    bottom.set_title("the hip's path, every row")
    bottom.legend(fontsize=7, ncol=2)
    bottom.grid(True, alpha=0.3)
    fig.suptitle("Sec. V-B: hip primitive + two expert attractors")
    fig.tight_layout()
    return save_figure(fig, path)


def _hip_mean(r0: dict):
    """The primitive's mean hip position (x, y) [m] at a time [s], from a record's grid."""
    mean = np.asarray(r0["hip_mean"])
    grid = np.linspace(0.0, r0["times"][-1], mean.shape[0])
    return lambda t: (float(np.interp(t, grid, mean[:, 0])), float(np.interp(t, grid, mean[:, 1])))


def _follow(r0: dict, distance: float, size: float):
    """A camera looking down on the plane from ``distance`` [m] above the primitive's mean
    hip, following it, and the green cross-hair of half-width ``size`` [m] marking it (the
    keywords of :func:`experiments._vb.render_frames`)."""
    from wbc.viz import Camera

    mean_at = _hip_mean(r0)

    def camera(t: float) -> Camera:
        x, y = mean_at(t)
        return Camera(lookat=(x, y, 0.0), distance=distance, azimuth=90.0, elevation=-90.0)

    def markers(t: float):  # in front of the links (z > their radius)
        x, y = mean_at(t)
        return [((x, y, 0.3), (0.1, 0.8, 0.2, 1.0))]

    return {"camera": camera, "markers": markers, "marker_size": size, "cross": True}


def render(rows, path: Path) -> Path:
    """MuJoCo frames of ``rows`` side by side at four times, close on the hip: 0.8 m of the
    plane around the primitive's mean hip (green cross)."""
    from wbc.robots import get_robot

    r0 = rows[0].ok[0]
    return _vb.render_frames(
        get_robot(run.ROBOT),
        rows,
        np.linspace(0.0, r0["times"][-1], 4),
        path,
        **_follow(r0, 1.0, 0.2),
        title="Sec. V-B, close on the hip (red); the primitive's mean hip: green cross",
    )


def videos(rows, folder: Path, **kw) -> list[Path]:
    """An MP4 per row: looking down on the hip's 2 m of the plane, the primitive's mean hip
    path drawn as green dots; ``kw``: of :func:`experiments._vb.videos` (fps, size)."""
    from wbc.robots import get_robot
    from wbc.viz import Camera

    mean = np.asarray(rows[0].ok[0]["hip_mean"])
    y = float(mean[:, 1].mean())
    dots = [((x, yy, 0.3), (0.1, 0.8, 0.2, 1.0)) for x, yy in mean[::3]]
    cam = Camera(lookat=(0.0, y, 0.0), distance=2.6, azimuth=90.0, elevation=-90.0)
    robot = get_robot(run.ROBOT)
    return _vb.videos(robot, rows, folder, camera=cam, markers=dots, marker_size=0.012, **kw)


def plot_all(cfg: DictConfig, det, base, out: Path) -> list[Path]:
    """Every figure of the report from the deterministic rows that ran (``det``) and those
    of the base config's solver (``base``)."""
    st = _styles(det)
    learned = [row for row in det if row.config["priorities"] == cfg.priorities] or det
    written = [
        plot_errors(det, st, out / "errors.png"),
        plot_shares(base, _styles(base), out / "shares.png"),
        plot_robot(learned, det, st, out / "robot.png"),
    ]
    if cfg.frames:  # the frames of every row; a video per solver (the base priorities)
        written += [render(det, out / "frames.png"), *videos(learned, out / "videos")]
    return written
