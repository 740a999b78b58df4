"""Frames and videos of the humanoid Table III's reproductions, through :mod:`wbc.viz`.

A cell records the configuration ``q`` (floating base included) every ``path_dt`` [s]
(:func:`run.reproduce`); the report puts it, at rest, into the reproduction's scene (table,
wall, object) and renders it offscreen (:func:`wbc.viz.render_rollout`, contact points
marked) from the scene's camera :data:`scene.CAMERA` (in front of the robot and to its
right, looking at the wall), so that the palm's height over the wall and where it ends tell
the methods apart.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments._plots import path_rollout, render_path
from experiments.humanoid_table3 import scene
from wbc.viz import frames_grid, save_video

WIDTH, HEIGHT = 400, 300  # [px] of a rendered frame
VIDEO_FPS = 20.0  # [1/s] of simulated time
#: Fractions of the recorded motion shown in the frames figure: the approach, over the
#: wall (the avoidance primitive is precise at 35 % and 65 % of the movement), the end.
FRAME_FRACTIONS = (0.2, 0.4, 0.6, 1.0)


def record_rollout(record: dict, joint_names):
    """The recorded motion of a cell's ``record`` as a floating-base
    :class:`wbc.control.Rollout` at rest: the configurations ``q_path`` (K, 7 + n) at
    ``k · path_dt`` [s]."""
    return path_rollout(record["q_path"], record["path_dt"], joint_names, floating=True)


def render(robot, record: dict, times=None, *, fps: float = VIDEO_FPS) -> np.ndarray:
    """Frames (K, HEIGHT, WIDTH, 3) uint8 of ``record`` in its scene at ``times`` [s]
    (``None``: ``fps`` frames a second of simulated time), contact points marked."""
    spec = scene.build_spec(
        robot, obstacle=True, primitive=record["primitive"], obj=np.asarray(record["object"])
    )
    return render_path(
        robot,
        spec,
        record["q_path"],
        record["path_dt"],
        times,
        fps=fps,
        camera=scene.CAMERA,
        width=WIDTH,
        height=HEIGHT,
        floating=True,
    )


def write_media(robot, records: dict[str, dict], primitive: str, out: Path) -> list[Path]:
    """``frames_<primitive>.png`` (a row per method of ``records`` {label: record}, at
    :data:`FRAME_FRACTIONS` of the motion) and ``videos/<primitive>_<label>.mp4``; the
    records without a recorded motion (failed, refused) are left out."""
    rows, written = {}, []
    for label, rec in records.items():
        if "q_path" not in rec:
            continue
        end = float(rec["path_dt"]) * (len(rec["q_path"]) - 1)
        times = [f * end for f in FRAME_FRACTIONS]
        rows[f"{label}\nrep {rec['rep']}"] = render(robot, rec, times)
        name = "".join(c if c.isalnum() or c in "-_" else "_" for c in label)
        path = out / "videos" / f"{primitive}_{name}.mp4"
        written.append(save_video(render(robot, rec), path, fps=VIDEO_FPS))
    if rows:
        end_times = [f"{100 * f:.0f} % of the motion" for f in FRAME_FRACTIONS]
        written.insert(
            0,
            frames_grid(
                rows,
                out / f"frames_{primitive}.png",
                titles=end_times,
                suptitle=(
                    f"Table III on the standing iCub, {primitive}: the same object, each "
                    "method; the wall in red, contacts marked"
                ),
            ),
        )
    return written
