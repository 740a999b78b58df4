"""Solvers for task-priority control, behind one interface.

A :class:`Problem` holds a prior over the joint accelerations ``qdd`` and an ordered list of
:class:`TaskTerm` s, each modelling ``xdd = J qdd + bias`` with a Gaussian target over
``xdd``. A solver, chosen by name, turns it into a :class:`Solution`::

    from wbc.solvers import Gaussian, TaskTerm, Problem, get_solver
    problem = Problem(Gaussian(mu_q, Sigma_q), [TaskTerm("ee", J, Jdot_qd, Gaussian(mu, S))])
    sol = get_solver("bayesian").solve(problem)      # sol.qdd (n,), sol.cov (n, n)

========== =======================================================================
name       what it computes
========== =======================================================================
bayesian   closed-form Bayesian combination (paper Sec. III), one-step or recursive
           (``A x = b`` limits held exactly; inequalities refused: use qp or hqp)
qp         the same objective as a QP with :class:`Limits` on any qpsolvers backend
hqp        strict hierarchy with the limits at every level: a lexicographic cascade of QPs
nullspace  strict null-space hierarchy, weighted by the prior covariance ``Σ_q``
damped     λI-regularised least squares on the task means ("standard approach")
========== =======================================================================

Everything is validated when it is built (``Gaussian``, ``TaskTerm``, ``Problem``), never in
``solve``. There is one constructor per type and it always checks, cheaply enough for a
control loop (one compiled pass over float64 arrays); a mis-shaped or non-finite input
raises a typed error from :mod:`wbc.errors` whoever built it.

Failures raise :class:`wbc.errors.SolverError` (or :class:`~wbc.errors.InfeasibleError`,
:class:`~wbc.errors.SolverTimeoutError`); a solver never returns an unchecked vector:
``bayesian``, ``qp`` and ``hqp`` (each of its levels) check every answer against its own
optimality conditions and raise with status ``"inaccurate"`` what they cannot answer to
tolerance (docs/solvers.md).

A Problem is over a decision vector of size n_x: ``qdd`` for a fixed base, ``x = (q̈, f)``
with contact forces for a floating one; :class:`Limits` carry its hard equalities
``A x = b`` (which ``bayesian`` holds exactly) beside ``G x <= h`` and bounds (which need
``qp`` or ``hqp``).
To add a solver, subclass :class:`Solver`, set ``name``, implement ``solve`` and decorate
the class with :func:`register_solver`.
"""

# Importing the solver modules registers them.
from wbc.solvers._bayesian import BayesianSolver
from wbc.solvers._damped import DampedSolver
from wbc.solvers._hqp import HQPSolver
from wbc.solvers._nullspace import NullspaceSolver
from wbc.solvers._qp import QPSolver, available_backends
from wbc.solvers._registry import Solver, available_solvers, get_solver, register_solver
from wbc.solvers._shares import weight_shares
from wbc.solvers._types import (
    Gaussian,
    Limits,
    Problem,
    Solution,
    TaskTerm,
    joint_limits,
    torque_limits,
)

__all__ = [
    "BayesianSolver",
    "DampedSolver",
    "Gaussian",
    "HQPSolver",
    "Limits",
    "NullspaceSolver",
    "Problem",
    "QPSolver",
    "Solution",
    "Solver",
    "TaskTerm",
    "available_backends",
    "available_solvers",
    "get_solver",
    "joint_limits",
    "register_solver",
    "torque_limits",
    "weight_shares",
]
