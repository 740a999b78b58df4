"""``bayesian``: the closed-form Bayesian combination of tasks (paper Sec. III-B/C, math.md §4)."""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack

from wbc._validation import as_positive
from wbc.errors import InvalidInputError, SolverError
from wbc.solvers import _kernels, _stacked
from wbc.solvers._equalities import CONSISTENCY_TOL, Equalities, has_inequalities, row_residual
from wbc.solvers._registry import Solver, register_solver
from wbc.solvers._types import Arrays, Problem, Solution, optimal_solution

_FORMS = ("one_step", "recursive")

#: Largest backward error of the optimality conditions accepted from the covariance form
#: (relative to each row's own scale: ``_kernels._task_rows_eta``). Measured on the fuzz
#: (tests/test_solvers_fuzz.py): every answer it accepted was within 3e-11 of the reference.
ETA_TOL = 1e-12

#: For the square-root forms (``_stacked``), which are backward stable whatever the problem:
#: the largest backward error of their own optimality conditions, and the largest estimate of
#: the relative error of the command that is accepted: the larger of a first-order bound (their
#: perturbation theory, with the condition number of their triangular factor) and how far the
#: answer moves when the data are perturbed by a few roundings. Above it the problem is
#: refused as "inaccurate" (its answer is not determined to that accuracy by float64 data).
STACKED_ETA_TOL = 1e-10
ERROR_BOUND_TOL = 1e-5

#: Largest relative difference between the recursion's mean and the checked one-step mean for
#: which the recursion's own answer is returned.
AGREEMENT_TOL = 1e-9
_COVARIANCES = {None: 0, "posterior": 1, "sampled": 2}
_bayes_one_step, _OK = _kernels.bayes_one_step, _kernels.OK


@register_solver
class BayesianSolver(Solver):
    """Condition the prior ``N(μ_q, Σ_q)`` over ``qdd`` on every task's ``N(μ_i, Σ_i)``.

    The mean does not depend on the order of the tasks; the priority of a task at an
    instant is carried by its covariance (a task demonstrated consistently dominates).

    Parameters
    ----------
    form : "one_step" | "recursive"
        ``one_step`` (default) conditions on all tasks at once: one Cholesky solve of size
        ``M = Σ m_i``. ``recursive`` conditions on the tasks in priority order, each with the
        posterior of the previous ones as prior (paper Eq. 7–9) and reports the per-task
        condition numbers of ``Σ_i + J_i Σ J_iᵀ`` in ``info["condition_numbers"]``.
    covariance : "posterior" | "sampled" | None
        ``posterior`` (default): ``(Σ_q⁻¹ + Σ J_iᵀ Σ_i⁻¹ J_i)⁻¹``. ``sampled``: the spread of
        the command when every task controller is sampled (posterior + ``K S Kᵀ``, math.md §4).
        None: no covariance. In the one-step form the covariance is computed on first
        access of ``Solution.cov``, so a loop that reads only ``qdd`` does not pay for it.
    max_condition : float, optional
        Stop adding tasks, in priority order, at the first whose condition number exceeds it
        (implies ``form="recursive"``); ``info["tasks_used"]`` names the tasks that were added.
    """

    name = "bayesian"

    def __init__(
        self,
        form: str = "one_step",
        covariance: str | None = "posterior",
        max_condition: float | None = None,
    ):
        if not isinstance(form, str) or form not in _FORMS:
            raise InvalidInputError("form", f"expected one of {list(_FORMS)}, got {form!r}")
        if (
            not (covariance is None or isinstance(covariance, str))
            or covariance not in _COVARIANCES
        ):
            raise InvalidInputError(
                "covariance", f"expected one of {list(_COVARIANCES)}, got {covariance!r}"
            )
        if max_condition is not None:
            max_condition = as_positive("max_condition", max_condition)
            if max_condition < 1.0:
                raise InvalidInputError("max_condition", f"must be >= 1, got {max_condition}")
        self.form = form
        self.covariance = covariance
        self.max_condition = max_condition
        self._mode = _COVARIANCES[covariance]
        self._recursive = form == "recursive" or max_condition is not None

    def solve(self, problem: Problem) -> Solution:
        p = problem
        if p.limits is None and not self._recursive:  # the control loop's path
            return _one_step(p, self._mode, p)
        eq = False
        if p.limits is not None:
            if has_inequalities(p.limits):
                raise InvalidInputError(
                    "problem.limits",
                    "solver 'bayesian' takes equality limits (A x = b) only; inequalities "
                    "(bounds, G x <= h: unilateral forces, friction cones, torque limits) need "
                    "solver 'qp' or 'hqp'",
                )
            eq = p.limits.A is not None
        if not self._recursive:
            if eq:
                return _eq_one_step(p, p.limits.A, p.limits.b, self._mode, p)
            return _one_step(p, self._mode, p)
        return self._solve_recursive(p, eq)

    def _solve_recursive(self, p: Problem, eq: bool = False) -> Solution:
        if eq:
            # the recursion starts from the prior conditioned exactly on the equalities
            n = p.n
            none = Arrays(p.mu_q, p.Sq, np.zeros((0, n)), np.zeros(0), np.zeros((0, 0)), [0])
            cond = _eq_one_step(none, p.limits.A, p.limits.b, 1, p)
            base = Arrays(cond.qdd, cond.cov, p.J, p.b, p.S, p.offsets)
        else:
            base = p
        try:
            status, n_used, qdd, cov, cond = _kernels.bayes_recursive(
                base.mu_q,
                base.Sq,
                base.J,
                base.b,
                base.S,
                base.offsets,
                float(self.max_condition or 0.0),
                self._mode == 2,
                True,
            )
        except np.linalg.LinAlgError as exc:  # an eigenvalue routine that did not converge
            raise SolverError(
                f"bayesian: the recursion failed ({exc})",
                problem=p,
                status="inaccurate",
                backend="recursive",
            ) from exc
        names = p.task_names
        if status == _kernels.NOT_POSITIVE_DEFINITE:
            # a factorisation failed at task n_used (never a cut-off: a matrix that is not
            # positive definite has condition number inf, which the cut-off catches first)
            n_used = len(names)
        info = {
            "form": "recursive",
            "condition_numbers": dict(zip(names, cond.tolist())),
            "tasks_used": names[:n_used],
            "tasks_skipped": names[n_used:],
        }
        # The recursion's answer is checked against the checked one-step answer on the tasks
        # it used (the same quantity: the Bayesian mean does not depend on the order); when
        # the recursion lost accuracy (near-exact tasks make its later Σ_i + J_i Σ J_iᵀ
        # nearly singular), or could not factor, the checked answer is returned instead.
        if n_used == len(names):
            used = p
        else:  # the first n_used tasks
            o = int(p.offsets[n_used])
            used = Arrays(p.mu_q, p.Sq, p.J[:o], p.b[:o], p.S[:o, :o], p.offsets[: n_used + 1])
        try:
            if eq:
                ref = _eq_one_step(used, p.limits.A, p.limits.b, self._mode, p)
            else:
                ref = _one_step(used, self._mode, p)
        except SolverError:
            if status == _kernels.NON_FINITE:
                raise _non_finite(p, "recursive") from None
            raise
        info["eta"] = ref.info["eta"]
        if eq:
            info["equality_residual"] = ref.info["equality_residual"]
        if status == _kernels.OK:
            err = _kernels.rel_diff(qdd, ref.qdd)
            info["recursion_error"] = err
            if eq and err <= AGREEMENT_TOL:
                res = row_residual(p.limits.A, p.limits.b, qdd)
                if res <= CONSISTENCY_TOL:
                    info["equality_residual"] = res
                else:
                    err = np.inf
            if err <= AGREEMENT_TOL:
                return Solution(qdd, cov if self._mode else None, "optimal", info)
        info["form_used"] = ref.info["form_used"]
        return Solution(ref.qdd, ref._cov_fn or ref._cov, "optimal", info)


def _one_step(p: Problem | Arrays, mode: int, problem: Problem) -> Solution:
    """The checked one-step answer: the covariance form when its optimality conditions hold
    to :data:`ETA_TOL`, else the first square-root form (``_stacked``) that meets them.

    ``p``: the arrays solved (``problem``'s, or a system derived from it); ``problem``: the
    problem the errors name."""
    mu = p.mu_q
    qdd = np.empty(mu.shape[0])
    status, eta = _bayes_one_step(mu, p.Sq, p.J, p.b, p.S, qdd)
    if status == _OK and eta <= ETA_TOL:
        if mode:
            sampled = mode == 2

            def cov():
                return _kernels.posterior_cov(p.Sq, p.J, p.S, sampled)
        else:
            cov = None
        info = {"form": "one_step", "form_used": "covariance", "eta": eta}
        return optimal_solution(qdd, cov, info)
    tried = {"covariance": eta}
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for res in _stacked.robust(p):
            tried[res.form] = res.error_bound
            if res.eta <= STACKED_ETA_TOL and res.error_bound <= ERROR_BOUND_TOL:
                # the bounds are first order: the answer must also stay put when the data
                # move by a few roundings
                res.error_bound = max(res.error_bound, _stacked.sensitivity(p, res))
                tried[res.form] = res.error_bound
            if res.eta <= STACKED_ETA_TOL and res.error_bound <= ERROR_BOUND_TOL:
                cov = None
                if mode:
                    sampled = mode == 2

                    def cov(res=res, sampled=sampled):
                        return res.cov(sampled)

                info = {
                    "form": "one_step",
                    "form_used": res.form,
                    "eta": res.eta,
                    "error_bound": res.error_bound,
                }
                return Solution(res.qdd, cov, "optimal", info)
    if status == _kernels.NON_FINITE and all(not np.isfinite(v) for v in tried.values()):
        raise _non_finite(problem, "one_step")
    if status == _kernels.NOT_POSITIVE_DEFINITE and all(not np.isfinite(v) for v in tried.values()):
        raise SolverError(
            "bayesian: S + J Σ_q Jᵀ is not positive definite (the tasks and the prior "
            "leave some task direction with no spread at all); make Σ_i or Σ_q "
            "positive definite",
            problem=problem,
            status="singular",
            backend="one_step",
        )
    detail = ", ".join(f"{k} {v:.2g}" for k, v in tried.items())
    raise SolverError(
        "bayesian: no form answers to tolerance (covariance form: backward error of its "
        f"optimality conditions, square-root forms: error bound; {detail}); the answer is "
        "not determined by the float64 data to 1e-5 (near-exact tasks that conflict or are "
        "rank-deficient)",
        problem=problem,
        status="inaccurate",
        backend="one_step",
    )


#: Pivots of the pivoted Cholesky factorisation of ``A Σ_q Aᵀ`` below this fraction of its
#: largest diagonal entry mark rows that are combinations of the others (for the fast path
#: only: the answer is then checked against every row, dropped ones included).
PIVOT_RTOL = 1e-12


def _independent_rows(A: np.ndarray, Sq: np.ndarray) -> np.ndarray | None:
    """Indices of rows of ``A`` that a pivoted Cholesky factorisation of ``A Σ_q Aᵀ`` finds
    independent, or None when all are (redundant contact rows would make the covariance
    form's matrix singular)."""
    r = A.shape[0]
    M = A @ Sq @ A.T
    top = float(np.max(np.diag(M), initial=0.0))
    if not (r > 1 and top > 0.0 and np.isfinite(top)):
        return None
    _, piv, rank, info = scipy.linalg.lapack.dpstrf(M, tol=PIVOT_RTOL * top, lower=1)
    if info < 0 or rank >= r or rank == 0:
        return None
    return np.sort(piv[:rank] - 1)


def _exact_rows(p: Problem | Arrays, A: np.ndarray, b: np.ndarray, rows) -> Arrays:
    """``p``'s arrays with the equality rows ``A x = b`` (those of ``rows``, else all)
    appended as one exact task (covariance 0)."""
    if rows is not None:
        A, b = A[rows], b[rows]
    r, M = A.shape[0], p.J.shape[0]
    S = np.zeros((M + r, M + r))
    S[:M, :M] = p.S
    offsets = np.append(p.offsets, M + r)
    return Arrays(p.mu_q, p.Sq, np.concatenate((p.J, A)), np.concatenate((p.b, b)), S, offsets)


def _eq_one_step(
    p: Problem | Arrays, A: np.ndarray, bA: np.ndarray, mode: int, problem: Problem
) -> Solution:
    """The checked one-step answer with the equality limits ``A x = b`` held exactly
    (``p``: the arrays solved, ``problem``: the problem the errors name).

    Fast path: the equalities as a task of covariance 0 (the limit of a vanishing covariance,
    taken exactly) in the covariance form, accepted when the backward error of its
    optimality conditions, the rows ``A x = b`` included, is at most :data:`ETA_TOL`;
    rows that a pivoted Cholesky factorisation of ``A Σ_q Aᵀ`` finds redundant are left out
    of the solve and the answer is then held to all of them (:data:`CONSISTENCY_TOL`).
    Otherwise the null-space parametrisation ``x = x_p + Z z`` (``_equalities``: a pivoted
    QR of ``Aᵀ``, redundant rows checked for consistency): the prior conditioned on the
    equalities is ``z ~ N(z_0, L_22 L_22ᵀ)`` (``L`` the lower square root of ``Qᵀ Σ_q Q``),
    the tasks become ``J_i Z z + (J_i x_p + bias_i)``, and that system goes through the
    checked one-step path (:func:`_one_step`, its square-root fallbacks and refusals).
    """
    rows = _independent_rows(A, p.Sq)
    aug = _exact_rows(p, A, bA, rows)
    qdd = np.empty(aug.mu_q.shape[0])
    status, eta = _kernels.bayes_one_step(aug.mu_q, aug.Sq, aug.J, aug.b, aug.S, qdd)
    res = row_residual(A, bA, qdd) if status == _kernels.OK and eta <= ETA_TOL else np.inf
    if res <= CONSISTENCY_TOL:  # eta bounds the rows solved; res also the ones left out
        if mode:
            sampled = mode == 2

            def cov():
                return _kernels.posterior_cov(aug.Sq, aug.J, aug.S, sampled)
        else:
            cov = None
        info = {
            "form": "one_step",
            "form_used": "covariance",
            "eta": eta,
            "equality_residual": res,
        }
        return Solution(qdd, cov, "optimal", info)
    eq = Equalities(A, bA, problem)  # InfeasibleError when the rows are inconsistent
    n, k = p.n, eq.rank
    Q, x_p = eq.Q, eq.x_p
    Lq = _stacked.cholesky_lower(p.Sq)
    if Lq is None:
        Lq = _stacked.psd_sqrt(p.Sq)
    Lt = np.linalg.qr(Lq.T @ Q, mode="r").T  # lower, Lt Ltᵀ = Qᵀ Σ_q Q
    d = Q.T @ (p.mu_q - x_p)
    L11 = Lt[:k, :k]
    dg = np.abs(np.diag(L11))
    if k and not dg.min() > 1e-12 * max(float(np.abs(Lt).max()), 1e-300):
        raise SolverError(
            "bayesian: the prior has no spread in a direction the equality limits fix "
            "(Qᵀ Σ_q Q is singular on the rows of A); make Σ_q positive definite",
            problem=problem,
            status="singular",
            backend="nullspace_param",
        )
    Z = Q[:, k:]
    if k == n:  # the equalities fix x
        x = x_p.copy()
        sol_info = {"form_used": "equalities"}
        cov = (lambda: np.zeros((n, n))) if mode else None
    else:
        w1 = _stacked._solve_tri(L11, d[:k], lower=True)
        z0 = d[k:] - Lt[k:, :k] @ w1
        L22 = Lt[k:, k:]
        # the system in z (n − k,)
        red = Arrays(z0, L22 @ L22.T, p.J @ Z, p.b - p.J @ x_p, p.S, p.offsets)
        try:
            sol = _one_step(red, mode, problem)
        except SolverError as err:
            raise type(err)(
                f"{err} (on the null space of the equality limits)",
                problem=problem,
                status=err.status,
                backend="nullspace_param",
            ) from None
        x = x_p + Z @ sol.qdd
        sol_info = {"form_used": "nullspace_param+" + sol.info["form_used"]}
        sol_info.update({k_: v for k_, v in sol.info.items() if k_ in ("eta", "error_bound")})

        def cov(sol=sol):
            c = sol.cov
            return None if c is None else Z @ c @ Z.T

        cov = cov if mode else None
    res = row_residual(A, bA, x)
    if not res <= CONSISTENCY_TOL:
        raise SolverError(
            f"bayesian: the answer misses an equality row by {res:.3g} of its scale "
            f"(tolerance {CONSISTENCY_TOL:g})",
            problem=problem,
            status="inaccurate",
            backend="nullspace_param",
        )
    info = {"form": "one_step", "eta_covariance_form": eta, "equality_residual": res, **sol_info}
    info.setdefault("eta", 0.0)
    return Solution(x, cov, "optimal", info)


def _non_finite(problem: Problem, form: str) -> SolverError:
    return SolverError(
        "bayesian: the command is not finite (overflow: covariances or targets out of scale)",
        problem=problem,
        status="non-finite",
        backend=form,
    )


def bayesian_reference(problem: Problem) -> np.ndarray:
    """The information form ``Λ⁻¹ (Σ_q⁻¹ μ_q + Σ J_iᵀ Σ_i⁻¹ b_i)`` in plain numpy (tests)."""
    Sq_inv = np.linalg.inv(problem.prior.cov)
    S_inv = np.linalg.inv(problem.S) if problem.S.size else problem.S
    Lam = Sq_inv + problem.J.T @ S_inv @ problem.J
    return np.linalg.solve(Lam, Sq_inv @ problem.prior.mean + problem.J.T @ S_inv @ problem.b)
