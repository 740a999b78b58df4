"""``qp``: the Bayesian objective as a quadratic program with limits (paper Sec. IV, math.md §5).

The objective is handed to the backend in one of three equivalent forms, the first whose
condition-number bound the backend can take (``KAPPA_MAX``):

``information``
    ``P = Σ_q⁻¹ + Jᵀ S⁻¹ J`` over ``qdd`` (the fast path). ``cond(P) ≤ ‖P‖_∞ ‖Σ_q‖_∞``, a
    bound that costs nothing more; where it is too large, ``cond(P)`` from its eigenvalues.
``whitened``
    ``qdd = μ_q + L_q z`` (``Σ_q = L_q L_qᵀ``): ``P = I + WᵀW`` with ``W = L_S⁻¹ J L_q`` over
    ``z``. ``cond(P) ≤ ‖P‖_∞`` (else its eigenvalues): well conditioned when near-exact tasks
    fix every joint.
``equality``
    ``(z, e)`` with ``P = I`` and the tasks as equalities ``J L_q z − L_S e = b − J μ_q``
    (``e`` the whitened task error): no inverse of a task covariance at all. Its condition is
    that of ``C = [J L_q, −L_S]`` squared (``C Cᵀ = S + J Σ_q Jᵀ``), from a QR of ``Cᵀ``.

``nullspace`` (first, where the limits have equality rows ``A x = b`` of full row rank)
    the rows eliminated exactly: ``x = x0 + W z`` with ``W = L_q Q₂`` (``Σ_q = L_q L_qᵀ``,
    ``Q₂`` the null space of ``A L_q`` from its Householder LQ), so that the prior term is
    ``|z|²`` and ``P = I + J_zᵀ S⁻¹ J_z``, ``J_z = J W``, over ``z`` (n − k,), with the
    inequalities as ``G W z ≤ h − G x0``: a smaller problem without equality rows (on the
    standing iCub, 41 variables instead of 59; DAQP's set-up with 18 equality rows cost
    more than the elimination). ``cond(P) ≤ ‖P‖_∞``.

Every answer is then checked: each limit row against its own scale, and the backend's
primal and dual variables against the optimality (KKT) conditions of the form it solved.
"""

from __future__ import annotations

import queue
import threading
import time
import warnings

import numpy as np
import qpsolvers
import scipy.linalg
import scipy.optimize
import scipy.sparse

from wbc._validation import as_positive
from wbc.errors import (
    InfeasibleError,
    InvalidInputError,
    NotPSDError,
    SolverError,
    SolverTimeoutError,
    UnknownNameError,
)
from wbc.solvers import _kernels, _stacked
from wbc.solvers._registry import Solver, register_solver
from wbc.solvers._types import Problem, Solution

#: Settings that make each backend converge to the accuracy the tests expect; the user's
#: ``backend_options`` override them. ``raise_error=False`` is OSQP's current default, made
#: explicit so that OSQP does not warn that it will change.
BACKEND_DEFAULTS: dict[str, dict] = {
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200_000, "raise_error": False},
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

#: The backend's own name for a per-solve time limit [s], where it has one. The other
#: backends run under a watchdog thread, except those in :data:`HOLDS_GIL`.
TIME_LIMIT_OPTION: dict[str, str] = {
    "daqp": "time_limit",
    "osqp": "time_limit",
    "clarabel": "time_limit",
    "highs": "time_limit",
    "scs": "time_limit_secs",
}

#: Backends without a time-limit option that hold Python's GIL while they solve (measured: a
#: second Python thread got 0 % (proxqp) and 7 % (piqp) of its time slices during their
#: solves; quadprog releases it). A watchdog thread could not stop them, so they run in the
#: caller's thread, and a solve past the limit raises when it returns.
HOLDS_GIL = ("proxqp", "piqp")

#: Largest condition-number bound of the Hessian (or, for the ``equality`` form, of the
#: equality rows' Gram matrix) handed to each backend: the backend's relative accuracy times
#: this bound stays below the 1e-6 the fuzz test demands (tests/test_solvers_fuzz.py).
#: Active-set and direct backends solve to rounding; interior-point ones to ~1e-10;
#: first-order ones (ADMM) to their ``eps`` of 1e-9, and slowly when ill conditioned.
KAPPA_MAX: dict[str, float] = {
    "daqp": 1e8,
    "quadprog": 1e8,
    "proxqp": 1e4,
    "piqp": 1e4,
    "clarabel": 1e4,
    "highs": 1e4,
    "osqp": 1e3,
    "scs": 1e3,
}
KAPPA_MAX_DEFAULT = 1e3

#: Backends that ``qpsolvers`` sends to its own inexact least-squares path when a problem has
#: no constraints; they get one vacuous row ``0 · qdd <= 1`` so that the backend solves it.
_NEEDS_A_ROW = ("clarabel", "scs", "qtqp", "mosek", "jaxopt_osqp")

#: Largest violation of a limit row accepted, relative to that row's own scale
#: ``‖G_i‖ ‖qdd‖ + |h_i|`` (for a bound ``‖qdd‖ + |bound_i|``).
FEASIBILITY_TOL = 1e-6

#: Largest relative residual of the KKT conditions (stationarity, dual feasibility,
#: complementarity) of the solved form accepted from a backend.
KKT_TOL = 1e-6


def available_backends() -> list[str]:
    """``qpsolvers`` backends installed here (any of them can be named as ``backend``)."""
    return sorted(qpsolvers.available_solvers)


def qp_objective(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Hessian ``P = Σ_q⁻¹ + Jᵀ S⁻¹ J`` and linear term ``q = −(Σ_q⁻¹ μ_q + Jᵀ S⁻¹ b)``.

    Raises NotPSDError when a covariance is not positive definite (it is inverted).
    """
    P, q, _ = _information(problem)
    return P, q


def _information(problem: Problem) -> tuple[np.ndarray, np.ndarray, float]:
    """``P``, ``q`` and the bound ``‖P‖_∞ ‖Σ_q‖_∞`` on the condition number of ``P``."""
    p = problem
    bad, P, q, kappa = _kernels.information_form_sparse(p.mu_q, p.Sq, p.J, p.b, p.S, p.offsets)
    if bad != -1:
        name = "problem.prior.cov" if bad == -2 else f"problem.tasks[{bad}].target.cov"
        raise NotPSDError(name, "must be positive definite for solver 'qp'")
    return P, q, kappa


@register_solver
class QPSolver(Solver):
    """Minimise the Bayesian objective subject to the problem's :class:`Limits`.

    ``½ (qdd − μ_q)ᵀ Σ_q⁻¹ (qdd − μ_q) + ½ Σ_i (J_i qdd − b_i)ᵀ Σ_i⁻¹ (J_i qdd − b_i)``;
    without limits its minimiser is the ``bayesian`` mean. Covariances must be positive
    definite (the objective has their inverses). The form handed to the backend is chosen per
    problem (module docstring; ``info["form"]``), and every answer is checked.

    Parameters
    ----------
    backend : str
        Any installed ``qpsolvers`` backend (:func:`available_backends`); default ``daqp``.
    backend_options : dict, optional
        Settings passed to the backend (they override :data:`BACKEND_DEFAULTS`). Options that
        ``get_solver`` does not know are collected here too.
    eliminate_equalities : bool
        Solve problems with equality rows in the ``nullspace`` form where it applies
        (default True; module docstring); False hands the rows to the backend.
    time_limit : float or None
        Longest a solve may take [s] (default 1.0); None for no limit. Passed as the
        backend's own option where it has one (:data:`TIME_LIMIT_OPTION`); the backends that
        hold Python's GIL while they solve (:data:`HOLDS_GIL`: proxqp, piqp) are timed and
        raise when they return; the others (quadprog, ...) run in a watchdog thread (about
        12 µs per solve on this project's machine) that gives up at the limit (the backend
        finishes in the background). A solve past its limit raises
        :class:`~wbc.errors.SolverTimeoutError`.

    Raises
    ------
    InfeasibleError
        The limits cannot all be met (checked by a linear program when the backend fails).
    SolverTimeoutError
        The solve ran past ``time_limit`` (``.elapsed``, ``.time_limit`` [s]).
    SolverError
        The backend failed otherwise; or its point violates a limit row beyond
        :data:`FEASIBILITY_TOL` of that row's scale, or the KKT conditions beyond
        :data:`KKT_TOL`; or no form is conditioned well enough for the backend
        (status ``"inaccurate"``).
    """

    name = "qp"
    supports_limits = True

    def __init__(
        self,
        backend: str = "daqp",
        backend_options: dict | None = None,
        time_limit: float | None = 1.0,
        eliminate_equalities: bool = True,
    ):
        if not isinstance(backend, str) or backend not in qpsolvers.available_solvers:
            raise UnknownNameError(
                "backend",
                str(backend),
                qpsolvers.available_solvers,
                hint="install the backend's PyPI package to add it (see qpsolvers)",
            )
        if backend_options is not None and not isinstance(backend_options, dict):
            raise InvalidInputError(
                "backend_options", f"expected a dict, got {type(backend_options).__name__}"
            )
        if not isinstance(eliminate_equalities, bool | np.bool_):
            raise InvalidInputError(
                "eliminate_equalities", f"expected True or False, got {eliminate_equalities!r}"
            )
        self.eliminate_equalities = bool(eliminate_equalities)
        self.backend = backend
        self.backend_options = dict(backend_options or {})
        self.time_limit = None if time_limit is None else as_positive("time_limit", time_limit)
        self._kwargs = {**BACKEND_DEFAULTS.get(backend, {}), **self.backend_options}
        key = TIME_LIMIT_OPTION.get(backend)
        self._watchdog = self.time_limit is not None and key is None and backend not in HOLDS_GIL
        if self.time_limit is not None and key is not None:
            self._kwargs.setdefault(key, self.time_limit)
        self._sparse = backend not in qpsolvers.dense_solvers
        self._kappa_max = KAPPA_MAX.get(backend, KAPPA_MAX_DEFAULT)
        self._worker: _Worker | None = None

    @classmethod
    def is_available(cls) -> bool:
        return bool(qpsolvers.available_solvers)

    # --- the three forms ----------------------------------------------------------------------

    def _form(self, problem: Problem) -> _Form:
        """The first form whose condition bound is within the backend's ``KAPPA_MAX``."""
        p = problem
        lim = p.limits
        if self.eliminate_equalities and lim is not None and lim.A is not None and lim.A.size:
            form = self._nullspace_form(p)
            if form is not None:
                return form
        P, q, kappa = _information(p)
        bounds = {}
        rows = _limit_rows(p)
        if kappa > self._kappa_max:  # the cheap bound is loose: the condition number itself
            kappa = _cond_spd(P)
        bounds["information"] = kappa
        if kappa <= self._kappa_max:
            return _Form("information", P, q, rows, None, None, p.n, kappa)
        Lq = _stacked.cholesky_lower(p.Sq)
        LS = _stacked.task_factor(p, definite=True)
        if Lq is None or LS is None:  # positive definite by qp_objective, lost in rounding
            raise _inaccurate(self, p, "a covariance factor failed", bounds)
        m = p.J.shape[0]
        with np.errstate(all="ignore"):
            W = _stacked._solve_tri(LS, p.J @ Lq, lower=True, check_finite=False)
            c = _stacked._solve_tri(LS, p.b - p.J @ p.mu_q, lower=True, check_finite=False)
            Pz = np.eye(p.n) + W.T @ W
            kappa = float(np.max(np.abs(Pz).sum(axis=1)))  # λ_min(Pz) >= 1
            if kappa > self._kappa_max:
                kappa = _cond_spd(Pz)
        bounds["whitened"] = kappa
        if kappa <= self._kappa_max:
            return _Form("whitened", Pz, -(W.T @ c), rows, None, Lq, p.n, kappa)
        C = np.concatenate([p.J @ Lq, -LS], axis=1)  # (M, n+M)
        sv = np.linalg.svd(C, compute_uv=False)
        kappa = float((sv[0] / sv[-1]) ** 2) if sv[-1] > 0 else np.inf
        bounds["equality"] = kappa
        if kappa <= self._kappa_max:
            eq = (C, p.b - p.J @ p.mu_q)
            return _Form("equality", np.eye(p.n + m), np.zeros(p.n + m), rows, eq, Lq, p.n, kappa)
        raise _inaccurate(
            self,
            p,
            f"every form is too ill-conditioned for backend {self.backend!r} "
            f"(KAPPA_MAX {self._kappa_max:g})",
            bounds,
        )

    def _nullspace_form(self, p: Problem) -> _Form | None:
        """The ``nullspace`` form (module docstring), or None where it does not apply: rows
        that are dependent (the rank-revealing paths of the other forms take them), a
        covariance that is not positive definite (the ``information`` form raises the typed
        error), a condition bound above ``KAPPA_MAX``."""
        lim = p.limits
        A = np.ascontiguousarray(lim.A, dtype=float)
        bA = np.ascontiguousarray(lim.b, dtype=float)
        G, h, _, _, lb, ub = _limit_rows(p)
        S = p.S
        d = np.diag(S)
        if np.count_nonzero(S) == np.count_nonzero(d) and (d > 0.0).all():  # one kernel
            Gk = np.zeros((0, p.n)) if G is None else np.ascontiguousarray(G, dtype=float)
            hk = _EMPTY_V if G is None else np.ascontiguousarray(h, dtype=float)
            status, x0, W, P, q, kappa, Gz, hz = _kernels.eq_qp_form(
                p.mu_q, p.Sq, A, bA, p.J, p.b, np.ascontiguousarray(d), Gk, hk
            )
            if status != _kernels.OK or not kappa <= self._kappa_max:
                return None
            Gs = [] if G is None else [Gz]
            hs = [] if G is None else [hz]
            return self._nullspace_rows(P, q, Gs, hs, lb, ub, x0, W, p.n, kappa)
        status, x0, W = _kernels.eq_basis(p.mu_q, p.Sq, A, bA)
        if status != _kernels.OK:
            return None
        nz = W.shape[1]
        Jz = p.J @ W  # (M, nz)
        r = p.b - p.J @ x0
        LS = _stacked.task_factor(p, definite=True)
        if LS is None:
            return None
        X = scipy.linalg.cho_solve((LS, True), Jz, check_finite=False)
        P = Jz.T @ X
        P = 0.5 * (P + P.T)
        P[np.diag_indices(nz)] += 1.0
        q = -(X.T @ r)
        kappa = float(np.max(np.abs(P).sum(axis=1), initial=1.0))  # λ_min(P) >= 1
        if not kappa <= self._kappa_max:
            return None
        Gs = [] if G is None else [G @ W]
        hs = [] if G is None else [h - G @ x0]
        return self._nullspace_rows(P, q, Gs, hs, lb, ub, x0, W, p.n, kappa)

    @staticmethod
    def _nullspace_rows(P, q, Gs, hs, lb, ub, x0, W, n, kappa) -> _Form:
        """The ``nullspace`` form with the rows ``Gs``/``hs`` in z and the bounds on x."""
        for bound, sign in ((ub, 1.0), (lb, -1.0)):  # bounds on x are rows in z
            if bound is not None:
                Gs.append(sign * W)
                hs.append(sign * (bound - x0))
        rows = (
            (Gs[0] if len(Gs) == 1 else np.concatenate(Gs)) if Gs else None,
            (hs[0] if len(hs) == 1 else np.concatenate(hs)) if hs else None,
            None,
            None,
            None,
            None,
        )
        return _NullSpaceForm(P, q, rows, x0, W, n, kappa)

    def _qp(self, form: _Form, problem: Problem) -> qpsolvers.Problem:
        """The qpsolvers problem of ``form`` (dense, or CSC for the sparse backends)."""
        P, q = form.P, form.q
        G, h, A, b, lb, ub = form.rows_in_form(problem)
        if G is None and A is None and lb is None and ub is None and self.backend in _NEEDS_A_ROW:
            G, h = np.zeros((1, q.shape[0])), np.ones(1)
        form.solved = (P, q, G, h, A, b, lb, ub)
        if self._sparse:
            P = scipy.sparse.csc_matrix(P)
            G = scipy.sparse.csc_matrix(G) if G is not None else None
            A = scipy.sparse.csc_matrix(A) if A is not None else None
        return qpsolvers.Problem(P, q, G, h, A, b, lb, ub)

    def _qp_problem(self, P, q, G=None, h=None, A=None, b=None, lb=None, ub=None):
        """A qpsolvers problem from dense arrays (CSC for the sparse backends)."""
        if self._sparse:
            P = scipy.sparse.csc_matrix(P)
            G = scipy.sparse.csc_matrix(G) if G is not None else None
            A = scipy.sparse.csc_matrix(A) if A is not None else None
        return qpsolvers.Problem(P, q, G, h, A, b, lb, ub)

    # --- the solve ----------------------------------------------------------------------------

    def _call(self, qp: qpsolvers.Problem, problem: Problem, limit: float | None = None):
        """Run the backend under the time limit (``limit`` [s], when given, replaces
        ``time_limit`` for this call: what is left of a longer budget); returns (result,
        clean status, elapsed [s])."""
        t0 = time.perf_counter()
        kwargs = self._kwargs
        if limit is None:
            limit = self.time_limit
        elif limit != self.time_limit and self.time_limit is not None:
            key = TIME_LIMIT_OPTION.get(self.backend)
            if key is not None and key not in self.backend_options:
                kwargs = {**kwargs, key: limit}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                if self._watchdog:
                    res = self._watched(qp, problem, t0, limit)
                else:
                    res = qpsolvers.solve_problem(qp, solver=self.backend, **kwargs)
            except SolverError:
                raise
            except Exception as exc:  # backends raise their own types
                raise SolverError(
                    f"qp[{self.backend}]: the backend raised {type(exc).__name__}: {exc}",
                    problem=problem,
                    status="error",
                    backend=self.backend,
                ) from exc
        elapsed = time.perf_counter() - t0
        # the backend's own messages (its exit status), not deprecation notices of a library
        msgs = [
            str(w.message)
            for w in caught
            if not issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning))
        ]
        status = "; ".join(msgs) or ("found" if res.found else "not found")
        if limit is not None and elapsed > limit:
            raise SolverTimeoutError(
                f"qp[{self.backend}]: the solve took {elapsed:.3g} s, past its time limit of "
                f"{limit:g} s (backend: {status})",
                problem=problem,
                backend=self.backend,
                elapsed=elapsed,
                time_limit=limit,
            )
        return res, status, elapsed

    def _watched(self, qp: qpsolvers.Problem, problem: Problem, t0: float, limit: float):
        if self._worker is None or self._worker.busy:
            self._worker = _Worker()
        ok, value = self._worker.run(
            lambda: qpsolvers.solve_problem(qp, solver=self.backend, **self._kwargs),
            limit,
        )
        if not ok and value is _TIMED_OUT:
            elapsed = time.perf_counter() - t0
            self._worker = None  # abandoned: it finishes in the background
            raise SolverTimeoutError(
                f"qp[{self.backend}]: no answer after {elapsed:.3g} s, past its time limit of "
                f"{limit:g} s (watchdog; the backend was abandoned)",
                problem=problem,
                backend=self.backend,
                elapsed=elapsed,
                time_limit=limit,
            )
        if not ok:
            raise value
        return value

    def solve(self, problem: Problem) -> Solution:
        form = self._form(problem)
        res, status, elapsed = self._call(self._qp(form, problem), problem)
        w = res.x
        if not res.found or w is None or not np.all(np.isfinite(w)):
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
                status="not found",
                backend=self.backend,
            )
        w = np.asarray(w, dtype=float)
        x = form.to_qdd(problem, w)
        info = {
            "backend": self.backend,
            "form": form.name,
            "condition_bound": form.kappa,
            "solve_time": elapsed,
        }
        if problem.limits is not None:
            viol = limit_violations(problem.limits, x)
            info["limit_violation"] = viol
            if viol > FEASIBILITY_TOL:
                if not _limits_feasible(problem):
                    raise InfeasibleError(
                        f"qp[{self.backend}]: the limits are infeasible (the backend returned "
                        f"a point outside them by {viol:.3g} of a row's scale)",
                        problem=problem,
                        status="infeasible",
                        backend=self.backend,
                    )
                raise SolverError(
                    f"qp[{self.backend}]: the returned point violates a limit row by {viol:.3g} "
                    f"of that row's scale (tolerance {FEASIBILITY_TOL:g})",
                    problem=problem,
                    status="inaccurate",
                    backend=self.backend,
                )
        kkt = kkt_residuals(form.solved, res, w)
        info["kkt"] = kkt
        worst = max(kkt.values())
        if not worst <= KKT_TOL:
            raise SolverError(
                f"qp[{self.backend}]: the returned point fails the optimality conditions of its "
                f"{form.name} form ({', '.join(f'{k} {v:.2g}' for k, v in kkt.items())}; "
                f"tolerance {KKT_TOL:g})",
                problem=problem,
                status="inaccurate",
                backend=self.backend,
            )
        return Solution(x, None, "optimal", info)


class _Form:
    """One form of the QP: Hessian ``P``, linear term ``q``, the limits (rows in ``qdd``),
    extra equality rows (the ``equality`` form's tasks), ``L_q`` (None: variables are
    ``qdd``) and the condition bound ``kappa``."""

    __slots__ = ("L", "P", "eq", "kappa", "n", "name", "q", "rows", "solved")

    def __init__(self, name, P, q, rows, eq, L, n, kappa):
        self.name, self.P, self.q, self.rows, self.eq = name, P, q, rows, eq
        self.L, self.n, self.kappa = L, n, kappa
        self.solved = None

    def rows_in_form(self, problem: Problem):
        """(G, h, A, b, lb, ub) in the form's variables."""
        G, h, A, b, lb, ub = self.rows
        if self.L is None:
            return G, h, A, b, lb, ub
        mu, L = problem.mu_q, self.L
        # bounds on qdd = μ + L z are general rows in z
        extra_G, extra_h = [], []
        for bound, sign in ((ub, 1.0), (lb, -1.0)):
            if bound is not None:
                extra_G.append(sign * L)
                extra_h.append(sign * (bound - mu))
        Gs = ([G @ L] if G is not None else []) + extra_G
        hs = ([h - G @ mu] if G is not None else []) + extra_h
        Gz = np.concatenate(Gs) if Gs else None
        hz = np.concatenate(hs) if hs else None
        Az = A @ L if A is not None else None
        bz = b - A @ mu if A is not None else None
        if self.eq is not None:  # (z, e): pad the rows with zeros for e, add the task rows
            m = self.eq[0].shape[0]
            if Gz is not None:
                Gz = np.concatenate([Gz, np.zeros((Gz.shape[0], m))], axis=1)
            Ce, re = self.eq
            if Az is not None:
                Az = np.concatenate([np.concatenate([Az, np.zeros((Az.shape[0], m))], 1), Ce])
                bz = np.concatenate([bz, re])
            else:
                Az, bz = Ce, re
        return Gz, hz, Az, bz, None, None

    def to_qdd(self, problem: Problem, w: np.ndarray) -> np.ndarray:
        if self.L is None:
            return w
        return problem.mu_q + self.L @ w[: self.n]


class _NullSpaceForm(_Form):
    """The ``nullspace`` form: variables ``z`` (n − k,), ``qdd = x0 + W z``; its rows are
    already in ``z``."""

    __slots__ = ("W", "x0")

    def __init__(self, P, q, rows, x0, W, n, kappa):
        super().__init__("nullspace", P, q, rows, None, None, n, kappa)
        self.x0, self.W = x0, W

    def to_qdd(self, problem: Problem, w: np.ndarray) -> np.ndarray:
        return self.x0 + self.W @ w


def _limit_rows(problem: Problem):
    """The limits as (G, h, A, b, lb, ub): bounds that are finite everywhere stay bounds,
    partly finite ones become rows (backends differ on inf)."""
    lim = problem.limits
    if lim is None:
        return None, None, None, None, None, None
    G, h, A, b = lim.G, lim.h, lim.A, lim.b
    lb = ub = None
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
        elif fin.any():
            rows.append(sign * np.eye(problem.n)[fin])
            rhs.append(sign * bound[fin])
    if rows:
        G = np.concatenate(([G] if G is not None else []) + rows)
        h = np.concatenate(([h] if h is not None else []) + rhs)
    return G, h, A, b, lb, ub


def limit_violations(limits, qdd: np.ndarray) -> float:
    """Largest violation of a limit row by ``qdd``, relative to that row's own scale.

    A row ``G_i qdd <= h_i`` is measured against ``‖G_i‖ ‖qdd‖ + |h_i|``, an equality row the
    same way, a bound ``qdd_j <= u_j`` against ``‖qdd‖ + |u_j|``: a violation is small or not
    compared with the numbers that row is made of, not with the largest limit elsewhere.
    Returns 0 when every row holds, inf for a violated row of zero scale.
    """
    x = np.ascontiguousarray(qdd, dtype=float)
    n = x.shape[0]
    lo = _EMPTY_V if limits.qdd_min is None else np.ascontiguousarray(limits.qdd_min)
    hi = _EMPTY_V if limits.qdd_max is None else np.ascontiguousarray(limits.qdd_max)
    G, h = _rows_or_empty(limits.G, limits.h, n)
    A, b = _rows_or_empty(limits.A, limits.b, n)
    return float(_kernels.limit_violation(lo, hi, G, h, A, b, x))


_EMPTY_V = np.zeros(0)


def _rows_or_empty(M, v, n):
    if M is None:
        return np.zeros((0, n)), _EMPTY_V
    return np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(v, dtype=float)


def kkt_residuals(solved, res, w: np.ndarray) -> dict[str, float]:
    """Relative KKT residuals of the form solved, from the backend's primal and dual variables.

    ``stationarity``: ``‖P w + q + Gᵀ z + Aᵀ y + z_box‖_∞`` over the largest of those terms;
    ``primal``: the largest violation of a row of the form (``limit_violations``' scale);
    ``dual``: the most negative inequality multiplier ``z_i ‖G_i‖`` (or a bound multiplier of
    the wrong sign) over the stationarity scale; ``complementarity``: per inequality row, its
    relative slack times its relative multiplier (a row with a multiplier must be tight), the
    largest over the rows. A dual the backend did not return counts as zero (the
    stationarity residual then shows what it would have had to balance).
    """
    P, q, G, h, A, b, lb, ub = solved
    n = w.shape[0]
    G, h = _rows_or_empty(G, h, n)
    A, b = _rows_or_empty(A, b, n)

    def dual(v, k):
        if k == 0 or v is None or len(v) != k:
            return np.zeros(k)
        return np.ascontiguousarray(v, dtype=float)

    z = dual(res.z, G.shape[0])
    y = dual(res.y, A.shape[0])
    boxed = lb is not None or ub is not None
    zb = dual(res.z_box, n if boxed else 0)
    lo = _EMPTY_V if lb is None else np.ascontiguousarray(lb, dtype=float)
    hi = _EMPTY_V if ub is None else np.ascontiguousarray(ub, dtype=float)
    st, primal, du, comp = _kernels.kkt(
        np.ascontiguousarray(P), np.ascontiguousarray(q), G, h, A, b, lo, hi, w, z, y, zb
    )
    return {"stationarity": st, "primal": primal, "dual": du, "complementarity": comp}


def _cond_spd(P: np.ndarray) -> float:
    """2-norm condition number of a symmetric positive definite matrix (inf if it is not)."""
    if not np.all(np.isfinite(P)):
        return np.inf
    w = np.linalg.eigvalsh(P)
    return float(w[-1] / w[0]) if w[0] > 0 else np.inf


def _inaccurate(solver: QPSolver, problem: Problem, why: str, bounds: dict) -> SolverError:
    detail = ", ".join(f"{k} {v:.2g}" for k, v in bounds.items())
    return SolverError(
        f"qp[{solver.backend}]: {why} (condition bounds: {detail})",
        problem=problem,
        status="inaccurate",
        backend=solver.backend,
    )


_TIMED_OUT = object()


class _Worker:
    """A daemon thread that runs one call at a time, for backends without a time limit."""

    def __init__(self):
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self.busy = False
        threading.Thread(target=self._loop, daemon=True, name="wbc-qp-watchdog").start()

    def _loop(self):
        while True:
            fn, box, done = self._jobs.get()
            try:
                box.append((True, fn()))
            except BaseException as exc:  # handed back to the caller
                box.append((False, exc))
            done.set()
            fn = box = done = None  # hold nothing between calls

    def run(self, fn, timeout: float):
        box: list = []
        done = threading.Event()
        self.busy = True
        self._jobs.put((fn, box, done))
        if not done.wait(timeout):
            return False, _TIMED_OUT
        self.busy = False
        return box[0]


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
