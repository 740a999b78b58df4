"""Compiled small dense algebra for the Bayesian combination (numba, cached on disk).

At the sizes of whole-body control (n ≲ 40, a few tasks of m ≲ 6) the time of a numpy
implementation is Python overhead, not arithmetic; these kernels do one solve in one call.

The kernels are compiled for one signature (float64, C-contiguous; see ``Problem``, which
guarantees that layout) and called through their compiled entry points, which skips numba's
per-call type dispatch (about 1 µs of the few µs a solve takes). They trust their input
(validated when the Problem was built) and report a failed Cholesky factorisation (a matrix
that is not positive definite) or a non-finite result by a status code, never by garbage.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

_V = types.float64[::1]  # (k,) C-contiguous
_M = types.float64[:, ::1]  # (r, c) C-contiguous
_I = types.int64[::1]

#: Below this many multiply-adds a product is done in plain loops (a BLAS call costs more).
_BLAS_MIN = 4000
_SYM_BLAS_MIN = 10**9

#: Floating-point flags of the one-step kernels: reassociation (vectorised sums) and fused
#: multiply-adds; not the flags that assume no NaN or inf (their checks rely on them).
_FM = {"reassoc", "contract"}


def _entry(dispatcher):
    """The compiled entry point of a kernel compiled for exactly one signature."""
    (sig,) = dispatcher.signatures
    return dispatcher.overloads[sig].entry_point


@njit(cache=True, fastmath=_FM)
def _matmul(A, B):
    """A @ B for C-contiguous A (r, k), B (k, c)."""
    r, k = A.shape
    c = B.shape[1]
    if r * k * c >= _BLAS_MIN:
        return A @ B
    out = np.zeros((r, c))
    for i in range(r):
        for p in range(k):
            a = A[i, p]
            for j in range(c):
                out[i, j] += a * B[p, j]
    return out


@njit(cache=True, fastmath=_FM)
def _sym_into(A, B, S, out):
    """``out`` (r, r) = S + A @ Bᵀ for a result known to be symmetric (A, B (r, k)
    C-contiguous): the lower triangle by sums, four rows of ``B`` at a time (they share the
    loads of a row of ``A``), mirrored (exactly symmetric)."""
    r, k = A.shape
    for i in range(r):
        a = A[i]
        j = 0
        while j + 3 <= i:
            b0, b1, b2, b3 = B[j], B[j + 1], B[j + 2], B[j + 3]
            s0 = s1 = s2 = s3 = 0.0
            for p in range(k):
                ap = a[p]
                s0 += ap * b0[p]
                s1 += ap * b1[p]
                s2 += ap * b2[p]
                s3 += ap * b3[p]
            out[i, j] = S[i, j] + s0
            out[i, j + 1] = S[i, j + 1] + s1
            out[i, j + 2] = S[i, j + 2] + s2
            out[i, j + 3] = S[i, j + 3] + s3
            j += 4
        while j <= i:
            bj = B[j]
            s0 = 0.0
            for p in range(k):
                s0 += a[p] * bj[p]
            out[i, j] = S[i, j] + s0
            j += 1
    for i in range(r):
        for j in range(i):
            out[j, i] = out[i, j]


@njit(cache=True, fastmath=_FM)
def _matmul_bt_sym(A, B, S):
    """S + A @ Bᵀ for a result known to be symmetric (A, B (r, k) C-contiguous); only the
    lower triangle is exact (the BLAS branch leaves rounding-level asymmetry above it)."""
    r, k = A.shape
    if r * r * k >= _SYM_BLAS_MIN:
        out = A @ B.T
        out += S
        return out
    out = np.empty((r, r))
    for i in range(r):
        for j in range(i + 1):
            s = S[i, j]
            for p in range(k):
                s += A[i, p] * B[j, p]
            out[i, j] = s
            out[j, i] = s
    return out


@njit(cache=True, fastmath=_FM)
def _cholesky(A, L):
    """Lower Cholesky factor of A into L; False when A is not positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, fastmath=_FM)
def _cho_solve_vec(L, x):
    """Solve (L Lᵀ) y = x in place; x (n,)."""
    n = x.shape[0]
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= L[i, j] * x[j]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= L[j, i] * x[j]
        x[i] = s / L[i, i]


@njit(cache=True, fastmath=_FM)
def _cho_solve_vec_inv(L, dinv, x):
    """Solve (L Lᵀ) y = x in place, ``dinv`` the reciprocals of L's diagonal: the two
    substitutions are chains of dependent steps, and a multiplication is several times
    shorter than a division on the chain."""
    n = x.shape[0]
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= L[i, j] * x[j]
        x[i] = s * dinv[i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= L[j, i] * x[j]
        x[i] = s * dinv[i]


@njit(cache=True, fastmath=_FM)
def _cho_solve_rows(L, X):
    """Solve (L Lᵀ) Y = X in place, row-oriented; X (n, k) C-contiguous."""
    n, k = X.shape
    for i in range(n):
        for j in range(i):
            a = L[i, j]
            for c in range(k):
                X[i, c] -= a * X[j, c]
        d = 1.0 / L[i, i]
        for c in range(k):
            X[i, c] *= d
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            a = L[j, i]
            for c in range(k):
                X[i, c] -= a * X[j, c]
        d = 1.0 / L[i, i]
        for c in range(k):
            X[i, c] *= d


#: Kernel status codes.
OK, NOT_POSITIVE_DEFINITE, NON_FINITE = 0, 1, 2


@njit(cache=True)
def _finite(v):
    """Whether every entry of the 1-D array v is finite."""
    for x in v:
        if not np.isfinite(x):
            return False
    return True


@njit(cache=True)
def _condition(A):
    """Condition number (2-norm) of a symmetric positive definite matrix (inf for a matrix
    that is not finite or not positive definite: LAPACK is never handed a NaN)."""
    for x in A.ravel():
        if not np.isfinite(x):
            return np.inf
    w = np.linalg.eigvalsh(A)
    if w[0] <= 0.0:
        return np.inf
    return w[-1] / w[0]


@njit(cache=True, fastmath=_FM)
def _task_rows_eta(J, b, S, x, lam):
    """Backward error of the task rows of the optimality conditions, ``J x + S λ = b``.

    Each row's residual is measured against that row's own scale,
    ``Σ_j |J_ij x_j| + Σ_k |S_ik λ_k| + |b_i|``: the largest ratio is returned (0 when every
    row holds exactly; inf when a row with zero scale does not hold). O(M n + M²).
    """
    m, n = J.shape
    eta = 0.0
    for i in range(m):
        r = b[i]
        s = abs(r)
        for j in range(n):
            v = J[i, j] * x[j]
            r -= v
            s += abs(v)
        for k in range(m):
            v = S[i, k] * lam[k]
            r -= v
            s += abs(v)
        e = abs(r)
        if e > 0.0:
            if s > 0.0:
                if e > eta * s:
                    eta = e / s
            else:
                return np.inf
    return eta


@njit(types.Tuple((types.int64, types.float64))(_V, _M, _M, _V, _M, _V), cache=True, fastmath=_FM)
def _bayes_one_step(mu_q, Sq, J, b, S, qdd):
    """All tasks at once, covariance form: ``qdd = μ_q + Σ_q Jᵀ λ`` with
    ``λ = A⁻¹ (b − J μ_q)``, ``A = S + J Σ_q Jᵀ``, written into ``qdd`` (n,).

    Returns (status, eta). ``eta`` is the backward error of the optimality conditions
    ``qdd = μ_q + Σ_q Jᵀ λ`` (exact by construction) and ``J qdd + S λ = b``
    (:func:`_task_rows_eta`): large when ``A`` is so ill-conditioned that its Cholesky solve
    lost the answer (tiny covariances on more task rows than joints, conflicting exact
    tasks). Only scalars are returned (boxing arrays costs more than the arithmetic at
    these sizes); :func:`_posterior_cov` recomputes the factors when the covariance is read.
    """
    m, n = J.shape
    mm = m * m
    JS = _matmul(J, Sq)
    ws = np.empty(2 * mm + 2 * m)  # one allocation for A, L, λ, 1 / diag L
    A = ws[:mm].reshape((m, m))  # (M, M)
    L = ws[mm : 2 * mm].reshape((m, m))
    r = ws[2 * mm : 2 * mm + m]
    dinv = ws[2 * mm + m :]
    _sym_into(JS, J, S, A)
    for j in range(n):
        qdd[j] = mu_q[j]
    if not _cholesky(A, L):
        return NOT_POSITIVE_DEFINITE, np.inf
    for i in range(m):
        dinv[i] = 1.0 / L[i, i]
    for i in range(m):
        s = b[i]
        for j in range(n):
            s -= J[i, j] * mu_q[j]
        r[i] = s
    _cho_solve_vec_inv(L, dinv, r)  # λ
    for i in range(m):
        ri = r[i]
        for j in range(n):
            qdd[j] += ri * JS[i, j]
    if not (_finite(qdd) and _finite(r)):
        return NON_FINITE, np.inf
    return OK, _task_rows_eta(J, b, S, qdd, r)


@njit(_M(_M, _M, _M, types.boolean), cache=True, fastmath=_FM)
def _posterior_cov(Sq, J, S, sampled):
    """``Σ_q − (JΣ_q)ᵀ A⁻¹ (JΣ_q)``, plus ``K S Kᵀ`` with ``K = (A⁻¹ J Σ_q)ᵀ`` if sampled
    (``A = S + J Σ_q Jᵀ``, factored again: the same arithmetic as :func:`_bayes_one_step`,
    which succeeded on these arrays)."""
    m = J.shape[0]
    JS = _matmul(J, Sq)
    A = _matmul_bt_sym(JS, J, S)
    L = np.empty((m, m))
    if not _cholesky(A, L):
        return np.full(Sq.shape, np.nan)
    Y = JS.copy()
    _cho_solve_rows(L, Y)  # (M, n) = A⁻¹ J Σ_q
    cov = Sq - np.ascontiguousarray(JS.T) @ Y
    if sampled:
        cov += np.ascontiguousarray(Y.T) @ (S @ Y)
    return 0.5 * (cov + cov.T)


@njit(
    types.Tuple((types.int64, types.int64, _V, _M, _V))(
        _V, _M, _M, _V, _M, _I, types.float64, types.boolean, types.boolean
    ),
    cache=True,
)
def _bayes_recursive(mu_q, Sq, J, b, S, offsets, max_cond, sampled, want_cond):
    """Condition on the tasks one after another (paper Sec. III-C), in the given order.

    Each step uses the posterior of the previous one as its prior. With ``max_cond > 0`` the
    recursion stops before the first task whose ``Σ_i + J_i Σ J_iᵀ`` has a larger condition
    number. With ``sampled`` the spread that sampling each task adds is propagated through
    the later updates: ``V ← (I − K J) V (I − K J)ᵀ + K Σ_i Kᵀ``.
    Returns (status, n_used, qdd (n,), cov (n, n), cond (k,)).
    """
    n = mu_q.shape[0]
    k = offsets.shape[0] - 1
    mu = mu_q.copy()
    Sig = Sq.copy()
    V = np.zeros((n, n))
    cond = np.full(k, np.nan)
    for t in range(k):
        o0 = offsets[t]
        o1 = offsets[t + 1]
        m = o1 - o0
        Ji = np.ascontiguousarray(J[o0:o1])
        Si = np.ascontiguousarray(S[o0:o1, o0:o1])
        JS = _matmul(Ji, Sig)  # (m, n)
        A = _matmul_bt_sym(JS, Ji, Si)
        if want_cond or max_cond > 0.0:
            cond[t] = _condition(A)
            if max_cond > 0.0 and not cond[t] <= max_cond:
                return (OK if _finite(mu) else NON_FINITE), t, mu, Sig + V, cond
        L = np.empty((m, m))
        if not _cholesky(A, L):
            return NOT_POSITIVE_DEFINITE, t, mu, Sig, cond
        r = b[o0:o1] - Ji @ mu
        _cho_solve_vec(L, r)
        Y = JS.copy()
        _cho_solve_rows(L, Y)  # (m, n) = A⁻¹ J_i Σ; gain K = Yᵀ
        mu += r @ JS
        YT = np.ascontiguousarray(Y.T)
        if sampled:
            P = np.eye(n) - YT @ Ji
            V = P @ V @ np.ascontiguousarray(P.T) + YT @ (Si @ Y)
        Sig = Sig - np.ascontiguousarray(JS.T) @ Y
        Sig = 0.5 * (Sig + Sig.T)
    if sampled:
        Sig = Sig + 0.5 * (V + V.T)
    return (OK if _finite(mu) else NON_FINITE), k, mu, Sig, cond


@njit(types.Tuple((types.int64, _V))(_V, _M, _V, types.float64), cache=True)
def _damped_least_squares(mu_q, J, b, lam):
    """``qdd = μ_q + (JᵀJ + λI)⁻¹ Jᵀ (b − J μ_q)`` (normal-equation form, n × n solve)."""
    n = mu_q.shape[0]
    JT = np.ascontiguousarray(J.T)
    A = _matmul(JT, J)
    for i in range(n):
        A[i, i] += lam
    x = JT @ (b - J @ mu_q)
    L = np.empty((n, n))
    if not _cholesky(A, L):
        return NOT_POSITIVE_DEFINITE, mu_q
    _cho_solve_vec(L, x)
    qdd = mu_q + x
    return (OK if _finite(qdd) else NON_FINITE), qdd


@njit(cache=True)
def _norm_inf(A):
    """‖A‖_∞, the largest absolute row sum."""
    best = 0.0
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += abs(A[i, j])
        if s > best:
            best = s
    return best


@njit(types.Tuple((types.int64, _M, _V, types.float64))(_V, _M, _M, _V, _M, _I), cache=True)
def _information_form(mu_q, Sq, J, b, S, offsets):
    """QP objective ``P = Σ_q⁻¹ + Σ J_iᵀ Σ_i⁻¹ J_i``, ``q = −(Σ_q⁻¹ μ_q + Σ J_iᵀ Σ_i⁻¹ b_i)``.

    Returns (bad, P (n, n), q (n,), kappa); ``bad`` is −1 on success, −2 when Σ_q is not
    positive definite, i when the covariance of task i is not. ``kappa = ‖P‖_∞ ‖Σ_q‖_∞`` bounds
    the condition number of ``P`` (``‖P‖₂ ≤ ‖P‖_∞`` for a symmetric matrix, and
    ``λ_min(P) ≥ λ_min(Σ_q⁻¹) ≥ 1 / ‖Σ_q‖_∞``).
    """
    n = mu_q.shape[0]
    L = np.empty((n, n))
    P = np.eye(n)
    if not _cholesky(Sq, L):
        return -2, P, mu_q, np.inf
    _cho_solve_rows(L, P)  # Σ_q⁻¹
    q = -(P @ mu_q)
    for t in range(offsets.shape[0] - 1):
        o0 = offsets[t]
        o1 = offsets[t + 1]
        m = o1 - o0
        Ji = np.ascontiguousarray(J[o0:o1])
        Li = np.empty((m, m))
        if not _cholesky(np.ascontiguousarray(S[o0:o1, o0:o1]), Li):
            return t, P, q, np.inf
        X = Ji.copy()
        _cho_solve_rows(Li, X)  # Σ_i⁻¹ J_i
        P += np.ascontiguousarray(Ji.T) @ X
        q -= b[o0:o1] @ X
    P = 0.5 * (P + P.T)
    return -1, P, q, _norm_inf(P) * _norm_inf(Sq)


@njit(cache=True)
def _row_violation(G, h, x, nx, equality, worst):
    """Largest ``(G_i x − h_i) / (‖G_i‖ nx + |h_i|)`` (absolute value for equalities) over
    the rows, and ``worst``; inf for a violated row of zero scale."""
    for i in range(G.shape[0]):
        r = -h[i]
        g2 = 0.0
        for j in range(G.shape[1]):
            r += G[i, j] * x[j]
            g2 += G[i, j] * G[i, j]
        if equality:
            r = abs(r)
        if r > 0.0:
            sc = np.sqrt(g2) * nx + abs(h[i])
            if not sc > 0.0:
                return np.inf
            if r > worst * sc:
                worst = r / sc
    return worst


@njit(types.float64(_V, _V, _M, _V, _M, _V, _V), cache=True)
def _limit_violation(lo, hi, G, h, A, b, x):
    """Largest violation of a limit row by ``x``, each row against its own scale: bounds
    ``lo <= x <= hi`` (non-finite entries are no bound) against ``‖x‖ + |bound|``, rows
    ``G x <= h`` and ``A x = b`` against ``‖G_i‖ ‖x‖ + |h_i|``. 0 when all hold."""
    nx = 0.0
    for v in x:
        nx += v * v
    nx = np.sqrt(nx)
    worst = 0.0
    for j in range(lo.shape[0]):
        if np.isfinite(lo[j]) and lo[j] - x[j] > 0.0:
            worst = max(worst, (lo[j] - x[j]) / (nx + abs(lo[j])))
    for j in range(hi.shape[0]):
        if np.isfinite(hi[j]) and x[j] - hi[j] > 0.0:
            worst = max(worst, (x[j] - hi[j]) / (nx + abs(hi[j])))
    worst = _row_violation(G, h, x, nx, False, worst)
    return _row_violation(A, b, x, nx, True, worst)


@njit(types.UniTuple(types.float64, 4)(_M, _V, _M, _V, _M, _V, _V, _V, _V, _V, _V, _V), cache=True)
def _kkt(P, q, G, h, A, b, lb, ub, w, z, y, zb):
    """Relative KKT residuals (stationarity, primal, dual, complementarity) of
    ``min ½ wᵀPw + qᵀw`` s.t. ``G w <= h``, ``A w = b``, ``lb <= w <= ub`` at the primal
    ``w`` and duals ``z``, ``y``, ``zb`` (qpsolvers' signs: ``zb > 0`` at an upper bound).
    Empty arrays stand for absent parts (``lb``/``ub`` with ±inf entries: no bound there).
    See ``_qp.kkt_residuals``."""
    n = w.shape[0]
    stat = np.empty(n)
    scale = 0.0
    for i in range(n):
        s = q[i]
        a = 0.0
        for j in range(n):
            a += P[i, j] * w[j]
        stat[i] = s + a
        scale = max(scale, abs(a), abs(s))
    gt = np.zeros(n)
    for k in range(G.shape[0]):
        for i in range(n):
            gt[i] += G[k, i] * z[k]
    at = np.zeros(n)
    for k in range(A.shape[0]):
        for i in range(n):
            at[i] += A[k, i] * y[k]
    for i in range(n):
        stat[i] += gt[i] + at[i]
        scale = max(scale, abs(gt[i]), abs(at[i]))
        if zb.shape[0]:
            stat[i] += zb[i]
            scale = max(scale, abs(zb[i]))
    st = 0.0
    for i in range(n):
        st = max(st, abs(stat[i]))
    inv = 1.0 / scale if scale > 0.0 else 1.0
    st = st * inv if scale > 0.0 else st
    nw = 0.0
    for v in w:
        nw += v * v
    nw = np.sqrt(nw)
    primal = _row_violation(G, h, w, nw, False, 0.0)
    primal = _row_violation(A, b, w, nw, True, primal)
    dual = 0.0
    comp = 0.0
    for k in range(G.shape[0]):
        r = h[k]
        g2 = 0.0
        for j in range(n):
            r -= G[k, j] * w[j]
            g2 += G[k, j] * G[k, j]
        gn = np.sqrt(g2)
        rs = gn * nw + abs(h[k])
        slack = r / rs if rs > 0.0 else 0.0
        mult = z[k] * gn * inv
        dual = max(dual, -mult)
        comp = max(comp, abs(slack * mult))
    if zb.shape[0]:
        for j in range(n):
            m = zb[j] * inv
            if m > 0.0:  # an upper-bound multiplier
                if j < ub.shape[0] and np.isfinite(ub[j]):
                    rs = nw + abs(ub[j])
                    comp = max(comp, abs(ub[j] - w[j]) / rs * m if rs > 0.0 else 0.0)
                else:
                    dual = max(dual, m)
            elif m < 0.0:
                if j < lb.shape[0] and np.isfinite(lb[j]):
                    rs = nw + abs(lb[j])
                    comp = max(comp, abs(w[j] - lb[j]) / rs * -m if rs > 0.0 else 0.0)
                else:
                    dual = max(dual, -m)
        for j in range(ub.shape[0]):
            if np.isfinite(ub[j]) and w[j] - ub[j] > 0.0:
                primal = max(primal, (w[j] - ub[j]) / (nw + abs(ub[j])))
        for j in range(lb.shape[0]):
            if np.isfinite(lb[j]) and lb[j] - w[j] > 0.0:
                primal = max(primal, (lb[j] - w[j]) / (nw + abs(lb[j])))
    return st, primal, dual, comp


@njit(types.float64(_V, _V), cache=True)
def _rel_diff(a, b):
    """``max|a − b| / max|b|`` (``max|a − b|`` when ``b`` is 0; inf if either is not finite)."""
    d = 0.0
    s = 0.0
    for i in range(a.shape[0]):
        e = abs(a[i] - b[i])
        if not np.isfinite(e):
            return np.inf
        d = max(d, e)
        s = max(s, abs(b[i]))
    return d / s if s > 0.0 else d


@njit(_M(_M, _M, types.boolean, types.boolean), cache=True)
def _tri_solve(T, B, lower, trans):
    """``op(T)⁻¹ B`` for a triangular ``T`` (k, k) and ``B`` (k, c), ``op`` the transpose if
    ``trans``: plain substitution loops (for the small matrices of the square-root forms a
    BLAS ``trsm`` costs more, and a threaded one can wait milliseconds for its threads)."""
    k, c = B.shape
    X = B.copy()
    up = lower == trans  # the effective matrix op(T) is upper triangular
    for step in range(k):
        i = k - 1 - step if up else step
        for j in range(k):
            if (up and j > i) or (not up and j < i):
                a = T[j, i] if trans else T[i, j]
                if a != 0.0:
                    for col in range(c):
                        X[i, col] -= a * X[j, col]
        d = 1.0 / T[i, i]
        for col in range(c):
            X[i, col] *= d
    return X


_VA = types.float64[:]  # (k,) any layout
_MA = types.float64[:, :]  # (r, c) any layout

#: Codes of :func:`_check_gaussian`.
GAUSSIAN_OK, GAUSSIAN_SYMMETRISE, GAUSSIAN_REFER = 0, 1, 2


@njit(types.int64(_VA, _MA, types.float64), cache=True)
def _check_gaussian(mean, cov, rtol):
    """The quick check of a Gaussian's float64 arrays, mean (k,) and cov (k, k) (the caller
    checked the types and dimensions): O(k²), plus an O(k³) Cholesky factorisation for a
    covariance that is not diagonal; no eigen-decomposition.

    Returns :data:`GAUSSIAN_OK` when the shapes fit, every entry is finite, ``cov`` is
    exactly symmetric and positive semi-definite to ``rtol`` of its largest entry (a
    diagonal one: no entry below ``−rtol · scale``; any other: the Cholesky factorisation
    of ``cov + rtol · scale · I`` succeeds, i.e. no eigenvalue below ``−rtol · scale``),
    :data:`GAUSSIAN_SYMMETRISE` when so but ``cov`` is symmetric only to ``rtol · scale``
    (the caller symmetrises it), and :data:`GAUSSIAN_REFER` otherwise: the caller's full
    check (eigenvalues) decides, and
    raises the typed error.
    """
    k = mean.shape[0]
    if cov.shape[0] != k or cov.shape[1] != k:
        return GAUSSIAN_REFER
    for i in range(k):
        if not np.isfinite(mean[i]):
            return GAUSSIAN_REFER
    scale = 0.0
    diagonal = True
    for i in range(k):
        for j in range(k):
            v = cov[i, j]
            if not np.isfinite(v):
                return GAUSSIAN_REFER
            a = abs(v)
            if a > scale:
                scale = a
            if i != j and v != 0.0:
                diagonal = False
    tol = rtol * scale
    asym = 0.0
    for i in range(k):
        for j in range(i):
            d = abs(cov[i, j] - cov[j, i])
            if d > asym:
                asym = d
    if asym > tol:
        return GAUSSIAN_REFER
    code = GAUSSIAN_OK if asym == 0.0 else GAUSSIAN_SYMMETRISE
    if diagonal:
        for i in range(k):
            if cov[i, i] < -tol:
                return GAUSSIAN_REFER
        return code
    L = np.empty((k, k))
    for j in range(k):
        s = cov[j, j] + tol
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return GAUSSIAN_REFER
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, k):
            s = 0.5 * (cov[i, j] + cov[j, i])
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / d
    return code


@njit(types.boolean(_MA, _VA), cache=True)
def _all_finite(A, v):
    """Whether every entry of ``A`` (r, c) and ``v`` (k,) is finite."""
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            if not np.isfinite(A[i, j]):
                return False
    for x in v:
        if not np.isfinite(x):
            return False
    return True


#: Codes of :func:`_put_task`.
TERM_OK, TERM_OVERFLOW, TERM_SHAPE = 0, 1, 2


@njit(types.int64(_M, _V, _M, types.int64, _MA, _VA, _VA, _MA), cache=True)
def _put_task(J, b, S, o0, Ji, bias, mean, cov):
    """Write one task (``Ji`` (m, n), ``bias`` (m,), target ``mean`` (m,), ``cov`` (m, m))
    into rows ``o0 : o0 + m`` of the stacked ``J`` (M, n), ``b`` (M,) = mean − bias and
    ``S`` (M, M) (its rows there: the block, zeros elsewhere). Returns :data:`TERM_SHAPE`
    (nothing written) when the shapes do not fit, :data:`TERM_OVERFLOW` when ``b``
    overflows, else :data:`TERM_OK`."""
    m = mean.shape[0]
    n = J.shape[1]
    M = S.shape[0]
    if (
        Ji.shape[0] != m
        or Ji.shape[1] != n
        or bias.shape[0] != m
        or cov.shape[0] != m
        or cov.shape[1] != m
        or o0 + m > M
    ):
        return TERM_SHAPE
    code = TERM_OK
    for i in range(m):
        r = o0 + i
        for j in range(n):
            J[r, j] = Ji[i, j]
        v = mean[i] - bias[i]
        b[r] = v
        if not np.isfinite(v):
            code = TERM_OVERFLOW
        for j in range(o0):
            S[r, j] = 0.0
        for j in range(m):
            S[r, o0 + j] = cov[i, j]
        for j in range(o0 + m, M):
            S[r, j] = 0.0
    return code


check_gaussian = _entry(_check_gaussian)
all_finite = _entry(_all_finite)
put_task = _entry(_put_task)
bayes_one_step = _entry(_bayes_one_step)
tri_solve = _entry(_tri_solve)
rel_diff = _entry(_rel_diff)
limit_violation = _entry(_limit_violation)
kkt = _entry(_kkt)
information_form = _entry(_information_form)
posterior_cov = _entry(_posterior_cov)
bayes_recursive = _entry(_bayes_recursive)
damped_least_squares = _entry(_damped_least_squares)
