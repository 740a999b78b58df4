"""Seeded random problems for the solver tests."""

from __future__ import annotations

import numpy as np

from wbc.solvers import Gaussian, Problem, TaskTerm


def random_cov(rng: np.random.Generator, k: int, floor: float = 0.1) -> np.ndarray:
    """A random symmetric positive definite (k, k) matrix with eigenvalues >= floor."""
    A = rng.standard_normal((k, k))
    return A @ A.T / k + floor * np.eye(k)


def random_problem(
    rng: np.random.Generator,
    n: int | None = None,
    dims: list[int] | None = None,
    limits=None,
) -> Problem:
    """n in [2, 40] joints, one to five tasks of dimension 1..6 (unless given)."""
    n = int(rng.integers(2, 41)) if n is None else n
    if dims is None:
        dims = [int(rng.integers(1, 7)) for _ in range(int(rng.integers(1, 6)))]
    prior = Gaussian(rng.standard_normal(n), random_cov(rng, n))
    tasks = [
        TaskTerm(
            f"task{i}",
            rng.standard_normal((m, n)),
            rng.standard_normal(m),
            Gaussian(rng.standard_normal(m), random_cov(rng, m)),
        )
        for i, m in enumerate(dims)
    ]
    return Problem(prior, tasks, limits)


def with_covariances(problem: Problem, prior_cov, task_covs, limits=None) -> Problem:
    """The same problem with other covariances."""
    tasks = [
        TaskTerm(t.name, t.J, t.bias, Gaussian(t.target.mean, c))
        for t, c in zip(problem.tasks, task_covs)
    ]
    return Problem(Gaussian(problem.prior.mean, prior_cov), tasks, limits)


# --- an extended-precision reference (x86 long double: 64-bit mantissa, eps ≈ 1.1e-19) -----

_LD = np.longdouble


def _ld_cholesky(A: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of a symmetric positive definite matrix, in long double."""
    A = np.asarray(A, dtype=_LD)
    k = A.shape[0]
    L = np.zeros((k, k), dtype=_LD)
    for j in range(k):
        s = A[j, j] - L[j, :j] @ L[j, :j]
        if not s > 0:
            raise np.linalg.LinAlgError("not positive definite in long double")
        L[j, j] = np.sqrt(s)
        L[j + 1 :, j] = (A[j + 1 :, j] - L[j + 1 :, :j] @ L[j, :j]) / L[j, j]
    return L


def _ld_forward(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """L⁻¹ B for lower-triangular L, B (k,) or (k, c), in long double."""
    X = np.array(B, dtype=_LD)
    for i in range(L.shape[0]):
        X[i] = (X[i] - L[i, :i] @ X[:i]) / L[i, i]
    return X


def _ld_householder_lstsq(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """argmin |A z − y| for A (p, c) of full column rank, by Householder QR in long double."""
    A = np.array(A, dtype=_LD)
    y = np.array(y, dtype=_LD)
    _, c = A.shape
    for k in range(c):
        v = A[k:, k].copy()
        nv = np.sqrt(v @ v)
        if nv == 0:
            continue
        alpha = -nv if v[0] >= 0 else nv
        v[0] -= alpha
        v /= np.sqrt(v @ v)
        A[k:, k:] -= 2 * np.outer(v, v @ A[k:, k:])
        y[k:] -= 2 * v * (v @ y[k:])
    z = np.zeros(c, dtype=_LD)
    for i in range(c - 1, -1, -1):
        z[i] = (y[i] - A[i, i + 1 : c] @ z[i + 1 :]) / A[i, i]
    return z


def whitened_reference(problem: Problem) -> np.ndarray:
    """The Bayesian mean / unconstrained QP minimiser of ``problem``, computed in long double.

    With ``Σ_q = L_q L_qᵀ`` and ``S = L_S L_Sᵀ`` (both positive definite), ``qdd = μ_q + L_q z``
    where ``z`` minimises ``|z|² + |L_S⁻¹ (J (μ_q + L_q z) − b)|²``: the stacked whitened
    least-squares problem ``[L_S⁻¹ J L_q; I] z ≈ [L_S⁻¹ (b − J μ_q); 0]``, solved by Householder
    QR. Its condition number is that of the stacked matrix, not its square (the normal
    equations, the information form), so it stays accurate as task covariances vanish.
    """
    p = problem
    mu = np.asarray(p.mu_q, dtype=_LD)
    Lq = _ld_cholesky(p.Sq)
    if p.J.shape[0] == 0:
        return mu.astype(float)
    LS = _ld_cholesky(p.S)
    J = np.asarray(p.J, dtype=_LD)
    W = _ld_forward(LS, J @ Lq)  # (M, n)
    c = _ld_forward(LS, np.asarray(p.b, dtype=_LD) - J @ mu)
    n = p.n
    A = np.concatenate([W, np.eye(n, dtype=_LD)], axis=0)
    y = np.concatenate([c, np.zeros(n, dtype=_LD)])
    z = _ld_householder_lstsq(A, y)
    return (mu + Lq @ z).astype(float)


def _ld_qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Full Householder QR of A (p, c), p >= c, in long double: Q (p, p), R (c, c)."""
    A = np.array(A, dtype=_LD)
    p, c = A.shape
    Q = np.eye(p, dtype=_LD)
    for k in range(c):
        v = A[k:, k].copy()
        nv = np.sqrt(v @ v)
        if nv == 0:
            continue
        v[0] += nv if v[0] >= 0 else -nv
        v /= np.sqrt(v @ v)
        A[k:, k:] -= 2 * np.outer(v, v @ A[k:, k:])
        Q[:, k:] -= 2 * np.outer(Q[:, k:] @ v, v)
    return Q, A[:c, :c]


def _ld_qr_r(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thin Householder QR of A (p, c), p >= c, in long double: Q's first c columns, R."""
    Q, R = _ld_qr(A)
    return Q[:, : R.shape[0]], R


def reference(problem: Problem) -> tuple[np.ndarray, float]:
    """The Bayesian mean in long double by two square-root forms, and the one with the smaller
    error bound: (qdd (n,), bound on its relative error).

    - the stacked whitened least squares (:func:`whitened_reference`), accurate when the
      near-exact tasks fix every joint; its bound ``u (κ + κ² |res| / (|A| |z|))``;
    - the minimum-norm form ``min |z|² + |e|²`` s.t. ``J L_q z − L_S e = b − J μ_q`` (QR of
      ``[J L_q, −L_S]ᵀ``), accurate when ``S + J Σ_q Jᵀ`` is not nearly singular; its bound
      ``u κ |w| |L_q| / |qdd|``.

    ``u`` is the long-double unit roundoff (times 10). The bounds use condition numbers of the
    triangular factors (their singular values in float64).
    """
    p = problem
    u = 10 * float(np.finfo(_LD).eps)
    mu = np.asarray(p.mu_q, dtype=_LD)
    Lq = _ld_cholesky(p.Sq)
    if p.J.shape[0] == 0:
        return mu.astype(float), 0.0
    LS = _ld_cholesky(p.S)
    J = np.asarray(p.J, dtype=_LD)
    nLq = float(np.linalg.norm(Lq.astype(float), 2))
    # stacked
    W = _ld_forward(LS, J @ Lq)
    c = _ld_forward(LS, np.asarray(p.b, dtype=_LD) - J @ mu)
    n, m = p.n, p.J.shape[0]
    A = np.concatenate([W, np.eye(n, dtype=_LD)], axis=0)
    y = np.concatenate([c, np.zeros(n, dtype=_LD)])
    Q, R = _ld_qr_r(A)
    t = Q.T @ y
    z = np.zeros(n, dtype=_LD)
    for i in range(n - 1, -1, -1):
        z[i] = (t[i] - R[i, i + 1 :] @ z[i + 1 :]) / R[i, i]
    x1 = mu + Lq @ z
    sv = np.linalg.svd(R.astype(float), compute_uv=False)
    kap = sv[0] / sv[-1]
    res = float(np.linalg.norm((A @ z - y).astype(float)))
    nz = float(np.linalg.norm(z.astype(float)))
    b1 = u * (kap * nz + kap**2 * res / sv[0]) * nLq / float(np.linalg.norm(x1.astype(float)))
    # minimum norm
    C = np.concatenate([J @ Lq, -LS], axis=1)
    r = np.asarray(p.b, dtype=_LD) - J @ mu
    Q2, R2 = _ld_qr_r(C.T)
    w = Q2 @ _ld_forward(R2.T, r)
    x2 = mu + Lq @ w[:n]
    sv2 = np.linalg.svd(R2.astype(float), compute_uv=False)
    kap2 = sv2[0] / sv2[-1] if sv2[-1] > 0 else np.inf
    nw = float(np.linalg.norm(w.astype(float)))
    b2 = u * kap2 * nw * nLq / float(np.linalg.norm(x2.astype(float)))
    del m
    return (x1.astype(float), b1) if b1 <= b2 else (x2.astype(float), b2)
