"""Square-root forms of the Bayesian combination, for problems the covariance form loses.

The covariance form (``_kernels.bayes_one_step``) solves with ``A = S + J Σ_q Jᵀ``; when task
covariances are tiny on more task rows than ``A`` has independent directions (conflicting or
redundant near-exact tasks), ``A`` is nearly singular and its Cholesky solve loses the answer
although the problem itself is well posed. The forms here work with square roots
``Σ_q = L_q L_qᵀ``, ``S = L_S L_Sᵀ`` and orthogonal factorisations, whose condition number is
the square root of that of ``A`` or of the information matrix (math.md §4):

``stacked``
    ``qdd = μ_q + L_q z``, ``z = argmin |z|² + |W z − c|²`` with ``W = L_S⁻¹ J L_q`` and
    ``c = L_S⁻¹ (b − J μ_q)``: the whitened stacked least-squares problem
    ``[W; I] z ≈ [c; 0]``, solved by a Householder QR. Needs ``Σ_q`` and ``S`` positive
    definite; accurate when ``W`` has full column rank (near-exact tasks that fix every joint).
``min_norm``
    ``(z, e) = argmin |z|² + |e|²`` subject to ``J L_q z − L_S e = b − J μ_q``: the
    minimum-norm solution through a QR of ``[J L_q, −L_S]ᵀ``. Takes semi-definite
    covariances (an exact task has ``L_S = 0``); needs ``A`` positive definite.

Each returns the command with the backward error of its own optimality conditions; the
caller decides whether that is small enough. These run on numpy/LAPACK: they are the slow,
robust path, taken only when the fast path's check fails.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import scipy.linalg

from wbc.solvers import _kernels
from wbc.solvers._types import Arrays, Problem


def _solve_tri(
    T: np.ndarray, B: np.ndarray, lower: bool = False, trans: str = "N", check_finite=False
) -> np.ndarray:
    """``T⁻¹ B`` (``trans="T"``: ``T⁻ᵀ B``) for a triangular ``T``, ``B`` (k,) or (k, c), by
    the compiled substitution of ``_kernels`` (``scipy.linalg.solve_triangular`` estimates
    the condition number first, and LAPACK's threaded ``trsm`` can wait milliseconds for
    its threads on a busy machine). A zero on the diagonal gives inf/NaN entries, which the
    callers' checks refuse."""
    del check_finite
    vec = B.ndim == 1
    Bm = np.ascontiguousarray(B.reshape(-1, 1) if vec else B, dtype=float)
    with np.errstate(all="ignore"):
        X = _kernels.tri_solve(np.ascontiguousarray(T, dtype=float), Bm, bool(lower), trans == "T")
    return X[:, 0] if vec else X


#: Unit roundoff of float64, times a safety factor of 10 for the constants of the bounds.
_U = 10.0 * np.finfo(float).eps


def cholesky_lower(A: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor of a symmetric matrix, or None when it is not positive definite."""
    if A.shape[0] == 0:
        return np.zeros((0, 0))
    try:
        L = scipy.linalg.cholesky(A, lower=True, check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(L)) or not np.all(np.diag(L) > 0.0):
        return None
    return L


def psd_sqrt(A: np.ndarray) -> np.ndarray:
    """A square root ``L`` with ``L Lᵀ = A`` of a symmetric positive semi-definite matrix
    (eigen-decomposition; eigenvalues below zero by rounding are taken as zero)."""
    if A.shape[0] == 0:
        return np.zeros((0, 0))
    w, V = np.linalg.eigh(A)
    return V * np.sqrt(np.clip(w, 0.0, None))


def task_factor(problem: Problem, definite: bool) -> np.ndarray | None:
    """Block-diagonal square root of the stacked task covariance ``S`` (M, M): Cholesky
    factors per task when ``definite`` (None if one is not positive definite), else
    eigen-decomposition square roots."""
    p = problem
    m = p.S.shape[0]
    LS = np.zeros((m, m))
    for o0, o1 in zip(p.offsets[:-1], p.offsets[1:]):
        blk = p.S[o0:o1, o0:o1]
        L = cholesky_lower(blk) if definite else psd_sqrt(blk)
        if L is None:
            return None
        LS[o0:o1, o0:o1] = L
    return LS


class Stacked:
    """Result of a square-root form: ``qdd`` (n,), ``eta`` (backward error of its optimality
    conditions), ``error_bound`` (a first-order bound on ``|qdd − exact| / |qdd|`` from the
    perturbation theory of the form and the condition number of its triangular factor),
    ``cov(sampled)`` the posterior covariance (n, n), computed on request."""

    __slots__ = ("cov", "error_bound", "eta", "form", "qdd")

    def __init__(
        self,
        form: str,
        qdd: np.ndarray,
        eta: float,
        error_bound: float,
        cov: Callable[[bool], np.ndarray],
    ):
        self.form = form
        self.qdd = qdd
        self.eta = eta
        self.error_bound = error_bound
        self.cov = cov


def stacked(problem: Problem, Lq: np.ndarray, LS: np.ndarray) -> Stacked:
    """The whitened stacked least-squares form (module docstring), ``Σ_q``, ``S`` definite.

    ``eta`` is the backward error of its normal equations ``z + Wᵀ (W z − c) = 0`` relative to
    ``‖[W; I]‖_F ‖(W z − c, z)‖`` (the least-squares optimality test of LSQR).
    """
    p = problem
    n, m = p.n, p.J.shape[0]
    W = _solve_tri(LS, p.J @ Lq, lower=True, check_finite=False)  # (M, n)
    c = _solve_tri(LS, p.b - p.J @ p.mu_q, lower=True, check_finite=False)  # (M,)
    Q, R = np.linalg.qr(np.concatenate([W, np.eye(n)], axis=0))  # (M+n, n), (n, n)
    with np.errstate(all="ignore"):
        z = _solve_tri(R, Q[:m].T @ c, check_finite=False)
        qdd = p.mu_q + Lq @ z
        e = W @ z - c
        g = z + W.T @ e
        scale = np.sqrt(np.sum(W * W) + n) * np.sqrt(e @ e + z @ z)
        eta = float(np.linalg.norm(g) / scale) if scale > 0.0 else float(np.linalg.norm(g) > 0)
        # least-squares perturbation bound (Golub & Van Loan, Thm. 5.3.1) for [W; I] z ≈ [c; 0]:
        # |δz| ≲ u (κ |z| + κ² |residual| / |[W; I]|), residual = (W z − c, z)
        sv = np.linalg.svd(R, compute_uv=False)
        kappa = sv[0] / sv[-1]
        dz = _U * (kappa * np.linalg.norm(z) + kappa**2 * np.sqrt(e @ e + z @ z) / sv[0])
        bound = float(np.linalg.norm(Lq, 2) * dz / np.linalg.norm(qdd))
    if not (np.all(np.isfinite(qdd)) and np.isfinite(eta) and np.isfinite(bound)):
        eta = bound = np.inf

    def cov(sampled: bool) -> np.ndarray:
        T = _solve_tri(R, Lq.T, trans="T", check_finite=False).T  # L_q R⁻¹ (n, n)
        post = T @ T.T  # (Σ_q⁻¹ + Jᵀ S⁻¹ J)⁻¹ = L_q (RᵀR)⁻¹ L_qᵀ
        if sampled:  # + post Jᵀ S⁻¹ J post = (T Q_topᵀ)(T Q_topᵀ)ᵀ, since W R⁻¹ = Q_top
            Y = T @ Q[:m].T
            post = post + Y @ Y.T
        return 0.5 * (post + post.T)

    return Stacked("stacked", qdd, eta, bound, cov)


def min_norm(problem: Problem, Lq: np.ndarray, LS: np.ndarray) -> Stacked:
    """The minimum-norm form (module docstring); ``L_q``, ``L_S`` any square roots.

    ``eta`` is the largest backward error of its constraint rows
    ``J L_q z − L_S e = b − J μ_q``, each against its own scale ``|C_i| |w| + |r_i|``
    (``w = (z, e)`` is in the row space of ``C`` by construction, the other condition).
    """
    p = problem
    n, m = p.n, p.J.shape[0]
    C = np.concatenate([p.J @ Lq, -LS], axis=1)  # (M, n+M)
    r = p.b - p.J @ p.mu_q
    Q, R = np.linalg.qr(C.T)  # (n+M, M), (M, M)
    d = np.abs(np.diag(R))
    if m and not d.min() > np.finfo(float).eps * max(d.max(), 1e-300) * m:
        # A = C Cᵀ = RᵀR is singular to working precision: no unique answer
        return Stacked("min_norm", p.mu_q, np.inf, np.inf, lambda sampled: None)
    with np.errstate(all="ignore"):
        y = _solve_tri(R, r, trans="T", check_finite=False)
        w = Q @ y
        qdd = p.mu_q + Lq @ w[:n]
        res = np.abs(C @ w - r)
        scale = np.abs(C) @ np.abs(w) + np.abs(r)
        ratio = np.where(res > 0.0, res / np.where(scale > 0.0, scale, 1e-300), 0.0)
        eta = float(np.max(ratio, initial=0.0))
        # minimum-norm perturbation bound for a full-row-rank C: |δw| ≲ u κ(C) |w| (κ(C) = κ(R))
        sv = np.linalg.svd(R, compute_uv=False)
        dw = _U * sv[0] / sv[-1] * np.linalg.norm(w)
        bound = float(np.linalg.norm(Lq, 2) * dw / np.linalg.norm(qdd))
    if not (np.all(np.isfinite(qdd)) and np.isfinite(eta) and np.isfinite(bound)):
        eta = bound = np.inf

    def cov(sampled: bool) -> np.ndarray:
        Qt, Qb = Q[:n], Q[n:]  # (n, M), (M, M)
        B = Lq @ Qt  # Σ_q Jᵀ A⁻¹ J Σ_q = B Bᵀ
        post = Lq @ Lq.T - B @ B.T
        if sampled:  # + K S Kᵀ with K L_S = −L_q Q_top Q_botᵀ
            Y = B @ Qb.T
            post = post + Y @ Y.T
        return 0.5 * (post + post.T)

    return Stacked("min_norm", qdd, eta, bound, cov)


def _perturbed(problem: Problem | Arrays, rel: float) -> Arrays:
    """``problem``'s arrays with every entry of ``J``, ``b``, ``S``, ``Σ_q`` and ``μ_q``
    multiplied by ``1 + rel · N(0, 1)`` (covariances kept symmetric), by a fixed seed
    (reproducible)."""
    rng = np.random.default_rng(0x5EED)

    def f(a):
        return a * (1.0 + rel * rng.standard_normal(a.shape))

    def fs(a):
        d = rel * rng.standard_normal(a.shape)
        return a * (1.0 + 0.5 * (d + d.T))

    J, b, S = f(problem.J), f(problem.b), fs(problem.S)
    return Arrays(f(problem.mu_q), fs(problem.Sq), J, b, S, problem.offsets)


#: Relative size of the perturbation of the data by which the sensitivity of an answer is
#: estimated (a few units of rounding of float64).
PERTURBATION = 1e-15


def sensitivity(problem: Problem, res: Stacked) -> float:
    """How far the answer of ``res``'s form moves, relative to its size, when the data are
    perturbed by :data:`PERTURBATION` (a few roundings): an empirical estimate of the error
    that float64 data and arithmetic leave in it, which catches what the first-order bounds
    miss (the square-root forms are backward stable, so their residuals cannot tell)."""
    q = _perturbed(problem, PERTURBATION)
    Lq = cholesky_lower(q.Sq) if res.form == "stacked" else None
    if res.form == "stacked":
        LS = task_factor(q, definite=True)
        if Lq is None or LS is None:
            return np.inf
        other = stacked(q, Lq, LS)
    else:
        Lq = cholesky_lower(q.Sq)
        LS = task_factor(q, definite=True) if Lq is not None else None
        other = min_norm(
            q,
            Lq if Lq is not None else psd_sqrt(q.Sq),
            LS if LS is not None else task_factor(q, definite=False),
        )
    d = np.linalg.norm(other.qdd - res.qdd)
    return float(d / np.linalg.norm(res.qdd)) if np.all(np.isfinite(other.qdd)) else np.inf


def robust(problem: Problem) -> Iterator[Stacked]:
    """The square-root forms that apply to ``problem``, in order of preference, each computed
    only when the caller asks for the next (the first one accepted ends the search)."""
    p = problem
    Lq = cholesky_lower(p.Sq)
    LS = task_factor(p, definite=True) if Lq is not None else None
    if Lq is not None and LS is not None:
        yield stacked(p, Lq, LS)
    yield min_norm(
        p,
        Lq if Lq is not None else psd_sqrt(p.Sq),
        LS if LS is not None else task_factor(p, definite=False),
    )
