"""Demonstrations and primitives of the humanoid Table III: three library primitives and one
that goes over the wall, each a task-space ProMP of the palm (``r_gripper``) learned from its
own demonstrations.

The teacher is :func:`wbc.demonstrations.smooth_path`: a C² path of the palm through
via-points, at rest at both ends; every path starts at :data:`scene.START` (σ = 2 mm).
Variability, seeded:

- library primitive (``bottle``, ``peg``, ``button``), demonstrated *without* the wall: the
  object anywhere in the area; a via-point at mid-time low and half way across
  (x = 0.245 m σ 1 cm, y half way between the start and the object σ 5 mm, z = 0.615 m σ
  1 cm: where the wall will stand), then the target above the object;
- avoidance primitive, demonstrated *without* the objects: a via-point at mid-time over the
  wall (0.245, −0.175, 0.735) m, σ = 4 mm, then an end point anywhere in a box in front of
  the chest (x ∈ [0.22, 0.32], y ∈ [−0.13, −0.04], z ∈ [0.58, 0.72] m): precise where the
  wall is, indifferent where it ends. Its covariance, learned from that spread, is what
  gives it priority at mid-time and none at the end.

Durations vary by ±5 % around 2 s; paths are sampled at 100 Hz. The demonstrations are
task-space paths only (no joint motion is fitted): what :meth:`wbc.promp.ProMP.fit` takes.
The arm can follow them: ``scene`` measures the start, the via-points and the targets by
inverse kinematics of the arm.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from experiments.humanoid_table3 import scene
from wbc.demonstrations import smooth_path
from wbc.promp import ProMP

DURATION = 2.0  # [s]
SAMPLE_RATE = 100.0  # [Hz]
AVOIDANCE = "avoidance"
NAMES = (*scene.PRIMITIVES, AVOIDANCE)
VIA_X = 0.245  # [m] the mid-time via-points' x
THROUGH_Z = 0.615  # [m] the library's mid-time height (through the wall: top 0.65)
THROUGH_SD = (0.02, 0.01, 0.02)  # [m] its spread in x, y, z
OVER_Z = 0.75  # [m] the avoidance primitive's height over the wall
OVER_Y = (-0.215, -0.125)  # [m] where it crosses: 4 and 5 cm either side of the wall ...
OVER_PHASES = (0.35, 0.65)  # ... at 35 % and 65 % of the movement
OVER_SD = 0.003  # [m]
AVOID_END_LO = np.array([0.22, -0.13, 0.58])  # [m]
AVOID_END_HI = np.array([0.32, -0.04, 0.72])  # [m]


def _path(
    waypoints: list[np.ndarray], phases: tuple[float, ...], duration: float
) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, round(duration * SAMPLE_RATE) + 1)
    x, _, _ = smooth_path(duration * np.array(phases), np.array(waypoints), t)
    return t, x


def demonstrations(primitive: str, n: int, rng: np.random.Generator) -> list[tuple]:
    """``n`` demonstrations ``(times (T,) [s], palm positions (T, 3) [m], context)`` of
    ``primitive`` (one of :data:`NAMES`)."""
    demos = []
    for _ in range(n):
        duration = DURATION * rng.uniform(0.95, 1.05)
        start = scene.START + rng.normal(0.0, 0.002, 3)
        if primitive == AVOIDANCE:
            end = rng.uniform(AVOID_END_LO, AVOID_END_HI)
            points = [start]
            for y in OVER_Y:
                points.append(np.array([VIA_X, y, OVER_Z]) + rng.normal(0.0, OVER_SD, 3))
            t, x = _path([*points, end], (0.0, *OVER_PHASES, 1.0), duration)
            demos.append((t, x, {"end": end}))
        else:
            obj = scene.sample_object(rng)
            end = scene.target(primitive, obj)
            via = np.array(
                [
                    VIA_X + rng.normal(0.0, THROUGH_SD[0]),
                    0.5 * (start[1] + obj[1]) + rng.normal(0.0, THROUGH_SD[1]),
                    THROUGH_Z + rng.normal(0.0, THROUGH_SD[2]),
                ]
            )
            t, x = _path([start, via, end], (0.0, 0.5, 1.0), duration)
            demos.append((t, x, {"object": obj, "target": end}))
    return demos


def learn(demos: list[tuple], n_basis: int) -> ProMP:
    """The task-space (palm position) ProMP of the demonstrations."""
    return ProMP.fit([(t, x) for t, x, _ in demos], n_basis=n_basis)


def folder_of(out: str | os.PathLike, seed: int, n_demos: int, n_basis: int) -> Path:
    """Where a library is cached: ``<out>/library/seed<s>_demos<n>_basis<b>``."""
    return Path(out) / "library" / f"seed{seed}_demos{n_demos}_basis{n_basis}"


def build_library(folder: Path, *, n_demos: int, n_basis: int, seed: int) -> dict[str, Path]:
    """Demonstrate and learn the four primitives (primitive ``i`` of :data:`NAMES` from the
    generator ``[seed, i]``); save each as ``<folder>/<name>.npz`` (atomically:
    :meth:`ProMP.save`). Files that exist are kept: the library is learned once, and
    adapting it to the wall never retrains it. Returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for i, name in enumerate(NAMES):
        path = folder / f"{name}.npz"
        if not path.exists():
            rng = np.random.default_rng([seed, i])
            learn(demonstrations(name, n_demos, rng), n_basis).save(path)
        paths[name] = path
    return paths


def load_library(folder: Path, *, n_demos: int, n_basis: int, seed: int) -> dict[str, ProMP]:
    """The four primitives, learned on first use (:func:`build_library`) and read after."""
    paths = build_library(folder, n_demos=n_demos, n_basis=n_basis, seed=seed)
    return {name: ProMP.load(path) for name, path in paths.items()}
