"""What the examples share: a UR5 built from its URDF, and demonstrations of a reach.

Not an example itself; the scripts beside it import it.
"""

from __future__ import annotations

import numpy as np

from wbc.robots import (
    Robot,
    available_robots,
    example_robot_data_dir,
    get_robot,
    register_robot,
    robot_from_urdf,
)

#: [rad] a home pose with the elbow bent and the tool pointing down.
UR5_HOME = [0.0, -1.2, 1.6, -1.9, -1.5708, 0.0]
DT = 0.01  # [s] the control step


def ur5() -> Robot:
    """The UR5 of example-robot-data, registered as ``"ur5"`` (so a config can name it)."""
    if "ur5" not in available_robots():
        urdf = example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf"
        register_robot(
            "ur5", lambda: robot_from_urdf(urdf, ee_frames="tool0", q_home=UR5_HOME, dt=DT)
        )
    return get_robot("ur5")


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10 s³ − 15 s⁴ + 6 s⁵ on s in [0, 1]."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def reach_demos(start, goal, n_demos: int, duration: float, rng, spread=0.03, end_spread=0.002):
    """``n_demos`` reaches (times (T,) [s], positions (T, 3) [m]) from ``start`` to about
    ``goal``: minimum-jerk, a sideways arc of random size (standard deviation ``spread``
    [m]) in the middle, the end point within ``end_spread`` [m] of ``goal``."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    times = np.linspace(0.0, duration, int(round(duration / DT)) + 1)
    s = min_jerk(times / duration)[:, None]
    side = np.cross(goal - start, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    demos = []
    for _ in range(n_demos):
        end = goal + end_spread * rng.standard_normal(3)
        arc = spread * rng.standard_normal() * np.sin(np.pi * s) * side
        demos.append((times, start + s * (end - start) + arc))
    return demos
