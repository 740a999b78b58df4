"""``hqp``: a strict hierarchical QP, a lexicographic cascade of QPs on ``qpsolvers``.

The levels, highest first (the strict baseline of TSID and OpenSoT, here with the hard limits
as its top level):

0. the hard limits of the problem: bounds, ``G x <= h``, ``A x = b``;
1. … k. each task in the order of the problem (first = highest priority): its whitened
   residual ``½ |L_i⁻¹ (J_i x − b_i)|²`` (``Σ_i = L_i L_iᵀ``, the task's target covariance
   weighting its own rows) is minimised subject to every level above;
k+1. the prior: ``½ |L_q⁻¹ (x − μ_q)|²``, which makes the answer unique.

Every level is solved over the whitened variable ``z`` (``x = μ_q + L_q z``), so the last
level's Hessian is ``I``. A least-squares level leaves ``J_i x`` unique over the feasible set
of the levels above (its objective is strictly convex in ``J_i x``), so fixing it is exact:
the lower levels keep ``V_iᵀ z`` (``V_i`` an orthonormal basis of the row space of
``L_i⁻¹ J_i L_q``) within a band of ``tol (1 + |z_i*|)`` of its value at that level's
answer, the slack that keeps round-off from making the next level infeasible.
The task levels have semi-definite Hessians: daqp solves them by its proximal-point
iterations (``eps_prox``); backends that need a definite Hessian (quadprog) are refused.
"""

from __future__ import annotations

import time

import numpy as np
import qpsolvers

from wbc._validation import as_fraction, as_positive
from wbc.errors import (
    InfeasibleError,
    InvalidInputError,
    NotPSDError,
    SolverError,
    SolverTimeoutError,
    UnknownNameError,
)
from wbc.solvers import _stacked
from wbc.solvers._equalities import Equalities
from wbc.solvers._qp import (
    _NEEDS_A_ROW,
    FEASIBILITY_TOL,
    KKT_TOL,
    QPSolver,
    _limits_feasible,
    kkt_residuals,
    limit_violations,
)
from wbc.solvers._registry import Solver, register_solver
from wbc.solvers._types import Problem, Solution

#: Backends that need a positive definite Hessian: the task levels' are semi-definite.
NEEDS_DEFINITE = ("quadprog", "qpswift")

#: daqp settings for the semi-definite task levels (proximal-point iterations, tolerances
#: well below the band) and for the definite prior level; the user's ``backend_options``
#: override them. Measured on random levels (n 30, 3–25 rows, 20 rows and box limits):
#: ``J x*`` within 1e-10 of a clarabel reference at 1e-12.
DAQP_TASK_LEVEL = {"eps_prox": 1e-2, "eta_prox": 1e-12, "primal_tol": 1e-10, "iter_limit": 10_000}
DAQP_PRIOR_LEVEL = {"primal_tol": 1e-10}

#: Default relative width of the bands that hold a level's task rows for the levels below,
#: per backend: each backend must solve a level to well within it. Measured on random
#: problems with limits (n 5–30, up to five tasks; tests/test_hqp.py): daqp and piqp answer
#: every level at 1e-9; clarabel fails a level in 5 of 8 problems at 1e-9 and 1 of 8 at
#: 1e-8, none at 1e-7; osqp and highs fail some levels at any width down to 1e-6; proxqp
#: finds no point in bands narrower than 1e-4. Failures are typed errors, never an answer.
BAND_TOL: dict[str, float] = {"daqp": 1e-9, "piqp": 1e-9, "clarabel": 1e-7}
BAND_TOL_DEFAULT = 1e-6

#: Singular values of a level's whitened rows below this fraction of its largest are
#: directions the task does not set (rank deficiency): they get no band.
RANK_RTOL = 1e-10


@register_solver
class HQPSolver(Solver):
    """A strict hierarchy with inequalities at every level (module docstring).

    The hard limits are level 0; each task, in the order of the problem, is a level below
    them, met as well as the levels above allow (its residual whitened by its covariance);
    the prior is the last level. Per-task inequality rows are not part of the ``TaskTerm``
    contract: inequalities are the problem's :class:`Limits`, all at level 0.

    Parameters
    ----------
    backend : str
        Any installed ``qpsolvers`` backend that takes a semi-definite Hessian; default
        ``daqp``.
    backend_options : dict, optional
        Settings for the backend, over :data:`DAQP_TASK_LEVEL` / :data:`DAQP_PRIOR_LEVEL`
        (daqp) or ``_qp.BACKEND_DEFAULTS``.
    time_limit : float or None
        Longest the whole cascade may take [s] (default 1.0): each level's backend call gets
        what is left (the machinery of ``qp``); None for no limit.
    tol : float in (0, 1), optional
        Relative width of the band that holds each level's task rows for the levels below
        (default per backend, :data:`BAND_TOL`: 1e-9 for daqp): a lower level can move a
        higher one's task rows, in whitened units, by at most ``tol (1 + |z*|)`` along each
        direction it sets (its whitened residual by at most that times ``‖L_i⁻¹ J_i L_q‖``).

    Raises
    ------
    NotPSDError
        The prior covariance or a task covariance is not positive definite (both are
        factored).
    InfeasibleError
        The hard limits (level 0) cannot all hold.
    SolverTimeoutError
        The cascade ran past ``time_limit``.
    SolverError
        A level's answer fails its KKT conditions or its rows (status ``"inaccurate"``), or
        the backend found none (``"not found"``).
    """

    name = "hqp"
    supports_limits = True

    def __init__(
        self,
        backend: str = "daqp",
        backend_options: dict | None = None,
        time_limit: float | None = 1.0,
        tol: float | None = None,
    ):
        if not isinstance(backend, str) or backend not in qpsolvers.available_solvers:
            raise UnknownNameError(
                "backend",
                str(backend),
                qpsolvers.available_solvers,
                hint="install the backend's PyPI package to add it (see qpsolvers)",
            )
        if backend in NEEDS_DEFINITE:
            raise InvalidInputError(
                "backend",
                f"{backend!r} needs a positive definite Hessian and hqp's task levels are "
                "semi-definite; use daqp, proxqp, piqp, clarabel, osqp or highs",
            )
        if backend_options is not None and not isinstance(backend_options, dict):
            raise InvalidInputError(
                "backend_options", f"expected a dict, got {type(backend_options).__name__}"
            )
        self.backend = backend
        self.backend_options = dict(backend_options or {})
        self.time_limit = None if time_limit is None else as_positive("time_limit", time_limit)
        self.tol = (
            BAND_TOL.get(backend, BAND_TOL_DEFAULT) if tol is None else as_fraction("tol", tol)
        )
        task_opts, prior_opts = dict(self.backend_options), dict(self.backend_options)
        if backend == "daqp":
            task_opts = {**DAQP_TASK_LEVEL, **task_opts}
            prior_opts = {**DAQP_PRIOR_LEVEL, **prior_opts}
        self._task_qp = QPSolver(backend, task_opts, self.time_limit)
        self._prior_qp = QPSolver(backend, prior_opts, self.time_limit)

    @classmethod
    def is_available(cls) -> bool:
        return bool(qpsolvers.available_solvers)

    def solve(self, problem: Problem) -> Solution:
        p = problem
        t0 = time.perf_counter()
        n = p.n
        Lq = _cholesky(p.Sq)
        if Lq is None:
            raise NotPSDError("problem.prior.cov", "must be positive definite for solver 'hqp'")
        G0, h0, A0, b0 = _hard_rows(p, Lq)
        levels = []
        for i, (t, o0, o1) in enumerate(zip(p.tasks, p.offsets[:-1], p.offsets[1:])):
            Li = _cholesky(p.S[o0:o1, o0:o1])
            if Li is None:
                raise NotPSDError(
                    f"problem.tasks[{i}].target.cov", "must be positive definite for solver 'hqp'"
                )
            C = _stacked._solve_tri(Li, p.J[o0:o1] @ Lq, lower=True)  # (m, n)
            d = _stacked._solve_tri(Li, p.b[o0:o1] - p.J[o0:o1] @ p.mu_q, lower=True)
            levels.append((t.name, C, d))
        bands_G: list[np.ndarray] = []
        bands_h: list[np.ndarray] = []
        report = []
        w = np.zeros(n)
        for j, (name, C, d) in enumerate([*levels, ("prior", None, None)]):
            if C is None:
                H, f, caller = np.eye(n), np.zeros(n), self._prior_qp
                norm_H = float(np.sqrt(n))
            else:
                _U, s, Vt = np.linalg.svd(C, full_matrices=False)
                keep = s > RANK_RTOL * s[0] if s.size and s[0] > 0 else np.zeros(0, bool)
                if not keep.any():  # a task that moves nothing: nothing to optimise
                    report.append({"name": name, "residual": float(np.linalg.norm(d))})
                    continue
                sc = s[0] ** 2
                H = (C.T @ C) / sc
                f = -(C.T @ d) / sc
                norm_H = float(np.sqrt(np.sum(s**4)) / sc)  # ‖CᵀC‖_F / σ_max²
                caller = self._task_qp
            G = np.concatenate([G0, *bands_G]) if bands_G else G0
            h = np.concatenate([h0, *bands_h]) if bands_h else h0
            w, kkt, elapsed = self._level(p, j, name, caller, H, f, G, h, A0, b0, t0, norm_H)
            entry = {"name": name, "kkt": kkt, "solve_time": elapsed}
            if C is not None:
                entry["residual"] = float(np.linalg.norm(C @ w - d))
                V = Vt[keep]  # (r, n) orthonormal rows: the directions this task sets
                v = V @ w
                delta = self.tol * (1.0 + float(np.linalg.norm(w)))
                bands_G += [V, -V]
                bands_h += [v + delta, -v + delta]
            report.append(entry)
        x = p.mu_q + Lq @ w
        info = {
            "backend": self.backend,
            "levels": report,
            "solve_time": time.perf_counter() - t0,
        }
        if p.limits is not None:
            viol = limit_violations(p.limits, x)
            info["limit_violation"] = viol
            if not viol <= FEASIBILITY_TOL:
                raise SolverError(
                    f"hqp[{self.backend}]: the answer violates a limit row by {viol:.3g} of "
                    f"that row's scale (tolerance {FEASIBILITY_TOL:g})",
                    problem=p,
                    status="inaccurate",
                    backend=self.backend,
                )
        return Solution(x, None, "optimal", info)

    def _level(self, p, j, name, caller, H, f, G, h, A, b, t0, norm_H):
        """Solve one level; returns (w, kkt residuals, elapsed [s]), or raises."""
        G_ = G if G.shape[0] else None
        h_ = h if G.shape[0] else None
        A_ = A if A.shape[0] else None
        b_ = b if A.shape[0] else None
        if G_ is None and A_ is None and self.backend in _NEEDS_A_ROW:
            G_, h_ = np.zeros((1, H.shape[0])), np.ones(1)  # a vacuous row, as in qp
        solved = (H, f, G_, h_, A_, b_, None, None)
        limit = None
        if self.time_limit is not None:
            limit = self.time_limit - (time.perf_counter() - t0)
            if not limit > 0.0:
                raise SolverTimeoutError(
                    f"hqp[{self.backend}]: past its time limit of {self.time_limit:g} s before "
                    f"level {j + 1} ({name!r})",
                    problem=p,
                    backend=self.backend,
                    elapsed=time.perf_counter() - t0,
                    time_limit=self.time_limit,
                )
        qp = caller._qp_problem(H, f, G_, h_, A_, b_)
        res, status, elapsed = caller._call(qp, p, limit)
        w = res.x
        if not res.found or w is None or not np.all(np.isfinite(w)):
            if j == 0 and p.limits is not None and not _limits_feasible(p):
                raise InfeasibleError(
                    f"hqp[{self.backend}]: the limits (level 0) are infeasible (backend: {status})",
                    problem=p,
                    status="infeasible",
                    backend=self.backend,
                )
            raise SolverError(
                f"hqp[{self.backend}]: no solution at level {j + 1} ({name!r}; {status})",
                problem=p,
                status="not found",
                backend=self.backend,
            )
        w = np.asarray(w, dtype=float)
        kkt = kkt_residuals(solved, res, w)
        kkt["stationarity"] = _stationarity(H, f, G_, A_, res, w, norm_H)
        worst = max(kkt.values())
        if not worst <= KKT_TOL:
            if j == 0 and p.limits is not None and not _limits_feasible(p):
                raise InfeasibleError(
                    f"hqp[{self.backend}]: the limits (level 0) are infeasible (the backend "
                    "returned a point outside them)",
                    problem=p,
                    status="infeasible",
                    backend=self.backend,
                )
            raise SolverError(
                f"hqp[{self.backend}]: the answer of level {j + 1} ({name!r}) fails its "
                f"optimality conditions ({', '.join(f'{k} {v:.2g}' for k, v in kkt.items())}; "
                f"tolerance {KKT_TOL:g})",
                problem=p,
                status="inaccurate",
                backend=self.backend,
            )
        return w, kkt, elapsed


def _stationarity(H, f, G, A, res, w, norm_H: float) -> float:
    """Normwise backward error of the stationarity condition, ``‖H w + f + Gᵀ z + Aᵀ y‖``
    over ``‖H‖ ‖w‖ + ‖f‖ + ‖G‖ ‖z‖ + ‖A‖ ‖y‖`` (Frobenius and 2-norms; every row of ``G`` and
    ``A`` has unit norm here, so ``‖G‖ = √rows``; ``norm_H`` = ‖H‖). ``_qp.kkt_residuals``
    divides by the largest of the terms instead, which is itself at rounding level when a
    level's optimum has zero gradient (a task met exactly, as a posture task at its
    reference), so that rounding would read as a failure."""
    r = H @ w + f
    sc = norm_H * np.sqrt(w @ w) + np.sqrt(f @ f)
    for M, v in ((G, res.z), (A, res.y)):
        if M is not None and v is not None and len(v) == M.shape[0]:
            r = r + M.T @ v
            sc += np.sqrt(M.shape[0]) * np.sqrt(v @ v)
    e = float(np.sqrt(r @ r))
    return e / sc if sc > 0.0 else e


def _cholesky(A: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor, or None when ``A`` is not positive definite."""
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        return None
    d = np.diagonal(L)
    return L if np.all(np.isfinite(L)) and np.all(d > 0.0) else None


def _hard_rows(p: Problem, Lq: np.ndarray):
    """Level 0 in ``z`` (``x = μ_q + L_q z``): ``(G (p, n), h (p,), A (k, n), b (k,))``,
    every row scaled to unit norm; bounds become rows; the equalities are reduced to their
    independent part (:class:`~wbc.solvers._equalities.Equalities`, which raises
    ``InfeasibleError`` for inconsistent ones)."""
    n = p.n
    lim = p.limits
    Gs, hs = [np.zeros((0, n))], [np.zeros(0)]
    A, b = np.zeros((0, n)), np.zeros(0)
    if lim is not None:
        mu = p.mu_q
        if lim.G is not None:
            Gs.append(lim.G @ Lq)
            hs.append(lim.h - lim.G @ mu)
        for bound, sign in ((lim.qdd_max, 1.0), (lim.qdd_min, -1.0)):
            if bound is not None:
                fin = np.isfinite(bound)
                Gs.append(sign * Lq[fin])
                hs.append(sign * (bound[fin] - mu[fin]))
        if lim.A is not None:
            eq = Equalities(lim.A, lim.b, p)
            Ar, br = eq.independent_rows()
            A, b = Ar @ Lq, br - Ar @ mu
            nrm = np.linalg.norm(A, axis=1)
            A, b = A / nrm[:, None], b / nrm
    G, h = np.concatenate(Gs), np.concatenate(hs)
    nrm = np.linalg.norm(G, axis=1)
    zero = ~(nrm > 0.0)
    if np.any(zero & (h < 0.0)):
        raise InfeasibleError(
            "hqp: a limit row reads 0 <= h with h < 0", problem=p, status="infeasible"
        )
    G, h, nrm = G[~zero], h[~zero], nrm[~zero]
    return G / nrm[:, None], h / nrm, A, b
