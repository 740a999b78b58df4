"""wbc: task-priority whole-body control with probabilistic movement primitives.

Subpackages
-----------
wbc.promp    ProMPs: basis, learning, conditioning, the stochastic feedback controller.
wbc.solvers  Problem / Solution and the solvers (``bayesian``, ``qp``, ``nullspace``, ``damped``).
wbc.robots   Robot models (Pinocchio for the controller, MuJoCo for simulation).
wbc.errors   The exception hierarchy (every error the library raises derives from WbcError).
"""

from wbc.errors import WbcError

__version__ = "0.1.0"
__all__ = ["WbcError", "__version__"]
