"""``qp``: the Bayesian objective as a quadratic program with limits (paper Sec. IV, math.md §5)."""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
import scipy.optimize
import scipy.sparse

from wbc.errors import InfeasibleError, NotPSDError, SolverError, UnknownNameError
from wbc.solvers import _kernels
from wbc.solvers._registry import Solver, register_solver
from wbc.solvers._types import Problem, Solution

#: Settings that make each backend converge to the accuracy the tests expect; the user's
#: ``backend_options`` override them.
BACKEND_DEFAULTS: dict[str, dict] = {
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200_000},
    "scs": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "proxqp": {"eps_abs": 1e-10},
    "piqp": {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "eps_duality_gap_abs": 1e-10,
        "eps_duality_gap_rel": 1e-10,
    },
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
}

#: Backends that ``qpsolvers`` sends to its own inexact least-squares path when a problem has
#: no constraints; they get one vacuous row ``0 · qdd <= 1`` so that the backend solves it.
_NEEDS_A_ROW = ("clarabel", "scs", "qtqp", "mosek", "jaxopt_osqp")

#: Largest limit violation accepted from a backend, relative to ``1 + |h|``.
FEASIBILITY_TOL = 1e-6


def available_backends() -> list[str]:
    """``qpsolvers`` backends installed here (any of them can be named as ``backend``)."""
    return sorted(qpsolvers.available_solvers)


def qp_objective(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Hessian ``P = Σ_q⁻¹ + Jᵀ S⁻¹ J`` and linear term ``q = −(Σ_q⁻¹ μ_q + Jᵀ S⁻¹ b)``.

    Raises NotPSDError when a covariance is not positive definite (it is inverted).
    """
    p = problem
    bad, P, q = _kernels.information_form(p.mu_q, p.Sq, p.J, p.b, p.S, p.offsets)
    if bad != -1:
        name = "problem.prior.cov" if bad == -2 else f"problem.tasks[{bad}].target.cov"
        raise NotPSDError(name, "must be positive definite for solver 'qp'")
    return P, q


@register_solver
class QPSolver(Solver):
    """Minimise the Bayesian objective subject to the problem's :class:`Limits`.

    ``½ (qdd − μ_q)ᵀ Σ_q⁻¹ (qdd − μ_q) + ½ Σ_i (J_i qdd − b_i)ᵀ Σ_i⁻¹ (J_i qdd − b_i)``;
    without limits its minimiser is the ``bayesian`` mean. Covariances must be positive
    definite (they are inverted).

    Parameters
    ----------
    backend : str
        Any installed ``qpsolvers`` backend (:func:`available_backends`); default ``daqp``.
    backend_options : dict, optional
        Settings passed to the backend (they override :data:`BACKEND_DEFAULTS`). Options that
        ``get_solver`` does not know are collected here too.

    Raises
    ------
    InfeasibleError
        The limits cannot all be met (checked by a linear program when the backend fails).
    SolverError
        The backend failed otherwise, or returned a point that violates the limits.
    """

    name = "qp"
    supports_limits = True

    def __init__(self, backend: str = "daqp", backend_options: dict | None = None):
        if not isinstance(backend, str) or backend not in qpsolvers.available_solvers:
            raise UnknownNameError(
                "backend",
                str(backend),
                qpsolvers.available_solvers,
                hint="install the backend's PyPI package to add it (see qpsolvers)",
            )
        self.backend = backend
        self.backend_options = dict(backend_options or {})
        self._kwargs = {**BACKEND_DEFAULTS.get(backend, {}), **self.backend_options}
        self._sparse = backend not in qpsolvers.dense_solvers

    @classmethod
    def is_available(cls) -> bool:
        return bool(qpsolvers.available_solvers)

    def _qp(self, problem: Problem) -> qpsolvers.Problem:
        P, q = qp_objective(problem)
        G = h = A = b = lb = ub = None
        lim = problem.limits
        if lim is not None:
            G, h, A, b = lim.G, lim.h, lim.A, lim.b
            rows, rhs = [], []
            for bound, sign in ((lim.qdd_max, 1.0), (lim.qdd_min, -1.0)):
                if bound is None:
                    continue
                fin = np.isfinite(bound)
                if fin.all():
                    if sign > 0:
                        ub = bound
                    else:
                        lb = bound
                elif fin.any():  # finite entries only, as rows (backends differ on inf)
                    rows.append(sign * np.eye(problem.n)[fin])
                    rhs.append(sign * bound[fin])
            if rows:
                G = np.concatenate(([G] if G is not None else []) + rows)
                h = np.concatenate(([h] if h is not None else []) + rhs)
        if G is None and A is None and lb is None and ub is None and self.backend in _NEEDS_A_ROW:
            G, h = np.zeros((1, problem.n)), np.ones(1)
        if self._sparse:
            P = scipy.sparse.csc_matrix(P)
            G = scipy.sparse.csc_matrix(G) if G is not None else None
            A = scipy.sparse.csc_matrix(A) if A is not None else None
        return qpsolvers.Problem(P, q, G, h, A, b, lb, ub)

    def solve(self, problem: Problem) -> Solution:
        qp = self._qp(problem)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                res = qpsolvers.solve_problem(qp, solver=self.backend, **self._kwargs)
            except Exception as exc:  # backends raise their own types
                raise SolverError(
                    f"qp[{self.backend}]: the backend raised {type(exc).__name__}: {exc}",
                    problem=problem,
                    status="error",
                    backend=self.backend,
                ) from exc
        status = "; ".join(str(w.message) for w in caught) or (
            "found" if res.found else "not found"
        )
        x = res.x
        if not res.found or x is None or not np.all(np.isfinite(x)):
            if problem.limits is not None and not _limits_feasible(problem):
                raise InfeasibleError(
                    f"qp[{self.backend}]: the limits are infeasible (backend: {status})",
                    problem=problem,
                    status="infeasible",
                    backend=self.backend,
                )
            raise SolverError(
                f"qp[{self.backend}]: no solution ({status})",
                problem=problem,
                status=status,
                backend=self.backend,
            )
        info = {"backend": self.backend}
        if problem.limits is not None:
            viol = problem.limits.violation(x)
            scale = 1.0 + max(
                float(np.max(np.abs(v), initial=0.0))
                for v in (
                    problem.limits.h if problem.limits.h is not None else [0.0],
                    problem.limits.b if problem.limits.b is not None else [0.0],
                )
            )
            info["limit_violation"] = viol
            if viol > FEASIBILITY_TOL * scale:
                raise SolverError(
                    f"qp[{self.backend}]: the returned point violates the limits by {viol:.3g}",
                    problem=problem,
                    status="inaccurate",
                    backend=self.backend,
                )
        return Solution(np.asarray(x, dtype=float), None, "optimal", info)


def _limits_feasible(problem: Problem) -> bool:
    """Whether some qdd meets all the limits (a phase-one linear program)."""
    lim = problem.limits
    bounds = [
        (
            None if lo is None or not np.isfinite(lo) else lo,
            None if hi is None or not np.isfinite(hi) else hi,
        )
        for lo, hi in zip(
            lim.qdd_min if lim.qdd_min is not None else [None] * problem.n,
            lim.qdd_max if lim.qdd_max is not None else [None] * problem.n,
        )
    ]
    res = scipy.optimize.linprog(
        np.zeros(problem.n),
        A_ub=lim.G,
        b_ub=lim.h,
        A_eq=lim.A,
        b_eq=lim.b,
        bounds=bounds,
        method="highs",
    )
    return res.status == 0
