"""``hqp``: a strict hierarchical QP, a lexicographic cascade of QPs on ``qpsolvers``.

The levels, highest first (the strict baseline of TSID and OpenSoT, here with the hard limits
as its top level):

0. the hard limits of the problem: bounds, ``G x <= h``, ``A x = b``;
1. … k. each task in the order of the problem (first = highest priority): its whitened
   residual ``½ |L_i⁻¹ (J_i x − b_i)|²`` (``Σ_i = L_i L_iᵀ``, the task's target covariance
   weighting its own rows) is minimised subject to every level above;
k+1. the prior: ``½ |L_q⁻¹ (x − μ_q)|²``, which makes the answer unique.

Every level is solved over the whitened variable ``z`` (``x = μ_q + L_q z``), and within the
directions the levels above leave free (Kanoun et al. 2011; the null-space form of a
lexicographic cascade): ``z = w + Z y``, ``w`` the answer so far, ``Z`` (n, r) an orthonormal
basis of the free directions, at first the null space of the equalities (``w`` their
minimum-norm solution). A least-squares level leaves ``C_i z`` unique over its feasible set,
so it fixes the directions it sets: the right singular vectors of ``C_i Z`` above
``rank_rtol`` of ``‖C_i‖`` leave ``Z``, the rest stay free. No level carries the rows above
as constraints, so rows that several levels (and the equalities) share cannot make a level
rank-deficient or inconsistent; a task the levels above set entirely (two tasks on the same
rows of one frame) adds nothing and is skipped (``rank`` 0).

A level's own numerical rank is decided against its own rows: the j-th singular value of
its rows on the free directions, ``σ_j(C_i Z)``, against the j-th of its rows with every
direction free, ``σ_j(C_i)`` (the retention ``ρ_j ≤ 1``; a task's own uneven covariance is
not a loss). Along a direction with ``ρ_j < rcond`` the level has lost rank (the levels above
nearly set it) and takes no step; the direction stays free for the levels below. Between
``ρ_j = rcond`` and ``2 rcond`` the level takes a fraction ``φ`` of the exact step, rising
smoothly from 0 to 1 (:func:`level_filter`; a damped least-squares step,
``λ_i² = σ_i² (1/φ_i − 1)``, as the singularity-robust task priority of Chiaverini 1997),
and fixes the direction; above it the
step is exact. Without it a strict cascade follows an algorithmic singularity (a lower task
that the levels above nearly determine) with steps of ``1/σ_i``: on the standing humanoid
(experiments/humanoid_table3) the posture level (legs, torso, left arm) keeps three singular
values of 1e-4 to 7e-2 of its largest: leg postures that the feet and the centre of mass
nearly fix, reachable only through the right arm's self-motion with the palm held; the exact
cascade (``rcond=0``) commands 46 rad/s² at the first tick, thousands from tick 20, and
fails; a hard cut at ``rcond`` alone completes but jumps to 1000 rad/s² where a direction
crosses it (docs/solvers.md).

The inequality rows are the limits at every level; below the first level solved, a row that
the level above left within ``tol`` of its bound (its own scale) may go that far past it, no
further, which keeps the answer so far feasible and lets the backends leave degenerate
vertices (the friction pyramids of a corner without force are tight all at once).
The task levels have semi-definite Hessians: daqp solves them by its proximal-point
iterations (``eps_prox``; retries in :data:`DAQP_TASK_RETRIES`); backends that need a
definite Hessian (quadprog) are refused.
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
#: well below the relaxation) and for the definite prior level; the user's
#: ``backend_options`` override them. The prior level's primal tolerance: on the 250 states
#: of ``benchmarks/bench_wholebody.py`` (up to 29 of 64 cone and torque rows tight in 18 free
#: directions) daqp finds no point in 3 at 1e-10, in none at 1e-8 (the answers' largest limit
#: violation stays 1.0e-10 of its row's scale).
DAQP_TASK_LEVEL = {"eps_prox": 1e-2, "eta_prox": 1e-12, "primal_tol": 1e-10, "iter_limit": 10_000}
DAQP_PRIOR_LEVEL = {"primal_tol": 1e-8}
#: Where daqp's answer to a task level at those settings is not found or fails the level's
#: checks (its proximal iterations on an ill-conditioned semi-definite level: on the standing
#: humanoid, experiments/humanoid_table3, the posture level has 22 rows of rank 16 on 35 free
#: directions, Hessian eigenvalues from 1 down to 2e-7, and fails at every eta_prox from
#: 1e-12 to 1e-7 at some ticks), it tries the definite level ``H + DAQP_TIKHONOV I`` without
#: proximal iterations: a tie-break towards the smallest step in the directions the level
#: leaves free, which the levels below then set. Its answer is checked against the level's
#: own (unregularised) optimality conditions and, at the end, every limit row.
DAQP_TIKHONOV = 1e-10
DAQP_TASK_RETRIES = (({"primal_tol": 1e-10}, DAQP_TIKHONOV),)

#: Default relaxation of the limit rows below the first level solved, relative to each row's
#: own scale (``limit_violations``'): a row that the level above left within it of its bound
#: may go that far past it, no further. Without it, the rows left tight (friction pyramids
#: at a corner without force: all tight at once) make a degenerate vertex that the backends
#: cannot leave. Measured on the 250 states of ``benchmarks/bench_wholebody.py``, levels
#: without a point: daqp 7 at 1e-11, 3 at 1e-10 with the prior level at primal_tol 1e-10,
#: none at 1e-10 with 1e-8; piqp 19 at 1e-10, 2 at 1e-9; clarabel 1 at 1e-12, 12 at 1e-10,
#: 205 at 1e-9. Failures are typed errors, never an answer.
RELAX_TOL: dict[str, float] = {"daqp": 1e-10, "piqp": 1e-9, "clarabel": 1e-12}
RELAX_TOL_DEFAULT = 1e-9

#: Singular values of a level's whitened rows on its free directions below this fraction of
#: the rows' largest are directions the levels above (or nothing) already set: no new
#: direction is fixed there. Limit rows that the free directions move by less than this
#: (unit rows) are constants.
RANK_RTOL = 1e-10

#: A level's own numerical rank: singular directions of its rows on the free directions that
#: keep less than ``RCOND`` of the corresponding singular value of its rows with every
#: direction free (``σ_j(C_i Z) / σ_j(C_i)``) are directions the level has lost (nearly set
#: by the levels above): the level takes no step along them and leaves them free; from
#: ``RCOND`` to ``2 RCOND`` the step rises smoothly from none to the exact one
#: (:func:`level_filter`), so that no direction enters a level with a jump. Measured on the
#: standing humanoid (experiments/humanoid_table3, bottle, rep 0): the posture level's three
#: smallest singular values over the run are 2.0e-2–7.5e-2, 2.4e-3–1.2e-2 and 9.6e-5–2.0e-3
#: of its largest (leg postures that the contacts and the centre of mass nearly fix, left to
#: the right arm's self-motion with the palm held); taken exactly, the last two need |q̈| in
#: the thousands (module docstring).
RCOND = 1e-2
#: Fractions of the exact step below this are no step (the direction is dropped).
PHI_MIN = 1e-6
#: Curvature, relative to the level's largest (1 after its scaling), of a task level's
#: objective along the directions it leaves free: its answer is the one of the level's
#: minimisers nearest to where the levels above left it (no drift along a flat direction).
PROXIMAL = 1e-11


def level_filter(
    s: np.ndarray, s_free: np.ndarray, scale: float, rank_rtol: float, rcond: float
) -> np.ndarray:
    """``φ`` (k,) in [0, 1]: the fraction of the exact step a level takes along each of its
    singular directions on the free directions, ``s`` (k,) their singular values
    (``σ_j(C_i Z)``, descending) and ``s_free`` (≥ k,) those of the level's rows with every
    direction free (``σ_j(C_i)``, descending), ``scale`` ``‖C_i‖``. A direction's retention
    ``ρ_j = s_j / s_free_j`` ∈ [0, 1] (interlacing: ``σ_j(C Z) ≤ σ_j(C)``) is how much of the
    level's j-th strength the levels above left it: the level's own weighting (an uneven task
    covariance) does not count as a loss. ``φ = 0`` at or below ``rank_rtol ‖C_i‖`` (set
    above) and for ``ρ < rcond`` (lost), ``1`` from ``ρ = 2 rcond`` up, and between them the
    C¹ step ``3 u² − 2 u³``, ``u = ρ / rcond − 1``; values below :data:`PHI_MIN` are 0."""
    s = np.asarray(s, dtype=float)
    phi = np.zeros_like(s)
    if not s.size or not scale > 0.0:
        return phi
    kept = s > rank_rtol * scale
    phi[kept] = 1.0
    if rcond > 0.0:
        ref = np.asarray(s_free, dtype=float)[: s.size]
        rho = np.divide(s, ref, out=np.zeros_like(s), where=ref > rank_rtol * scale)
        u = np.clip(rho / rcond - 1.0, 0.0, 1.0)
        phi = np.where(kept, u * u * (3.0 - 2.0 * u), 0.0)
        phi[phi < PHI_MIN] = 0.0
    return phi


@register_solver
class HQPSolver(Solver):
    """A strict hierarchy with inequalities at every level (module docstring).

    The hard limits are level 0; each task, in the order of the problem, is a level below
    them, met as well as the levels above allow (its residual whitened by its covariance;
    directions the level has nearly lost, below ``rcond`` of its own largest singular value,
    are left to the levels below); the prior is the last level. ``info["levels"]``: per
    level its name, whitened residual at the end of its level, ``rank`` (the directions it
    fixed), ``dropped`` (directions below ``rcond``), ``filtered`` (directions it took
    only in part), KKT residuals and solve time. Per-task inequality rows are not part of
    the ``TaskTerm`` contract: inequalities are the problem's :class:`Limits`, all at level
    0.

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
        Relaxation of the limit rows below the first level, relative to each row's own scale
        (``limit_violations``': ``‖G_i‖ ‖x‖ + |h_i|``; default per backend,
        :data:`RELAX_TOL`: 1e-10 for daqp): a row the level above left within it of its
        bound may go that far past it, no further (rows with more slack keep their bound).
        The answer is checked against every limit row at ``max(FEASIBILITY_TOL, 2 tol)``.
    rank_rtol : float in (0, 1), optional
        Singular values of a task's whitened rows on the free directions below this
        fraction of ``‖L_i⁻¹ J_i L_q‖`` are directions the levels above already set
        (default :data:`RANK_RTOL`, 1e-10, rounding): the task takes no step there and a
        lower level may move it along them.
    rcond : float, 0 or in (0, 0.5), optional
        The level's own numerical rank (default :data:`RCOND`, 1e-2): along singular
        directions of its rows on the free directions that keep less than ``rcond`` of the
        corresponding singular value of its rows with every direction free
        (``σ_j(C_i Z) / σ_j(C_i)``) it takes no step and leaves them free; from ``rcond`` to
        ``2 rcond`` a fraction of the exact step that rises smoothly from 0 to 1
        (:func:`level_filter`), above it the exact step. 0: the exact cascade (every
        direction above ``rank_rtol`` exactly, however near-singular).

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
        rank_rtol: float = RANK_RTOL,
        rcond: float = RCOND,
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
        self.rank_rtol = as_fraction("rank_rtol", rank_rtol)
        if not isinstance(rcond, bool) and isinstance(rcond, int | float) and rcond == 0:
            self.rcond = 0.0  # the exact cascade (every direction above rank_rtol, unfiltered)
        else:
            self.rcond = as_fraction("rcond", rcond)
            if not self.rcond < 0.5:
                raise InvalidInputError(
                    "rcond", f"expected 0 or a value in (0, 0.5), got {rcond!r}"
                )
        self.tol = (
            RELAX_TOL.get(backend, RELAX_TOL_DEFAULT) if tol is None else as_fraction("tol", tol)
        )
        task_opts, prior_opts = dict(self.backend_options), dict(self.backend_options)
        if backend == "daqp":
            task_opts = {**DAQP_TASK_LEVEL, **task_opts}
            prior_opts = {**DAQP_PRIOR_LEVEL, **prior_opts}
        self._task_qp = [(QPSolver(backend, task_opts, self.time_limit), 0.0)]
        if backend == "daqp" and not self.backend_options:
            self._task_qp += [
                (QPSolver(backend, opts, self.time_limit), reg) for opts, reg in DAQP_TASK_RETRIES
            ]
        self._prior_qp = [(QPSolver(backend, prior_opts, self.time_limit), 0.0)]

    @classmethod
    def is_available(cls) -> bool:
        return bool(qpsolvers.available_solvers)

    def solve(self, problem: Problem) -> Solution:
        p = problem
        t0 = time.perf_counter()
        Lq = _cholesky(p.Sq)
        if Lq is None:
            raise NotPSDError("problem.prior.cov", "must be positive definite for solver 'hqp'")
        G0, h0, (gx, hx), w, Z = _hard_rows(p, Lq)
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
        # w: the current point; Z (n, r): an orthonormal basis of the directions the levels
        # above leave free (at first the null space of the equalities). A level moves w only
        # within Z, so every row fixed above stays exactly where it was set.
        report = []
        solved_any = False
        for j, (name, C, d) in enumerate([*levels, ("prior", None, None)]):
            r = Z.shape[1]
            if C is not None:
                M = C @ Z  # (m, r): the task's rows on what the levels above leave free
                _U, s, Vt = np.linalg.svd(M, full_matrices=True)
                s_free = np.linalg.svd(C, compute_uv=False)
                scale = float(s_free[0]) if s_free.size else 0.0  # ‖C‖
                phi = level_filter(s, s_free, scale, self.rank_rtol, self.rcond)
                # the directions the level takes (phi > 0; not a prefix of s in general)
                take = np.flatnonzero(phi > 0.0)
                k = int(take.size)
                dropped = int(np.count_nonzero(s > self.rank_rtol * scale)) - k
                filtered = int(np.count_nonzero(phi[take] < 1.0))
                if k == 0:  # the levels above (or nothing) set every direction of this task
                    report.append(
                        {
                            "name": name,
                            "residual": float(np.linalg.norm(C @ w - d)),
                            "rank": 0,
                            "dropped": dropped,
                            "filtered": 0,
                        }
                    )
                    continue
                sc = s[0] ** 2
                e = d - C @ w
                # the level's objective on its k directions (right singular vectors v_i of
                # M): ½ Σ_i (s_i² / φ_i) (v_iᵀ y)² − s_i (u_iᵀ e) (v_iᵀ y), whose minimiser
                # takes φ_i of the exact step u_iᵀ e / s_i along v_i (φ_i = 1: exact)
                Vk = Vt[take]
                hk = s[take] ** 2 / phi[take]
                R = Vk * np.sqrt(hk / sc)[:, None]  # (k, r): H = RᵀR, a Gram matrix
                H = R.T @ R
                if k < r:  # the directions this level leaves free: stay put unless the
                    # limits make room there (without it the backend may drift along them,
                    # where the level's objective is flat, to a relaxed bound)
                    H += PROXIMAL * (np.eye(r) - Vk.T @ Vk)
                f = -Vk.T @ (s[take] * (_U[:, take].T @ e)) / sc
                norm_H = float(np.sqrt(np.sum(hk**2)) / sc)  # ‖H‖_F
                caller = self._task_qp
            else:
                if r == 0:
                    report.append({"name": name, "rank": 0})
                    continue
                H, f, caller = np.eye(r), Z.T @ w, self._prior_qp
                norm_H = float(np.sqrt(r))
            # the limits over the free directions: at the first level as they are; below it,
            # a row the level above left within delta of its bound (or past it) is relaxed to
            # the larger of h + delta and its value at w, every other row kept as it is: w
            # stays feasible, and no level takes a row past h + delta
            slack = h0 - G0 @ w
            if solved_any:  # delta: tol on each row's own scale in x (limit_violations')
                delta = self.tol * (gx * float(np.linalg.norm(p.mu_q + Lq @ w)) + hx)
                tight = slack < delta
                slack[tight] = np.maximum(slack[tight] + delta[tight], 0.0)
            G, h, moved = _free_rows(p, self.backend, G0 @ Z, slack, solved_any)
            lift = (w, Z, G0[moved], G0[moved] @ w + slack[moved])
            y, kkt, elapsed = self._level(
                p, j, name, caller, H, f, G, h, t0, norm_H, solved_any, lift
            )
            w = w + Z @ y
            solved_any = True
            entry = {"name": name, "kkt": kkt, "solve_time": elapsed}
            if C is not None:
                entry["residual"] = float(np.linalg.norm(C @ w - d))
                entry["rank"] = k
                entry["dropped"] = dropped
                entry["filtered"] = filtered
                rest = np.setdiff1d(np.arange(r), take)  # the directions left free
                Z = Z @ Vt[rest].T  # (n, r - k): fix the k directions this task sets
            else:
                entry["rank"] = r
                Z = Z[:, :0]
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
            bound = max(FEASIBILITY_TOL, 2.0 * self.tol)  # the relaxation asked for, if larger
            if not viol <= bound:
                if not solved_any and not _limits_feasible(p):
                    raise InfeasibleError(
                        f"hqp[{self.backend}]: the limits are infeasible (the equalities fix "
                        "every variable, outside the inequalities)",
                        problem=p,
                        status="infeasible",
                        backend=self.backend,
                    )
                raise SolverError(
                    f"hqp[{self.backend}]: the answer violates a limit row by {viol:.3g} of "
                    f"that row's scale (tolerance {bound:g})",
                    problem=p,
                    status="inaccurate",
                    backend=self.backend,
                )
        return Solution(x, None, "optimal", info)

    def _level(self, p, j, name, caller, H, f, G, h, t0, norm_H, below_first, lift):
        """Solve one level over its free directions ``y``; returns (y, KKT residuals,
        elapsed [s]), or raises (``InfeasibleError`` when the first level solved fails and a
        linear program finds the limits infeasible)."""
        G_ = G if G.shape[0] else None
        h_ = h if G.shape[0] else None
        if G_ is None and self.backend in _NEEDS_A_ROW:
            G_, h_ = np.zeros((1, H.shape[0])), np.ones(1)  # a vacuous row, as in qp
        solved = (H, f, G_, h_, None, None, None, None)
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
        elapsed = 0.0
        failure = None
        for attempt, reg in caller:  # a retry only where the one before fails
            Hr = H + reg * np.eye(H.shape[0]) if reg else H
            res, status, took = attempt._call(attempt._qp_problem(Hr, f, G_, h_), p, limit)
            elapsed += took
            if limit is not None:
                limit -= took
            y = res.x
            if not res.found or y is None or not np.all(np.isfinite(y)):
                failure = ("not found", f"no solution at level {j + 1} ({name!r}; {status})")
            else:
                y = np.asarray(y, dtype=float)
                kkt = kkt_residuals(solved, res, y)
                kkt["stationarity"], sc = _stationarity(H, f, G_, res, y, norm_H)
                kkt["primal"], kkt["complementarity"] = _rows_in_z(lift, y, G, _duals(res, G), sc)
                if max(kkt.values()) <= KKT_TOL:
                    return y, kkt, elapsed
                failure = (
                    "inaccurate",
                    f"the answer of level {j + 1} ({name!r}) fails its optimality conditions "
                    f"({', '.join(f'{k} {v:.2g}' for k, v in kkt.items())}; "
                    f"tolerance {KKT_TOL:g})",
                )
            if limit is not None and not limit > 0.0:
                break
        _raise_if_infeasible(p, self.backend, below_first, f"backend: {status}")
        raise SolverError(
            f"hqp[{self.backend}]: {failure[1]}",
            problem=p,
            status=failure[0],
            backend=self.backend,
        )


def _raise_if_infeasible(p: Problem, backend: str, below_first: bool, why: str) -> None:
    """At the first level solved (the only one that sees the limits unrelaxed), raise
    ``InfeasibleError`` when a linear program finds the limits infeasible."""
    if not below_first and p.limits is not None and not _limits_feasible(p):
        raise InfeasibleError(
            f"hqp[{backend}]: the limits (level 0) are infeasible ({why})",
            problem=p,
            status="infeasible",
            backend=backend,
        )


def _free_rows(p: Problem, backend: str, G: np.ndarray, h: np.ndarray, below_first: bool):
    """The limit rows ``G y <= h`` over a level's free directions (``G`` = unit rows times
    ``Z``), rescaled to unit norm. A row that the free directions do not move (norm at most
    ``RANK_RTOL``) is a constant: dropped when it holds; at the first level, one that fails
    means infeasible limits when a linear program agrees (below it, ``h >= 0`` by
    construction). The answer is checked against every limit row at the end."""
    nrm = np.linalg.norm(G, axis=1)
    moved = nrm > RANK_RTOL
    if not below_first and np.any(~moved & (h < 0.0)):
        _raise_if_infeasible(p, backend, below_first, "a row the equalities fix fails")
    return G[moved] / nrm[moved, None], h[moved] / nrm[moved], moved


def _stationarity(H, f, G, res, w, norm_H: float) -> float:
    """Normwise backward error of the stationarity condition, ``‖H w + f + Gᵀ z‖`` over
    ``‖H‖ ‖w‖ + ‖f‖ + ‖G‖ ‖z‖`` (Frobenius and 2-norms; every row of ``G`` has unit norm
    here, so ``‖G‖ = √rows``; ``norm_H`` = ‖H‖). ``_qp.kkt_residuals`` divides by the largest
    of the terms instead, which is itself at rounding level when a level's optimum has zero
    gradient (a task met exactly, as a posture task at its reference), so that rounding would
    read as a failure. The backend's duals may come as lists (clarabel)."""
    r = H @ w + f
    sc = norm_H * np.sqrt(w @ w) + np.sqrt(f @ f)
    v = None if res.z is None else np.asarray(res.z, dtype=float).ravel()
    if G is not None and v is not None and v.shape[0] == G.shape[0]:
        r = r + G.T @ v
        sc += np.sqrt(G.shape[0]) * np.sqrt(v @ v)
    e = float(np.sqrt(r @ r))
    return (e / sc if sc > 0.0 else e), float(sc)


def _duals(res, G: np.ndarray) -> np.ndarray:
    """The backend's multipliers of the level's rows ``G`` (zeros where it gave none: the
    stationarity residual then shows what they would have had to balance)."""
    v = None if res.z is None else np.asarray(res.z, dtype=float).ravel()
    k = G.shape[0]
    return v[:k] if v is not None and v.shape[0] >= k else np.zeros(k)


def _rows_in_z(lift, y: np.ndarray, G: np.ndarray, lam: np.ndarray, sc: float):
    """Primal feasibility and complementarity of a level's limit rows on their own scale in
    ``z``: the level solves for ``y`` (``z = w + Z y``) rows ``G_z z <= h_z`` (unit rows),
    whose right-hand sides over ``y`` are the slacks at ``w``, often 0; measured over ``y``,
    a rounding-level violation of a row tight at ``w`` would read as a relative failure.
    Returns ``(primal, complementarity)``: the largest ``(G_z z − h_z)_i / (‖z‖ + |h_z,i|)``
    and the largest relative slack times relative multiplier (``λ_i`` over ``sc``, the
    stationarity scale)."""
    w, Z, Gz, hz = lift
    if not Gz.shape[0]:
        return 0.0, 0.0
    z = w + Z @ y
    scale = float(np.linalg.norm(z)) + np.abs(hz)
    rel = (hz - Gz @ z) / np.where(scale > 0.0, scale, 1.0)
    primal = float(max(0.0, np.max(-rel)))
    mult = lam / sc if sc > 0.0 else lam
    comp = float(np.max(np.abs(rel * mult)))
    return primal, comp


def _cholesky(A: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor, or None when ``A`` is not positive definite."""
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        return None
    d = np.diagonal(L)
    return L if np.all(np.isfinite(L)) and np.all(d > 0.0) else None


def _hard_rows(p: Problem, Lq: np.ndarray):
    """Level 0 in ``z`` (``x = μ_q + L_q z``): ``(G (p, n), h (p,), (g (p,), c (p,)), z0 (n,),
    Z (n, n − k))``: the inequalities ``G z <= h`` (bounds become rows, every row scaled to
    unit norm; a row's violation in ``z`` times ``g ‖x‖ + c`` is its violation on the scale
    of ``limit_violations``: ``g = ‖G_x,i‖ / ‖G_x,i L_q‖``, ``c = |h_x,i| / ‖G_x,i L_q‖``), and
    the equalities as their minimum-norm solution ``z0`` and an orthonormal basis ``Z`` of
    their null space (``z = z0 + Z y`` meets them for every ``y``). The equalities are first
    reduced to their ``k`` independent rows (:class:`~wbc.solvers._equalities.Equalities`,
    which raises ``InfeasibleError`` for inconsistent ones), then mapped to ``z`` and
    factored by an SVD."""
    n = p.n
    lim = p.limits
    Gs, hs = [np.zeros((0, n))], [np.zeros(0)]
    gx, hx = [np.zeros(0)], [np.zeros(0)]  # each row's ‖G_i‖ and |h_i| in x
    z0, Z = np.zeros(n), np.eye(n)
    if lim is not None:
        mu = p.mu_q
        if lim.G is not None:
            Gs.append(lim.G @ Lq)
            hs.append(lim.h - lim.G @ mu)
            gx.append(np.linalg.norm(lim.G, axis=1))
            hx.append(np.abs(lim.h))
        for bound, sign in ((lim.qdd_max, 1.0), (lim.qdd_min, -1.0)):
            if bound is not None:
                fin = np.isfinite(bound)
                Gs.append(sign * Lq[fin])
                hs.append(sign * (bound[fin] - mu[fin]))
                gx.append(np.ones(int(np.count_nonzero(fin))))
                hx.append(np.abs(bound[fin]))
        if lim.A is not None:
            eq = Equalities(lim.A, lim.b, p)
            Ar, br = eq.independent_rows()  # (k, n) orthonormal rows in x
            k = Ar.shape[0]
            if k:
                U, s, Vt = np.linalg.svd(Ar @ Lq, full_matrices=True)
                z0 = Vt[:k].T @ ((U.T @ (br - Ar @ mu)) / s)
                Z = np.ascontiguousarray(Vt[k:].T)
    G, h = np.concatenate(Gs), np.concatenate(hs)
    nrm = np.linalg.norm(G, axis=1)
    zero = ~(nrm > 0.0)
    if np.any(zero & (h < 0.0)):
        raise InfeasibleError(
            "hqp: a limit row reads 0 <= h with h < 0", problem=p, status="infeasible"
        )
    G, h, nrm = G[~zero], h[~zero], nrm[~zero]
    gx, hx = np.concatenate(gx)[~zero] / nrm, np.concatenate(hx)[~zero] / nrm
    return G / nrm[:, None], h / nrm, (gx, hx), z0, Z
