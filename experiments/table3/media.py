"""Frames and videos of Table III's reproductions, through :mod:`wbc.viz`.

A cell records the joint positions ``q`` every ``path_dt`` [s] (:func:`run.reproduce`); the
report puts them, at rest, into the reproduction's scene (wall, object) and renders them
offscreen (:func:`wbc.viz.render_rollout`, contact points marked) from
:data:`scene.CLOSE_CAMERA`: beside the wall, looking along it, so that the wall is seen
edge-on and the hand's height over it and its end above the object tell the methods apart.
"""

from __future__ import annotations

import numpy as np

from experiments._plots import path_rollout, render_path
from experiments.table3 import scene
from wbc.viz import frames_grid, save_video

__all__ = ["HEIGHT", "VIDEO_FPS", "WIDTH", "frames_grid", "record_rollout", "render", "save_video"]

WIDTH, HEIGHT = 480, 360  # [px] of a rendered frame
VIDEO_FPS = 25.0  # [1/s] of simulated time


def record_rollout(record: dict, joint_names):
    """The recorded motion of a cell's ``record`` as a :class:`wbc.control.Rollout` at rest:
    the joint positions ``q`` (M, n) [rad] at ``k · path_dt`` [s]."""
    return path_rollout(record["q"], record["path_dt"], joint_names)


def render(robot, record: dict, primitive: str, times=None, *, fps: float = VIDEO_FPS):
    """Frames (n, HEIGHT, WIDTH, 3) uint8 of ``record`` (a cell of ``primitive``) in its
    scene at ``times`` [s] (``None``: ``fps`` frames a second), contact points marked."""
    spec = scene.build_spec(
        robot, obstacle=True, primitive=primitive, obj=np.asarray(record["object"])
    )
    return render_path(
        robot,
        spec,
        record["q"],
        record["path_dt"],
        times,
        fps=fps,
        camera=scene.CLOSE_CAMERA,
        width=WIDTH,
        height=HEIGHT,
    )
