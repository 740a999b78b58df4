"""wbc: task-priority whole-body control with probabilistic movement primitives.

Subpackages
-----------
wbc.promp    ProMPs: basis, learning, conditioning, the stochastic feedback controller.
wbc.solvers  Problem / Solution and the solvers (``bayesian``, ``qp``, ``nullspace``, ``damped``).
wbc.robots   Robot models (Pinocchio for the controller, MuJoCo for simulation).
wbc.tasks    What a task contributes at one instant (ProMP tasks, attractors, posture, priors).
wbc.control  The control loop (Controller, simulate) and its record (Rollout).
wbc.viz      Frames of a recorded rollout (MuJoCo's renderer), MP4 videos, frame grids.
wbc.demonstrations  The demonstration expert for simulated robots (paths + inverse kinematics).
wbc.errors   The exception hierarchy (every error the library raises derives from WbcError).
"""

import os

# Offscreen rendering without a display (Mesa EGL) unless the user chose a backend; MuJoCo
# reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from wbc.errors import WbcError

__version__ = "0.1.0"
__all__ = ["WbcError", "__version__"]
