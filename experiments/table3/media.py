"""Frames and videos of Table III's reproductions, rendered offscreen by MuJoCo.

The report replays the joint positions a cell recorded (``q`` every ``path_dt`` [s]) in the
reproduction's scene (wall, object) and renders them from :data:`scene.CLOSE_CAMERA`, a
camera beside the wall looking along it, close enough that the hand's height over the wall
and its end above the object can be told apart between methods.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from experiments.table3 import scene
from wbc._io import atomic_open
from wbc.errors import InvalidInputError

WIDTH, HEIGHT = 480, 360  # [px] of a rendered frame
VIDEO_FPS = 25.0  # [1/s]
#: Offscreen rendering in software (no GPU): shadow map and anti-aliasing that cost a tenth
#: of MuJoCo's defaults (4096, 4 samples) per frame and still look like it.
SHADOW_SIZE = 1024
OFF_SAMPLES = 4


def render_states(
    robot, spec, qs: np.ndarray, *, camera: str = scene.CLOSE_CAMERA, size=(WIDTH, HEIGHT)
) -> list[np.ndarray]:
    """Images (H, W, 3) uint8 of the scene ``spec`` with the robot at each row of ``qs``
    (M, nv) [rad], at rest, from ``camera``."""
    spec.visual.quality.shadowsize = SHADOW_SIZE
    spec.visual.quality.offsamples = OFF_SAMPLES
    plant = robot.plant(spec=spec)
    try:
        out = []
        for q in np.asarray(qs, dtype=float):
            plant.reset(q)
            out.append(plant.render(camera=camera, width=size[0], height=size[1]))
        return out
    finally:
        plant.close()


def save_video(path: Path, frames: Sequence[np.ndarray], fps: float = VIDEO_FPS) -> Path:
    """Write ``frames`` (each (H, W, 3) uint8, all one size) as an H.264 MP4 at ``fps``
    through imageio-ffmpeg, atomically (written beside ``path``, then moved onto it)."""
    import imageio_ffmpeg

    if not frames:
        raise InvalidInputError("frames", "expected at least one frame")
    h, w = frames[0].shape[:2]
    if any(f.shape != (h, w, 3) for f in frames):
        raise InvalidInputError("frames", f"expected every frame of shape ({h}, {w}, 3)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".mp4", dir=path.parent)
    os.close(fd)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)  # as open() would (mkstemp makes it 0600)
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp,
            (w, h),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=8,
            ffmpeg_log_level="error",
        )
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        writer.close()
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def frames_grid(
    images: Sequence[Sequence[np.ndarray]],
    rows: Sequence[str],
    cols: Sequence[str],
    path: Path,
    title: str = "",
) -> Path:
    """``images[r][c]`` in a grid, row labels on the left, column labels on top (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_r, n_c = len(rows), len(cols)
    fig, axes = plt.subplots(n_r, n_c, figsize=(2.9 * n_c, 2.3 * n_r + 0.5), squeeze=False)
    for r in range(n_r):
        for c in range(n_c):
            ax = axes[r, c]
            ax.imshow(images[r][c])
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(cols[c], fontsize=10)
            if c == 0:
                ax.set_ylabel(rows[r], fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=90)
    plt.close(fig)
    return Path(path)
