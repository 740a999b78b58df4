"""The figures of the reports: matplotlib without a display, PNGs written atomically."""

from __future__ import annotations

from pathlib import Path

from wbc._io import atomic_open


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed); imported on first use,
    so an experiment that draws nothing does not pay for it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` as a PNG (atomically: a reader never sees half a file) and
    close it; returns ``path``."""
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=dpi)
    pyplot().close(fig)
    return Path(path)


#: Offscreen rendering in software (no GPU): a shadow map a quarter of MuJoCo's default side
#: (4096) costs a tenth of the time per frame (about 15 ms instead of 0.2 s).
SHADOW_SIZE = 1024


def path_rollout(q, dt: float, joint_names, floating: bool = False):
    """A recorded path of configurations ``q`` (K, nq), one every ``dt`` [s], as a
    :class:`wbc.control.Rollout` at rest (velocities, accelerations, torques zero), for
    :func:`wbc.viz.render_rollout`; ``floating``: ``q`` has the base's 7 coordinates first."""
    import numpy as np

    from wbc.control import Rollout

    q = np.asarray(q, dtype=float)
    k, n = q.shape[0], len(joint_names)
    nv = n + 6 if floating else n
    return Rollout(
        times=float(dt) * np.arange(k),
        q=q,
        qd=np.zeros((k, nv)),
        qdd=np.zeros((k, nv)),
        tau=np.zeros((k, n)),
        joint_names=tuple(joint_names),
        dt=float(dt),
        floating=floating,
    )


def render_path(
    robot,
    spec,
    q,
    dt: float,
    times=None,
    *,
    fps: float,
    camera,
    width: int,
    height: int,
    floating: bool = False,
):
    """Frames (K, height, width, 3) uint8 of the path ``q`` (:func:`path_rollout`) in the
    scene ``spec`` (an ``MjSpec`` of ``robot``'s, e.g. with the obstacle and the object), at
    ``times`` [s] (None: ``fps`` frames a second), from ``camera``, contact points marked."""
    from wbc.viz import render_rollout

    spec.visual.quality.shadowsize = SHADOW_SIZE
    plant = robot.plant(spec=spec)
    try:
        roll = path_rollout(q, dt, plant.joint_names, floating)
        return render_rollout(
            plant,
            roll,
            times,
            fps=fps,
            camera=camera,
            width=width,
            height=height,
            contacts=True,
        )
    finally:
        plant.close()
