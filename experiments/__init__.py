"""Experiments that reproduce the paper's Sec. V (see docs/results.md)."""

import os

# Offscreen rendering without a display (Mesa EGL); must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
