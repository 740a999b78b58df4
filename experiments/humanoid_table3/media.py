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

from experiments.humanoid_table3 import scene
from wbc.control import Rollout
from wbc.viz import frames_grid, render_rollout, save_video

WIDTH, HEIGHT = 400, 300  # [px] of a rendered frame
VIDEO_FPS = 20.0  # [1/s] of simulated time
#: Fractions of the recorded motion shown in the frames figure: the approach, over the
#: wall (the avoidance primitive is precise at 35 % and 65 % of the movement), the end.
FRAME_FRACTIONS = (0.2, 0.4, 0.6, 1.0)
#: Offscreen rendering in software (no GPU): a small shadow map keeps a frame cheap.
SHADOW_SIZE = 1024


def record_rollout(record: dict, joint_names) -> Rollout:
    """The recorded motion of a cell's ``record`` as a floating-base
    :class:`wbc.control.Rollout`: the configurations ``q_path`` (K, 7 + n) at
    ``k · path_dt`` [s], at rest (velocities, accelerations and torques: zeros)."""
    q = np.asarray(record["q_path"], dtype=float)
    k, n = q.shape[0], len(joint_names)
    dt = float(record["path_dt"])
    return Rollout(
        times=dt * np.arange(k),
        q=q,
        qd=np.zeros((k, 6 + n)),
        qdd=np.zeros((k, 6 + n)),
        tau=np.zeros((k, n)),
        joint_names=tuple(joint_names),
        dt=dt,
        floating=True,
    )


def render(robot, record: dict, times=None, *, fps: float = VIDEO_FPS) -> np.ndarray:
    """Frames (K, HEIGHT, WIDTH, 3) uint8 of ``record`` in its scene at ``times`` [s]
    (``None``: ``fps`` frames a second of simulated time), contact points marked."""
    spec = scene.build_spec(
        robot, obstacle=True, primitive=record["primitive"], obj=np.asarray(record["object"])
    )
    spec.visual.quality.shadowsize = SHADOW_SIZE
    plant = robot.plant(spec=spec)
    try:
        roll = record_rollout(record, plant.joint_names)
        return render_rollout(
            plant,
            roll,
            times,
            fps=fps,
            camera=scene.CAMERA,
            width=WIDTH,
            height=HEIGHT,
            contacts=True,
        )
    finally:
        plant.close()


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
