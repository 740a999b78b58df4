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
        if not e <= 0.0:  # NaN (an overflow, inf − inf) included: refused below
            if s > 0.0 and e < np.inf:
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
def _put_task_padded(J, b, S, o0, Ji, bias, mean, cov):
    """Write one task (``Ji`` (m, k), ``bias`` (m,), target ``mean`` (m,), ``cov`` (m, m))
    into rows ``o0 : o0 + m`` of the stacked ``J`` (M, n), ``b`` (M,) = mean − bias and
    ``S`` (M, M) (its rows there: the block, zeros elsewhere), for a term over the first
    ``k ≤ n`` variables: its rows of ``J`` get ``Ji`` and zeros in the columns ``k:`` (the
    other variables do not enter the task). Returns :data:`TERM_SHAPE` (nothing written)
    when the shapes do not fit, :data:`TERM_OVERFLOW` when ``b`` overflows, else
    :data:`TERM_OK`."""
    m = mean.shape[0]
    n = J.shape[1]
    k = Ji.shape[1]
    M = S.shape[0]
    if (
        Ji.shape[0] != m
        or k > n
        or bias.shape[0] != m
        or cov.shape[0] != m
        or cov.shape[1] != m
        or o0 + m > M
    ):
        return TERM_SHAPE
    code = TERM_OK
    for i in range(m):
        r = o0 + i
        for j in range(k):
            J[r, j] = Ji[i, j]
        for j in range(k, n):
            J[r, j] = 0.0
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


@njit(types.int64(_M, _V, _M, types.int64, _MA, _VA, _VA, _MA), cache=True)
def _put_task(J, b, S, o0, Ji, bias, mean, cov):
    """:func:`_put_task_padded` for a term over exactly the ``n`` variables of ``J``
    (``Ji`` (m, n)); the same codes."""
    if Ji.shape[1] != J.shape[1]:
        return TERM_SHAPE
    return _put_task_padded(J, b, S, o0, Ji, bias, mean, cov)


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


# ---------------------------------------------------------------------------------------------
# Equality rows eliminated exactly: the whitened null-space form of ``bayesian`` (``A x = b``)

#: Status of :func:`_eq_nullspace`: the rows ``A`` are (numerically) dependent, or more than n.
RANK_DEFICIENT = 3

#: A row whose Householder pivot ``|T_jj|`` is below this fraction of the largest is taken as
#: a combination of the others (the caller then uses the pivoted, rank-revealing path).
EQ_PIVOT_RTOL = 1e-10


@njit(cache=True, fastmath=_FM)
def _sqrt_factor(Sq, L):
    """A square root ``L`` (n, n) of ``Sq`` (``L Lᵀ = Sq``) into ``L``: the entrywise square
    root for a diagonal ``Sq``, else its lower Cholesky factor. Returns (ok, diagonal)."""
    n = Sq.shape[0]
    diagonal = True
    for i in range(n):
        for j in range(n):
            if i != j and Sq[i, j] != 0.0:
                diagonal = False
                break
        if not diagonal:
            break
    if diagonal:
        for i in range(n):
            for j in range(n):
                L[i, j] = 0.0
            if not Sq[i, i] > 0.0:
                return False, True
            L[i, i] = np.sqrt(Sq[i, i])
        return True, True
    return _cholesky(Sq, L), False


@njit(cache=True, fastmath=_FM)
def _times_factor(X, L, diagonal):
    """``X L`` (r, n) for ``L`` lower triangular (or diagonal)."""
    r, n = X.shape
    out = np.zeros((r, n))
    if diagonal:
        for i in range(r):
            for j in range(n):
                out[i, j] = X[i, j] * L[j, j]
        return out
    for i in range(r):
        for p in range(n):
            a = X[i, p]
            if a != 0.0:
                for j in range(p + 1):
                    out[i, j] += a * L[p, j]
    return out


@njit(cache=True, fastmath=_FM)
def _lq_householder(B, beta):
    """Householder LQ of ``B`` (k, n), k ≤ n, in place: ``B Q = [T, 0]`` with ``T`` (k, k)
    lower triangular (left in ``B[:, :k]``, zeros right of it), ``Q = H_0 … H_{k−1}``,
    ``H_j = I − beta_j v_j v_jᵀ``. Returns the vectors ``V`` (k, n) (row j: ``v_j``, zero
    before column j) and writes ``beta`` (k,) (0 for a zero row: ``H_j = I``)."""
    k, n = B.shape
    V = np.zeros((k, n))
    for j in range(k):
        s = 0.0
        for c in range(j, n):
            s += B[j, c] * B[j, c]
        norm = np.sqrt(s)
        if norm == 0.0:
            beta[j] = 0.0
            continue
        x0 = B[j, j]
        alpha = -norm if x0 >= 0.0 else norm
        V[j, j] = x0 - alpha
        vv = V[j, j] * V[j, j]
        for c in range(j + 1, n):
            V[j, c] = B[j, c]
            vv += B[j, c] * B[j, c]
        bj = 2.0 / vv
        beta[j] = bj
        B[j, j] = alpha
        for c in range(j + 1, n):
            B[j, c] = 0.0
        for i in range(j + 1, k):
            d = 0.0
            for c in range(j, n):
                d += B[i, c] * V[j, c]
            d *= bj
            for c in range(j, n):
                B[i, c] -= d * V[j, c]
    return V


@njit(cache=True, fastmath=_FM)
def _wy_factor(V, beta):
    """``T`` (k, k) upper triangular of the compact WY form ``Q = H_0 … H_{k−1} = I − Vᵀ T V``
    (LAPACK ``dlarft``, forward, the vectors as the rows of ``V`` (k, n)): ``T_jj = beta_j``,
    ``T[:j, j] = −beta_j T[:j, :j] (V[:j] v_j)``. With it, products with ``Q`` are two
    matrix products (BLAS) instead of k rank-one updates."""
    k, n = V.shape
    T = np.zeros((k, k))
    u = np.empty(k)
    for j in range(k):
        bj = beta[j]
        T[j, j] = bj
        for i in range(j):
            s = 0.0
            for c in range(j, n):  # v_i and v_j overlap from column j on
                s += V[i, c] * V[j, c]
            u[i] = s
        for i in range(j):
            s = 0.0
            for p in range(i, j):
                s += T[i, p] * u[p]
            T[i, j] = -bj * s
    return T


@njit(cache=True, fastmath=_FM)
def _reflect_vec(w, V, beta):
    """``w ← Q w = H_0 (H_1 (… H_{k−1} w))`` (w (n,))."""
    k, n = V.shape
    for j in range(k - 1, -1, -1):
        bj = beta[j]
        if bj == 0.0:
            continue
        d = 0.0
        for c in range(j, n):
            d += V[j, c] * w[c]
        d *= bj
        for c in range(j, n):
            w[c] -= d * V[j, c]


@njit(cache=True, fastmath=_FM)
def _eq_reduce(mu_q, Sq, A, bA, J, b):
    """The problem on the null space of ``A x = bA``, whitened by the prior.

    With ``Σ_q = L Lᵀ`` and ``x = μ_q + L y`` the prior is ``y ~ N(0, I)`` and the rows read
    ``(A L) y = bA − A μ_q``; the Householder LQ ``(A L) Q = [T, 0]`` splits ``Qᵀ y = (y_1,
    z)``: ``T y_1 = bA − A μ_q`` fixes ``y_1`` (k,) and leaves ``z ~ N(0, I)`` (n − k,) (Q is
    orthogonal: the conditioned prior stays isotropic), on which the tasks ``J x ≈ b`` read
    ``J_z z ≈ b_z``, ``J_z = (J L Q)[:, k:]``, ``b_z = b − J μ_q − (J L Q)[:, :k] y_1``.

    Returns (status, diagonal, L, V, beta, y1, J_z, b_z); status :data:`NOT_POSITIVE_DEFINITE`
    (Σ_q has no square root: the caller's general path handles a semi-definite prior),
    :data:`RANK_DEFICIENT` (a pivot ``|T_jj|`` below :data:`EQ_PIVOT_RTOL` of the largest, or
    more rows than variables) or :data:`NON_FINITE`.
    """
    n = mu_q.shape[0]
    k = A.shape[0]
    m = J.shape[0]
    L = np.empty((n, n))
    beta = np.zeros(k)
    y1 = np.zeros(k)
    nz = max(n - k, 0)
    Jz = np.empty((m, nz))
    bz = np.empty(m)
    V = np.zeros((k, n))
    if k > n:
        return RANK_DEFICIENT, False, L, V, beta, y1, Jz, bz
    ok, diagonal = _sqrt_factor(Sq, L)
    if not ok:
        return NOT_POSITIVE_DEFINITE, diagonal, L, V, beta, y1, Jz, bz
    B = _times_factor(A, L, diagonal)
    V = _lq_householder(B, beta)
    top = 0.0
    for j in range(k):
        top = max(top, abs(B[j, j]))
    if not (top > 0.0 and np.isfinite(top)):
        return RANK_DEFICIENT if top == 0.0 else NON_FINITE, diagonal, L, V, beta, y1, Jz, bz
    for j in range(k):
        if not abs(B[j, j]) > EQ_PIVOT_RTOL * top:
            return RANK_DEFICIENT, diagonal, L, V, beta, y1, Jz, bz
    # T y1 = bA − A μ_q (forward substitution, T = B[:, :k] lower triangular)
    for i in range(k):
        s = bA[i]
        for c in range(n):
            s -= A[i, c] * mu_q[c]
        for c in range(i):
            s -= B[i, c] * y1[c]
        y1[i] = s / B[i, i]
    JLQ = _times_factor(J, L, diagonal)
    if m:  # J L Q = J L − ((J L) Vᵀ) T V (compact WY)
        T = _wy_factor(V, beta)
        XV = _matmul(_matmul(JLQ, np.ascontiguousarray(V.T)), T)  # (M, k)
        JLQ -= _matmul(XV, V)
    for i in range(m):
        s = b[i]
        for c in range(n):
            s -= J[i, c] * mu_q[c]
        for c in range(k):
            s -= JLQ[i, c] * y1[c]
        bz[i] = s
        for c in range(nz):
            Jz[i, c] = JLQ[i, k + c]
    if not (_finite(y1) and _finite(bz) and _finite(Jz.ravel())):
        return NON_FINITE, diagonal, L, V, beta, y1, Jz, bz
    return OK, diagonal, L, V, beta, y1, Jz, bz


#: Iterative refinement of :func:`_eq_nullspace`: at most this many steps, none once the
#: backward error is at most ``EQ_REFINED``.
EQ_REFINE = 2
EQ_REFINED = 1e-14


@njit(cache=True, fastmath=_FM)
def _times_rows(lam, X, out):
    """``out += Xᵀ lam`` (X (m, c), lam (m,), out (c,))."""
    m, c = X.shape
    for i in range(m):
        li = lam[i]
        for j in range(c):
            out[j] += li * X[i, j]


@njit(
    types.Tuple((types.int64, types.float64, types.float64))(_V, _M, _M, _V, _M, _V, _M, _V),
    cache=True,
    fastmath=_FM,
)
def _eq_nullspace(mu_q, Sq, A, bA, J, b, S, x):
    """``bayesian`` with the equality rows ``A x = bA`` (k, n) eliminated exactly: the
    covariance form on the whitened null space (:func:`_eq_reduce`), ``z = J_zᵀ λ``,
    ``λ = (S + J_z J_zᵀ)⁻¹ b_z``, and ``x = μ_q + L Q (y_1, z)`` written into ``x`` (n,).

    Returns (status, eta, res): ``eta`` the larger backward error of the reduced optimality
    conditions ``J_z z + S λ = b_z`` (:func:`_task_rows_eta`; ``z = J_zᵀ λ`` holds by
    construction) and of the task rows on the original data, ``J x + S λ = b``; ``res``
    the largest residual of an equality row at ``x`` relative to its scale,
    ``|A_i x − bA_i| / (‖A_i‖ ‖x‖ + |bA_i|)`` (:func:`_limit_violation`'s measure).
    Status as :func:`_eq_reduce`'s, or :data:`NOT_POSITIVE_DEFINITE` when ``S + J_z J_zᵀ``
    is not positive definite. Only scalars are returned.
    """
    n = mu_q.shape[0]
    k = A.shape[0]
    m = J.shape[0]
    for c in range(n):
        x[c] = mu_q[c]
    status, diagonal, L, V, beta, y1, Jz, bz = _eq_reduce(mu_q, Sq, A, bA, J, b)
    if status != OK:
        return status, np.inf, np.inf
    nz = n - k
    lam = bz.copy()
    w = np.zeros(n)
    eta = 0.0
    if m:
        Mz = np.empty((m, m))
        _sym_into(Jz, Jz, S, Mz)
        Lz = np.empty((m, m))
        if not _cholesky(Mz, Lz):
            return NOT_POSITIVE_DEFINITE, np.inf, np.inf
        _cho_solve_vec(Lz, lam)
        z = np.zeros(nz)
        _times_rows(lam, Jz, z)
        if not (_finite(lam) and _finite(z)):
            return NON_FINITE, np.inf, np.inf
        eta = _task_rows_eta(Jz, bz, S, z, lam)
        # fixed-precision iterative refinement (at most EQ_REFINE steps, while it helps):
        # the residual of S λ + J_z J_zᵀ λ = b_z solved again with the same factor
        # brings the backward error of each row to the rounding of its own scale
        r = np.empty(m)
        for _ in range(EQ_REFINE):
            if eta <= EQ_REFINED:
                break
            for i in range(m):
                s = bz[i]
                for c in range(nz):
                    s -= Jz[i, c] * z[c]
                for c in range(m):
                    s -= S[i, c] * lam[c]
                r[i] = s
            _cho_solve_vec(Lz, r)
            lam2 = lam + r
            z2 = np.zeros(nz)
            _times_rows(lam2, Jz, z2)
            eta2 = _task_rows_eta(Jz, bz, S, z2, lam2)
            if not eta2 < eta:
                break
            lam, z, eta = lam2, z2, eta2
        for c in range(nz):
            w[k + c] = z[c]
    for c in range(k):
        w[c] = y1[c]
    _reflect_vec(w, V, beta)
    if diagonal:
        for c in range(n):
            x[c] += L[c, c] * w[c]
    else:
        for i in range(n):
            s = 0.0
            for c in range(i + 1):
                s += L[i, c] * w[c]
            x[i] += s
    if not _finite(x):
        return NON_FINITE, np.inf, np.inf
    # the task rows on the original data too, J x + S λ = b (J x − b = J_z z − b_z in exact
    # arithmetic): a reduction that went wrong (J_z, b_z) cannot pass on its own check
    eta = max(eta, _task_rows_eta(J, b, S, x, lam))
    xn = 0.0
    for c in range(n):
        xn += x[c] * x[c]
    xn = np.sqrt(xn)
    res = 0.0
    for i in range(k):
        r = -bA[i]
        an = 0.0
        for c in range(n):
            r += A[i, c] * x[c]
            an += A[i, c] * A[i, c]
        e = abs(r)
        if not e <= 0.0:  # NaN (an overflow) included
            s = np.sqrt(an) * xn + abs(bA[i])
            if not (s > 0.0 and e < np.inf and s < np.inf):
                return OK, eta, np.inf
            res = max(res, e / s)
    return OK, eta, res


@njit(types.Tuple((types.int64, _M, _M))(_V, _M, _M, _V, _M, _V), cache=True)
def _eq_nullspace_basis(mu_q, Sq, A, bA, J, b):
    """``(status, W (n, n − k), J_z (M, n − k))`` of :func:`_eq_reduce`: ``W = L Q[:, k:]``
    maps the null-space coordinates ``z`` to ``x`` (the covariance of the answer is
    ``W C_z Wᵀ``, ``C_z`` the posterior of ``z``)."""
    n = mu_q.shape[0]
    k = A.shape[0]
    status, diagonal, L, V, beta, _y1, Jz, _bz = _eq_reduce(mu_q, Sq, A, bA, J, b)
    nz = max(n - k, 0)
    W = np.zeros((n, nz))
    if status != OK:
        return status, W, Jz
    E = np.zeros(n)
    for c in range(nz):
        for i in range(n):
            E[i] = 0.0
        E[k + c] = 1.0
        _reflect_vec(E, V, beta)
        for i in range(n):
            s = 0.0
            if diagonal:
                s = L[i, i] * E[i]
            else:
                for p in range(i + 1):
                    s += L[i, p] * E[p]
            W[i, c] = s
    return OK, W, Jz


eq_nullspace = _entry(_eq_nullspace)
eq_nullspace_basis = _entry(_eq_nullspace_basis)


# ---------------------------------------------------------------------------------------------
# The QP objective at whole-body sizes: diagonal priors and sparse task rows


@njit(cache=True)
def _is_diagonal(A):
    """Whether the square ``A`` has no nonzero entry off its diagonal."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            if i != j and A[i, j] != 0.0:
                return False
    return True


@njit(types.Tuple((types.int64, _M, _V, types.float64))(_V, _M, _M, _V, _M, _I), cache=True)
def _information_form_sparse(mu_q, Sq, J, b, S, offsets):
    """:func:`_information_form` (the same returns, the same arithmetic up to the order of
    the sums) for the problems of whole-body control: a diagonal ``Σ_q`` is inverted
    entrywise (else :func:`_information_form` itself), a diagonal task covariance likewise,
    and ``J_iᵀ (Σ_i⁻¹ J_i)`` skips the zero entries of ``J_i`` (a posture's rows select one
    joint each, a task's rows have no force columns): O(n + Σ nnz(J_i) n) instead of O(n³).
    """
    n = mu_q.shape[0]
    if not _is_diagonal(Sq):
        return _information_form(mu_q, Sq, J, b, S, offsets)
    P = np.zeros((n, n))
    q = np.empty(n)
    for i in range(n):
        d = Sq[i, i]
        if not d > 0.0:
            return -2, np.eye(n), mu_q, np.inf
        P[i, i] = 1.0 / d
        q[i] = -mu_q[i] / d
    for t in range(offsets.shape[0] - 1):
        o0 = offsets[t]
        o1 = offsets[t + 1]
        m = o1 - o0
        Ji = np.ascontiguousarray(J[o0:o1])
        Si = np.ascontiguousarray(S[o0:o1, o0:o1])
        X = Ji.copy()
        if _is_diagonal(Si):
            for r in range(m):
                d = Si[r, r]
                if not d > 0.0:
                    return t, P, q, np.inf
                for c in range(n):
                    X[r, c] = Ji[r, c] / d
        else:
            Li = np.empty((m, m))
            if not _cholesky(Si, Li):
                return t, P, q, np.inf
            _cho_solve_rows(Li, X)  # Σ_i⁻¹ J_i
        for r in range(m):
            br = b[o0 + r]
            for c in range(n):
                q[c] -= br * X[r, c]
            for p in range(n):
                a = Ji[r, p]
                if a != 0.0:
                    for c in range(n):
                        P[p, c] += a * X[r, c]
    for i in range(n):
        for j in range(i):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s
    return -1, P, q, _norm_inf(P) * _norm_inf(Sq)


information_form_sparse = _entry(_information_form_sparse)


@njit(types.Tuple((types.int64, _V, _M))(_V, _M, _M, _V), cache=True, fastmath=_FM)
def _eq_basis(mu_q, Sq, A, bA):
    """The whitened null space of ``A x = bA`` (k, n) as a map: ``(status, x0 (n,), W (n, n −
    k))`` with every ``x = x0 + W z`` meeting the rows and ``(x − μ_q)ᵀ Σ_q⁻¹ (x − μ_q) =
    |y_1|² + |z|²`` (:func:`_eq_reduce`'s coordinates: ``W = L Q[:, k:]``, ``x0 = μ_q + L Q[:,
    :k] y_1``, ``Σ_q = L Lᵀ``). Status as :func:`_eq_reduce`'s."""
    n = mu_q.shape[0]
    k = A.shape[0]
    nz = max(n - k, 0)
    x0 = mu_q.copy()
    W = np.zeros((n, nz))
    L = np.empty((n, n))
    if k > n:
        return RANK_DEFICIENT, x0, W
    ok, diagonal = _sqrt_factor(Sq, L)
    if not ok:
        return NOT_POSITIVE_DEFINITE, x0, W
    B = _times_factor(A, L, diagonal)
    beta = np.zeros(k)
    V = _lq_householder(B, beta)
    top = 0.0
    for j in range(k):
        top = max(top, abs(B[j, j]))
    if not (top > 0.0 and np.isfinite(top)):
        return RANK_DEFICIENT if top == 0.0 else NON_FINITE, x0, W
    for j in range(k):
        if not abs(B[j, j]) > EQ_PIVOT_RTOL * top:
            return RANK_DEFICIENT, x0, W
    w = np.zeros(n)
    for i in range(k):
        s = bA[i]
        for c in range(n):
            s -= A[i, c] * mu_q[c]
        for c in range(i):
            s -= B[i, c] * w[c]
        w[i] = s / B[i, i]
    _reflect_vec(w, V, beta)  # Q (y_1, 0)
    # Q[:, k:] = [0; I] − Vᵀ T V[:, k:] (compact WY)
    T = _wy_factor(V, beta)
    TV = _matmul(T, np.ascontiguousarray(V[:, k:]))  # (k, nz)
    W = -_matmul(np.ascontiguousarray(V.T), TV)  # (n, nz)
    for c in range(nz):
        W[k + c, c] += 1.0
    if diagonal:
        for i in range(n):
            d = L[i, i]
            x0[i] += d * w[i]
            for c in range(nz):
                W[i, c] *= d
    else:
        W = _matmul(L, W)
        for i in range(n):
            s = 0.0
            for c in range(i + 1):
                s += L[i, c] * w[c]
            x0[i] += s
    if not (_finite(x0) and _finite(W.ravel())):
        return NON_FINITE, x0, W
    return OK, x0, W


eq_basis = _entry(_eq_basis)


# ---------------------------------------------------------------------------------------------
# The whole-body rows (wbc.control._wholebody): the reduced equality rows and the tick's checks


@njit(
    types.Tuple((_M, _V, _V))(_M, _V, _M, _V, _M, _I, _I, types.int64, types.int64),
    cache=True,
    fastmath=_FM,
)
def _wb_equalities(A_dyn, b_dyn, J, bc, P, pts, grp, n_groups, nx):
    """The equality rows of a whole-body problem over ``x = (q̈, f)`` whose contact points
    all sit on rigid bodies of three or more points: ``(A (nu + 6 G, nx), b, unit)``.

    Rows ``0 : nu``: the dynamics rows ``A_dyn`` (nu, nx), ``b_dyn``. Then per body ``g`` (its
    points ``pts[grp == g]``, indices into the contact points; ``P`` (nc, 3) their positions,
    ``c`` the centroid, ``r_i = p_i − c``): the summed rows ``Σ J_i q̈ = Σ b_i`` and the moment
    rows ``Σ [r_i]× J_i q̈ = Σ [r_i]× b_i`` (``J_i`` the rows ``3 i : 3 i + 3`` of ``J``
    (3 nc, nv), ``b_i`` of ``bc``), zero in the force columns. Every row is then scaled to unit
    norm; ``unit`` (r,) is 1 for a scaled row, 0 for a zero row (left as it is)."""
    nu = A_dyn.shape[0]
    nv = J.shape[1]
    r = nu + 6 * n_groups
    A = np.zeros((r, nx))
    b = np.zeros(r)
    for i in range(nu):
        for c in range(nx):
            A[i, c] = A_dyn[i, c]
        b[i] = b_dyn[i]
    cen = np.zeros((n_groups, 3))
    cnt = np.zeros(n_groups)
    for t in range(pts.shape[0]):
        g = grp[t]
        cnt[g] += 1.0
        for a in range(3):
            cen[g, a] += P[pts[t], a]
    for g in range(n_groups):
        if cnt[g] > 0.0:
            for a in range(3):
                cen[g, a] /= cnt[g]
    for t in range(pts.shape[0]):
        g = grp[t]
        i = pts[t]
        x = P[i, 0] - cen[g, 0]
        y = P[i, 1] - cen[g, 1]
        z = P[i, 2] - cen[g, 2]
        r0 = nu + 6 * g
        j0 = 3 * i
        for a in range(3):  # the summed rows
            row = r0 + a
            for c in range(nv):
                A[row, c] += J[j0 + a, c]
            b[row] += bc[j0 + a]
        # [r]× = [[0, −z, y], [z, 0, −x], [−y, x, 0]]
        m0 = r0 + 3
        for c in range(nv):
            jx = J[j0, c]
            jy = J[j0 + 1, c]
            jz = J[j0 + 2, c]
            A[m0, c] += y * jz - z * jy
            A[m0 + 1, c] += z * jx - x * jz
            A[m0 + 2, c] += x * jy - y * jx
        bx = bc[j0]
        by = bc[j0 + 1]
        bz = bc[j0 + 2]
        b[m0] += y * bz - z * by
        b[m0 + 1] += z * bx - x * bz
        b[m0 + 2] += x * by - y * bx
    unit = np.zeros(r)
    for i in range(r):
        s = 0.0
        for c in range(nx):
            s += A[i, c] * A[i, c]
        if s > 0.0:
            d = 1.0 / np.sqrt(s)
            for c in range(nx):
                A[i, c] *= d
            b[i] *= d
            unit[i] = 1.0
    return A, b, unit


@njit(
    types.Tuple((types.float64, _V, _V))(_M, _V, _V, _V, _M, _V, _M, _V, types.int64),
    cache=True,
    fastmath=_FM,
)
def _wb_tick_checks(A, b, unit, x, tau_A, tau_b, normals, mu, nv):
    """The checks and outputs of a whole-body tick at ``x = (q̈, f)`` (nx,):
    ``(worst, tau (na,), margin (nc,))``. ``worst`` is the largest equality-row residual
    ``|A_i x − b_i| / (unit_i ‖x‖ + |b_i|)`` (a zero scale counts as 1; inf when ``x`` is
    not finite), ``tau = tau_A x + tau_b``, ``margin_c = μ_c f_n − ‖f_t‖`` the exact friction
    cone margin of contact c (``normals`` (nc, 3) unit, ``f`` the last 3 nc entries of x)."""
    nx = x.shape[0]
    na = tau_A.shape[0]
    nc = normals.shape[0]
    tau = np.empty(na)
    margin = np.empty(nc)
    xx = 0.0
    for c in range(nx):
        xx += x[c] * x[c]
    worst = np.inf
    if np.isfinite(xx):
        xn = np.sqrt(xx)
        worst = 0.0
        for i in range(A.shape[0]):
            s = -b[i]
            for c in range(nx):
                s += A[i, c] * x[c]
            scale = unit[i] * xn + abs(b[i])
            if scale == 0.0:
                scale = 1.0
            e = abs(s) / scale
            if not e <= worst:  # NaN propagates as a failure
                worst = e if e == e else np.inf
    for i in range(na):
        s = tau_b[i]
        for c in range(nx):
            s += tau_A[i, c] * x[c]
        tau[i] = s
    for k in range(nc):
        o = nv + 3 * k
        fn = 0.0
        for a in range(3):
            fn += x[o + a] * normals[k, a]
        tt = 0.0
        for a in range(3):
            ft = x[o + a] - fn * normals[k, a]
            tt += ft * ft
        margin[k] = mu[k] * fn - np.sqrt(tt)
    return worst, tau, margin


wb_equalities = _entry(_wb_equalities)
wb_tick_checks = _entry(_wb_tick_checks)


@njit(
    types.Tuple((types.int64, _V, _M, _M, _V, types.float64, _M, _V))(
        _V, _M, _M, _V, _M, _V, _V, _M, _V
    ),
    cache=True,
    fastmath=_FM,
)
def _eq_qp_form(mu_q, Sq, A, bA, J, b, s, G, h):
    """``qp``'s ``nullspace`` form for a diagonal task covariance ``s`` (M,) (its diagonal, all
    entries > 0: the caller checked): :func:`_eq_basis`'s ``x = x0 + W z`` and, over ``z``
    (n − k,), ``P = I + J_zᵀ diag(s)⁻¹ J_z``, ``q = −J_zᵀ diag(s)⁻¹ (b − J x0)`` (``J_z = J W``),
    the bound ``‖P‖_∞`` on its condition number (``λ_min(P) ≥ 1``), and the rows
    ``G W z ≤ h − G x0``. Returns (status, x0, W, P, q, kappa, G_z, h_z); status as
    :func:`_eq_basis`'s."""
    m = J.shape[0]
    status, x0, W = _eq_basis(mu_q, Sq, A, bA)
    nz = W.shape[1]
    if status != OK:
        return status, x0, W, np.zeros((0, 0)), np.zeros(0), np.inf, np.zeros((0, 0)), h
    Jz = _matmul(J, W)  # (M, nz)
    X = np.empty((m, nz))
    r = np.empty(m)
    for i in range(m):
        v = b[i]
        for c in range(J.shape[1]):
            v -= J[i, c] * x0[c]
        d = 1.0 / s[i]
        r[i] = v * d
        for c in range(nz):
            X[i, c] = Jz[i, c] * d
    P = _matmul(np.ascontiguousarray(Jz.T), X)  # (nz, nz)
    q = np.zeros(nz)
    for i in range(m):
        ri = r[i]
        for c in range(nz):
            q[c] -= ri * Jz[i, c]
    kappa = 1.0
    for i in range(nz):
        P[i, i] += 1.0
        for j in range(i):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v
    for i in range(nz):
        t = 0.0
        for j in range(nz):
            t += abs(P[i, j])
        kappa = max(kappa, t)
    Gz = _matmul(G, W)  # (p, nz)
    hz = h.copy()
    for i in range(G.shape[0]):
        v = 0.0
        for c in range(G.shape[1]):
            v += G[i, c] * x0[c]
        hz[i] -= v
    if not (_finite(q) and _finite(P.ravel()) and _finite(hz)):
        return NON_FINITE, x0, W, P, q, np.inf, Gz, hz
    return OK, x0, W, P, q, kappa, Gz, hz


eq_qp_form = _entry(_eq_qp_form)


_T3 = types.float64[:, :, ::1]  # (g, r, c) C-contiguous


@njit(
    types.Tuple((_M, _V, _M, _V))(
        _T3, _M, _T3, _M, _I, _M, _V, types.float64, types.float64, _M, types.boolean
    ),
    cache=True,
    fastmath=_FM,
)
def _wb_contact_rows(J6, VA, R, O, grp, local, qd, kd, kp, anchors, anchored):
    """The contact rows of points rigidly attached to joints, from each joint's Jacobian and
    motion: ``(J (3 nc, nv), drift (3 nc,), P (nc, 3), target (3 nc,))``.

    Joint ``g`` (``J6[g]`` its (6, nv) Jacobian, ``VA[g] = (v, ω, a, α)`` its spatial velocity
    and (zero-q̈) acceleration, all at its origin ``O[g]`` in world axes, ``R[g]`` its
    orientation) carries point ``i`` (``grp[i] = g``) at ``local[i]`` in its frame:
    ``p_i = O + R local_i``, ``r = p_i − O``; ``J_i = J_lin − [r]× J_ang``, the classical drift
    ``a + α × r + ω × (v + ω × r)`` (the point's acceleration at q̈ = 0, world axes), and the
    stabilised right-hand side ``−drift − kd J_i q̇ − kp (p_i − anchor_i)`` (the last term
    only where ``anchored``)."""
    nc = grp.shape[0]
    nv = qd.shape[0]
    J = np.empty((3 * nc, nv))
    drift = np.empty(3 * nc)
    P = np.empty((nc, 3))
    target = np.empty(3 * nc)
    for i in range(nc):
        g = grp[i]
        r0 = R[g, 0, 0] * local[i, 0] + R[g, 0, 1] * local[i, 1] + R[g, 0, 2] * local[i, 2]
        r1 = R[g, 1, 0] * local[i, 0] + R[g, 1, 1] * local[i, 1] + R[g, 1, 2] * local[i, 2]
        r2 = R[g, 2, 0] * local[i, 0] + R[g, 2, 1] * local[i, 1] + R[g, 2, 2] * local[i, 2]
        P[i, 0] = O[g, 0] + r0
        P[i, 1] = O[g, 1] + r1
        P[i, 2] = O[g, 2] + r2
        o = 3 * i
        # J_i = J_lin − [r]× J_ang, [r]× = [[0, −r2, r1], [r2, 0, −r0], [−r1, r0, 0]]
        for c in range(nv):
            wx = J6[g, 3, c]
            wy = J6[g, 4, c]
            wz = J6[g, 5, c]
            J[o, c] = J6[g, 0, c] - (r1 * wz - r2 * wy)
            J[o + 1, c] = J6[g, 1, c] - (r2 * wx - r0 * wz)
            J[o + 2, c] = J6[g, 2, c] - (r0 * wy - r1 * wx)
        vx, vy, vz = VA[g, 0], VA[g, 1], VA[g, 2]
        wx, wy, wz = VA[g, 3], VA[g, 4], VA[g, 5]
        ax, ay, az = VA[g, 6], VA[g, 7], VA[g, 8]
        bx, by, bz = VA[g, 9], VA[g, 10], VA[g, 11]
        px = vx + (wy * r2 - wz * r1)  # the point's velocity v + ω × r
        py = vy + (wz * r0 - wx * r2)
        pz = vz + (wx * r1 - wy * r0)
        drift[o] = ax + (by * r2 - bz * r1) + (wy * pz - wz * py)
        drift[o + 1] = ay + (bz * r0 - bx * r2) + (wz * px - wx * pz)
        drift[o + 2] = az + (bx * r1 - by * r0) + (wx * py - wy * px)
        for a in range(3):
            t = -drift[o + a]
            if kd > 0.0:
                s = 0.0
                for c in range(nv):
                    s += J[o + a, c] * qd[c]
                t -= kd * s
            if anchored:
                t -= kp * (P[i, a] - anchors[i, a])
            target[o + a] = t
    return J, drift, P, target


wb_contact_rows = _entry(_wb_contact_rows)


@njit(types.boolean(_M, _V), cache=True, fastmath={"reassoc"})
def _rows_finite(A, v):
    """Whether every entry of ``A`` (r, c) and ``v`` (k,), both C-contiguous, is finite: one
    pass without branches (``x · 0`` is 0 for a finite ``x`` and NaN for ±inf or NaN, and the
    NaN survives the sum; reassociation lets the sum vectorise, no flag assumes finite
    values), ≈ 4× faster than :func:`_all_finite` on the 98 × 59 rows of a whole-body tick."""
    acc = 0.0
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            acc += A[i, j] * 0.0
    for i in range(v.shape[0]):
        acc += v[i] * 0.0
    return acc == 0.0


rows_finite = _entry(_rows_finite)


@njit(types.int64(_VA, _MA, _VA, _VA, _V, _M), cache=True)
def _block_gaussian(mean, cov, mean2, var2, out_mean, out_cov):
    """``out_mean = (mean, mean2)`` (k + p,) and ``out_cov = [cov, 0; 0, diag(var2)]``
    (k + p, k + p): the Gaussian ``N(mean, cov)`` (k,) joined by independent variables of
    means ``mean2`` (p,) and variances ``var2`` (p,). Returns 1 (nothing promised) when the
    shapes do not fit, 2 when an entry of ``mean2`` or ``var2`` is not finite or a variance
    is negative, else 0. The first block is copied as it is (the caller's Gaussian was
    checked when it was built)."""
    k = mean.shape[0]
    p = mean2.shape[0]
    n = k + p
    if (
        cov.shape[0] != k
        or cov.shape[1] != k
        or var2.shape[0] != p
        or out_mean.shape[0] != n
        or out_cov.shape[0] != n
        or out_cov.shape[1] != n
    ):
        return 1
    code = 0
    for i in range(k):
        out_mean[i] = mean[i]
        for j in range(k):
            out_cov[i, j] = cov[i, j]
        for j in range(k, n):
            out_cov[i, j] = 0.0
    for i in range(p):
        r = k + i
        m, v = mean2[i], var2[i]
        if not (np.isfinite(m) and np.isfinite(v) and v >= 0.0):
            code = 2
        out_mean[r] = m
        for j in range(n):
            out_cov[r, j] = 0.0
        out_cov[r, r] = v
    return code


block_gaussian = _entry(_block_gaussian)


put_task_padded = _entry(_put_task_padded)


@njit(types.int64(_MA, _VA, _I, _MA, _VA, _I, _VA, _M, _V), cache=True)
def _wb_inequalities(Gf, hf, sel, tau_A, tau_b, tau_rows, tau_max, G, h):
    """The inequality rows of a whole-body tick, ``G x ≤ h`` (ng + 2 nt, nx): the friction
    rows ``Gf[sel]``, ``hf[sel]`` (ng of them), then ``tau_A[i] x ≤ tau_max[i] − tau_b[i]``
    and ``−tau_A[i] x ≤ tau_max[i] + tau_b[i]`` for the nt torque rows ``i`` in
    ``tau_rows``, written into ``G`` and ``h``. Returns 1 (nothing promised) where the shapes
    do not fit, else 0."""
    ng = sel.shape[0]
    nt = tau_rows.shape[0]
    nx = G.shape[1]
    if (
        G.shape[0] != ng + 2 * nt
        or h.shape[0] != ng + 2 * nt
        or Gf.shape[1] != nx
        or tau_A.shape[1] != nx
        or hf.shape[0] != Gf.shape[0]
        or tau_b.shape[0] != tau_A.shape[0]
        or tau_max.shape[0] != tau_A.shape[0]
    ):
        return 1
    for r in range(ng):
        s = sel[r]
        if s < 0 or s >= Gf.shape[0]:
            return 1
        for j in range(nx):
            G[r, j] = Gf[s, j]
        h[r] = hf[s]
    for k in range(nt):
        i = tau_rows[k]
        if i < 0 or i >= tau_A.shape[0]:
            return 1
        up, dn = ng + k, ng + nt + k
        for j in range(nx):
            a = tau_A[i, j]
            G[up, j] = a
            G[dn, j] = -a
        h[up] = tau_max[i] - tau_b[i]
        h[dn] = tau_max[i] + tau_b[i]
    return 0


wb_inequalities = _entry(_wb_inequalities)
