"""Frames and videos of Table III's reproductions, through :mod:`wbc.viz`.

A cell records the joint positions ``q`` every ``path_dt`` [s] (:func:`run.reproduce`); the
report puts them, at rest, into the reproduction's scene (wall, object) and renders them
offscreen (:func:`wbc.viz.render_rollout`, contact points marked) from
:data:`scene.CLOSE_CAMERA`: beside the wall, looking along it, so that the wall is seen
edge-on and the hand's height over it and its end above the object tell the methods apart.
"""

from __future__ import annotations

import numpy as np

from experiments.table3 import scene
from wbc.control import Rollout
from wbc.viz import frames_grid, render_rollout, save_video

__all__ = ["HEIGHT", "VIDEO_FPS", "WIDTH", "frames_grid", "record_rollout", "render", "save_video"]

WIDTH, HEIGHT = 480, 360  # [px] of a rendered frame
VIDEO_FPS = 25.0  # [1/s] of simulated time
#: Offscreen rendering in software (no GPU): a shadow map a quarter of MuJoCo's default
#: side (4096) costs a tenth of the time per frame (about 15 ms instead of 0.2 s).
SHADOW_SIZE = 1024


def record_rollout(record: dict, joint_names) -> Rollout:
    """The recorded motion of a cell's ``record`` as a :class:`wbc.control.Rollout`: the
    joint positions ``q`` (M, n) [rad] at ``k · path_dt`` [s], at rest (velocities,
    accelerations and torques are not recorded: zeros)."""
    q = np.asarray(record["q"], dtype=float)
    zeros = np.zeros_like(q)
    dt = float(record["path_dt"])
    return Rollout(
        times=dt * np.arange(q.shape[0]),
        q=q,
        qd=zeros,
        qdd=zeros,
        tau=zeros,
        joint_names=tuple(joint_names),
        dt=dt,
    )


def render(robot, record: dict, primitive: str, times=None, *, fps: float = VIDEO_FPS):
    """Frames (n, HEIGHT, WIDTH, 3) uint8 of ``record`` (a cell of ``primitive``) in its
    scene at ``times`` [s] (``None``: ``fps`` frames a second), contact points marked."""
    spec = scene.build_spec(
        robot, obstacle=True, primitive=primitive, obj=np.asarray(record["object"])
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
            camera=scene.CLOSE_CAMERA,
            width=WIDTH,
            height=HEIGHT,
            contacts=True,
        )
    finally:
        plant.close()
