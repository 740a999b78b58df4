"""Compiled small dense algebra for the Bayesian combination (numba, cached on disk).

At the sizes of whole-body control (n ≲ 40, a few tasks of m ≲ 6) the time of a numpy
implementation is Python overhead, not arithmetic; these kernels do one solve in one call.
They trust their input (validated when the Problem was built) and report a failed Cholesky
factorisation (a covariance that is not positive definite) by a return flag, never by garbage.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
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


@njit(cache=True)
def _cho_solve_inplace(L, X):
    """Solve (L Lᵀ) X = X in place; X (n, k)."""
    n, k = X.shape
    for c in range(k):
        for i in range(n):
            s = X[i, c]
            for j in range(i):
                s -= L[i, j] * X[j, c]
            X[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = X[i, c]
            for j in range(i + 1, n):
                s -= L[j, i] * X[j, c]
            X[i, c] = s / L[i, i]


@njit(cache=True)
def _condition(Sm):
    """Condition number (2-norm) of a symmetric positive definite matrix."""
    w = np.linalg.eigvalsh(Sm)
    if w[0] <= 0.0:
        return np.inf
    return w[-1] / w[0]


@njit(cache=True)
def bayes_one_step(mu_q, Sq, J, b, S, cov_mode):
    """All tasks at once, covariance form: gain ``K = Σ_q Jᵀ (S + J Σ_q Jᵀ)⁻¹``.

    cov_mode: 0 none, 1 posterior ``Σ_q − K J Σ_q``, 2 posterior + ``K S Kᵀ`` (tasks sampled).
    Returns (ok, qdd (n,), cov (n, n)).
    """
    n = mu_q.shape[0]
    m = J.shape[0]
    JS = J @ Sq  # (m, n)
    A = S + JS @ np.ascontiguousarray(J.T)  # (m, m)
    r = np.empty((m, 1))
    r[:, 0] = b - J @ mu_q
    L = np.empty((m, m))
    cov = np.empty((n, n))
    if not _cholesky(A, L):
        return False, mu_q.copy(), cov
    _cho_solve_inplace(L, r)
    qdd = mu_q + r.reshape(m) @ JS
    if cov_mode > 0:
        Y = JS.copy()
        _cho_solve_inplace(L, Y)  # (m, n) = A⁻¹ J Σ_q, so K = Yᵀ
        cov = Sq - np.ascontiguousarray(JS.T) @ Y
        if cov_mode == 2:
            cov += np.ascontiguousarray(Y.T) @ (S @ Y)
        cov = 0.5 * (cov + cov.T)
    return True, qdd, cov


@njit(cache=True)
def bayes_recursive(mu_q, Sq, J, b, S, offsets, max_cond, cov_mode, want_cond):
    """Condition on the tasks one after another (paper Sec. III-C), in the given order.

    Each step uses the posterior of the previous one as its prior. With ``max_cond > 0`` the
    recursion stops before the first task whose ``Σ_i + J_i Σ J_iᵀ`` has a larger condition
    number. cov_mode as in :func:`bayes_one_step`; with 2 the spread added by sampling each
    task is propagated through the later updates.
    Returns (ok, n_used, qdd (n,), cov (n, n), cond (k,)).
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
        JS = Ji @ Sig  # (m, n)
        A = S[o0:o1, o0:o1] + JS @ np.ascontiguousarray(Ji.T)
        if want_cond or max_cond > 0.0:
            cond[t] = _condition(A)
            if max_cond > 0.0 and not cond[t] <= max_cond:
                return True, t, mu, Sig + V, cond
        r = np.empty((m, 1))
        r[:, 0] = b[o0:o1] - Ji @ mu
        L = np.empty((m, m))
        if not _cholesky(A, L):
            return False, t, mu, Sig, cond
        _cho_solve_inplace(L, r)
        Y = JS.copy()
        _cho_solve_inplace(L, Y)  # (m, n) = A⁻¹ J_i Σ; gain K = Yᵀ
        mu += r.reshape(m) @ JS
        YT = np.ascontiguousarray(Y.T)
        if cov_mode == 2:
            # V ← (I − K J) V (I − K J)ᵀ + K Σ_i Kᵀ
            P = np.eye(n) - YT @ Ji
            V = P @ V @ np.ascontiguousarray(P.T) + YT @ (np.ascontiguousarray(S[o0:o1, o0:o1]) @ Y)
        Sig = Sig - np.ascontiguousarray(JS.T) @ Y
        Sig = 0.5 * (Sig + Sig.T)
    if cov_mode == 2:
        Sig = Sig + 0.5 * (V + V.T)
    return True, k, mu, Sig, cond


@njit(cache=True)
def damped_least_squares(mu_q, J, b, lam):
    """``qdd = μ_q + (JᵀJ + λI)⁻¹ Jᵀ (b − J μ_q)`` (normal-equation form, n × n solve)."""
    n = mu_q.shape[0]
    JT = np.ascontiguousarray(J.T)
    A = JT @ J
    for i in range(n):
        A[i, i] += lam
    r = b - J @ mu_q
    X = np.empty((n, 1))
    X[:, 0] = JT @ r
    L = np.empty((n, n))
    if not _cholesky(A, L):
        return False, mu_q.copy()
    _cho_solve_inplace(L, X)
    return True, mu_q + X.reshape(n)
