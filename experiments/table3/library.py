"""Demonstrations and primitives for Table III: three library primitives and one that avoids
the wall, each learned from its own demonstrations (10 by default).

The teacher is :mod:`wbc.demonstrations`: a smooth end-effector path through via-points,
turned into joint motion by inverse kinematics on the Pinocchio model (so every demonstration
is one the Panda can perform). Variability, seeded:

- library primitive (``bottle``, ``peg``, ``button``), demonstrated *without* the wall: the
  object anywhere in the 25 cm × 25 cm area; a via-point at mid-time low over the table at
  x = 0.42 m (σ = 1 cm in x, 2 cm in y around half the object's y, 1.5 cm in z around
  z = 0.15 m), then the target above the object.
- avoidance primitive, demonstrated *without* the objects: a via-point at mid-time over the
  wall (z = 0.36 m, σ = 0.5 cm), then an end point anywhere in a wide box in front of the
  robot (x ∈ [0.5, 0.75], y ∈ [−0.2, 0.2], z ∈ [0.05, 0.3] m): precise where the wall is,
  indifferent where it ends. Its covariance, learned from that spread, is what gives it
  priority at mid-time and none at the end.

Durations vary by ±5 % around 2 s; paths are sampled at 100 Hz.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.table3 import scene
from wbc.demonstrations import Demonstration, inverse_kinematics_path, smooth_path
from wbc.promp import ProMP
from wbc.robots import Robot

DURATION = 2.0  # [s]
SAMPLE_RATE = 100.0  # [Hz]
AVOIDANCE = "avoidance"


def _home(robot: Robot) -> np.ndarray:
    robot.model.update(robot.q_home, np.zeros(robot.model.nv))
    return robot.model.frame_position(robot.ee_frame).copy()


def _demonstrate(
    robot: Robot, waypoints: list[np.ndarray], duration: float, context: dict
) -> Demonstration:
    t = np.linspace(0.0, duration, round(duration * SAMPLE_RATE) + 1)
    knots = np.linspace(0.0, duration, len(waypoints))
    x, _, _ = smooth_path(knots, np.array(waypoints), t)
    q = inverse_kinematics_path(robot.model, robot.ee_frame, x, robot.q_home)
    return Demonstration(t, q, x, context)


def demonstrations(
    robot: Robot, primitive: str, n: int, rng: np.random.Generator
) -> list[Demonstration]:
    """``n`` demonstrations of ``primitive`` (one of ``scene.PRIMITIVES`` or ``"avoidance"``)."""
    home = _home(robot)
    demos = []
    for _ in range(n):
        duration = DURATION * rng.uniform(0.95, 1.05)
        if primitive == AVOIDANCE:
            end = np.array([rng.uniform(0.5, 0.75), rng.uniform(-0.2, 0.2), rng.uniform(0.05, 0.3)])
            via = np.array(
                [
                    0.42 + rng.normal(0, 0.004),
                    0.5 * end[1] + rng.normal(0, 0.004),
                    0.38 + rng.normal(0, 0.004),
                ]
            )
            demos.append(_demonstrate(robot, [home, via, end], duration, {"end": end}))
        else:
            obj = scene.sample_object(rng)
            goal = scene.target(primitive, obj)
            via = np.array(
                [
                    0.42 + rng.normal(0, 0.02),
                    0.5 * obj[1] + rng.normal(0, 0.03),
                    0.15 + rng.normal(0, 0.03),
                ]
            )
            demos.append(
                _demonstrate(robot, [home, via, goal], duration, {"object": obj, "target": goal})
            )
    return demos


def learn(demos: list[Demonstration], n_basis: int) -> ProMP:
    """The task-space (end-effector position) ProMP of the demonstrations."""
    return ProMP.fit([d.task_demo() for d in demos], n_basis=n_basis)


def build_library(
    robot: Robot, folder: Path, *, n_demos: int, n_basis: int, seed: int
) -> dict[str, Path]:
    """Demonstrate and learn the four primitives; save each (``<name>.npz``) in ``folder``.

    Returns the paths. Files that exist are kept (the library is learned once and reused:
    adapting it to the wall never retrains it).
    """
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for i, name in enumerate((*scene.PRIMITIVES, AVOIDANCE)):
        path = folder / f"{name}.npz"
        if not path.exists():
            rng = np.random.default_rng([seed, i])
            learn(demonstrations(robot, name, n_demos, rng), n_basis).save(path)
        paths[name] = path
    return paths
