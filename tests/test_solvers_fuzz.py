"""A seeded fuzz of the solvers at the extremes: no wrong vector is ever returned as optimal.

Thousands of random problems (n 2–40, 1–5 tasks, task covariances from 1e-14 to 1e6 and prior
covariances from 1e-8 to 1e8, rank-deficient, conflicting and near-exact tasks, more task rows
than joints) are solved by ``bayesian`` (both forms) and ``qp`` (daqp and osqp; the other
backends on a smaller sample), with and without limits. Each answer is either

- within 1e-6 (relative) of a reference computed in long double (64-bit mantissa) by the
  better conditioned of two square-root forms, whose own error bound is below 1e-8
  (``problems.reference``; an answer to a problem long double cannot pin down fails), or,
  with limits, of the
  minimiser on its active set computed the same way and verified optimal (multipliers of the
  right sign, every other row satisfied: the KKT conditions, in long double); and inside
  every limit row to the tolerance of that row;
- or a typed refusal (``SolverError`` and its subclasses), counted by status.

Anything else (a wrong vector, an untyped exception, a limit violated) fails the test. The
counts are printed (``pytest -s``) and are part of every assertion message.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest
from problems import _ld_cholesky, _ld_forward, _ld_qr, reference

from wbc.errors import SolverError
from wbc.solvers import Gaussian, Limits, Problem, TaskTerm, available_backends, get_solver
from wbc.solvers._qp import FEASIBILITY_TOL, limit_violations

#: The accuracy every returned answer must have, relative to the reference.
REL_TOL = 1e-6

#: Problems drawn (about 25 s of CPU): all go to ``bayesian`` (both forms), every 2nd to qp
#: on daqp and osqp, every 4th with limits to those two, every 40th (80th with limits) to the
#: other backends.
N_PROBLEMS = 3000

_LD = np.longdouble


def _cov(rng: np.random.Generator, k: int, scale: float) -> np.ndarray:
    """A random SPD (k, k) matrix with largest eigenvalue ``scale`` and a spread of up to
    about 1e5 between its eigenvalues."""
    A = rng.standard_normal((k, k)) * np.exp(rng.uniform(-3.0, 3.0, k))
    C = A @ A.T / k + 1e-3 * np.eye(k)
    return scale * C / np.max(np.linalg.eigvalsh(C))


def fuzz_problem(rng: np.random.Generator) -> Problem:
    """One random problem of the regimes of the module docstring."""
    n = int(rng.integers(2, 41))
    prior = Gaussian(rng.standard_normal(n), _cov(rng, n, 10.0 ** rng.uniform(-8, 8)))
    tasks: list[TaskTerm] = []
    for i in range(int(rng.integers(1, 6))):
        m = int(rng.integers(1, min(n + 4, 12)))
        kind = int(rng.integers(0, 4))
        J = rng.standard_normal((m, n)) * 10.0 ** rng.uniform(-1, 1)
        if kind == 1 and m > 1:  # rank-deficient
            r = int(rng.integers(1, m))
            J = rng.standard_normal((m, r)) @ rng.standard_normal((r, n))
        elif kind == 2 and tasks:  # conflicting: rows of an earlier task, another target
            J = tasks[int(rng.integers(len(tasks)))].J.copy()
            m = J.shape[0]
        S = _cov(rng, m, 10.0 ** rng.uniform(-14, 6))
        target = Gaussian(3.0 * rng.standard_normal(m), S)
        tasks.append(TaskTerm(f"t{i}", J, rng.standard_normal(m), target))
    return Problem(prior, tasks)


def fuzz_limits(rng: np.random.Generator, p: Problem, free: np.ndarray) -> Limits:
    """Bounds on some joints and up to three general rows, cutting off the unconstrained
    optimum ``free``; ``qdd = 0`` stays feasible, so the set is never empty."""
    n = p.n
    width = np.abs(free) * rng.uniform(0.2, 0.9, n) + 0.05 * (1.0 + np.abs(free))
    lo, hi = -width, width.copy()
    lo[rng.random(n) < 0.3] = -np.inf
    hi[rng.random(n) < 0.3] = np.inf
    k = int(rng.integers(0, 4))
    G = rng.standard_normal((k, n))
    G *= np.where(G @ free >= 0, 1.0, -1.0)[:, None]
    h = (G @ free) * rng.uniform(0.3, 0.9, k) + 1e-3
    return Limits(qdd_min=lo, qdd_max=hi, G=G if k else None, h=h if k else None)


def _ld_lstsq(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    Q, R = _ld_qr(A)
    c = A.shape[1]
    t = (Q.T @ y)[:c]
    z = np.zeros(c, dtype=_LD)
    for i in range(c - 1, -1, -1):
        z[i] = (t[i] - R[i, i + 1 :] @ z[i + 1 :]) / R[i, i]
    return z


def active_set_reference(p: Problem, Gall: np.ndarray, hall: np.ndarray, active: np.ndarray):
    """Minimiser of the objective with the rows ``active`` of ``Gall x <= hall`` held as
    equalities, in long double, and whether it is the optimum of the whole problem (KKT:
    multipliers >= 0, the other rows satisfied). Returns (x, verified, (relative slacks of
    all rows, relative multipliers of the active rows))."""
    n = p.n
    mu = np.asarray(p.mu_q, dtype=_LD)
    Lq = _ld_cholesky(p.Sq)
    LS = _ld_cholesky(p.S)
    J = np.asarray(p.J, dtype=_LD)
    W = _ld_forward(LS, J @ Lq)
    c = _ld_forward(LS, np.asarray(p.b, dtype=_LD) - J @ mu)
    A = np.concatenate([W, np.eye(n, dtype=_LD)])
    y0 = np.concatenate([c, np.zeros(n, dtype=_LD)])
    B = np.asarray(Gall[active], dtype=_LD) @ Lq  # (k, n)
    d = np.asarray(hall[active], dtype=_LD) - np.asarray(Gall[active], dtype=_LD) @ mu
    k = B.shape[0]
    if k > n:
        return None, False, None
    if k == 0:
        z = _ld_lstsq(A, y0)
        nu = np.zeros(0, dtype=_LD)
    else:
        Q, R = _ld_qr(B.T)  # Bᵀ = Q1 R
        Q1, Q2 = Q[:, :k], Q[:, k:]
        if np.min(np.abs(np.diag(R))) <= 1e-14 * np.max(np.abs(np.diag(R))):
            return None, False, None
        z0 = Q1 @ _ld_forward(R.T, d)  # B z0 = d
        zz = _ld_lstsq(A @ Q2, y0 - A @ z0) if Q2.shape[1] else np.zeros(0, dtype=_LD)
        z = z0 + Q2 @ zz
        grad = A.T @ (A @ z - y0)  # + Bᵀ ν = 0  →  R ν = −Q1ᵀ grad
        t = -(Q1.T @ grad)
        nu = np.zeros(k, dtype=_LD)
        for i in range(k - 1, -1, -1):
            nu[i] = (t[i] - R[i, i + 1 :] @ nu[i + 1 :]) / R[i, i]
    if k:  # the multipliers, from the equality form where it is well conditioned
        nu_eq = _equality_form_multipliers(J @ Lq, LS, np.asarray(p.b, dtype=_LD) - J @ mu, B, d)
        if nu_eq is not None:
            nu = nu_eq
    x = mu + Lq @ z
    xf = x.astype(float)
    gn = np.linalg.norm(Gall, axis=1)
    scale = gn * np.linalg.norm(xf) + np.abs(hall)
    slack = (np.asarray(hall, dtype=_LD) - np.asarray(Gall, dtype=_LD) @ x).astype(float)
    # tolerances of the verification: rows feasible to 1e-10 of their scale, multipliers
    # (times the row norm) not below −1e-7 of the largest (degenerate rows have ν ≈ 0)
    feasible = np.all(slack[~active] >= -1e-10 * scale[~active])
    nu_scale = float(np.max(np.abs(nu.astype(float)) * gn[active], initial=0.0)) + 1e-300
    signs = np.all(nu.astype(float) * gn[active] >= -1e-7 * nu_scale)
    detail = (slack / scale, nu.astype(float) * gn[active] / nu_scale)
    return xf, bool(feasible and signs), detail


def _equality_form_multipliers(JL, LS, r, B, d):
    """Multipliers of the rows ``B z = d`` in the equality form ``min ½|z|² + ½|e|²`` subject
    to ``JL z − LS e = r``, ``B z = d``: ``w + Kᵀ ξ = 0`` for the minimum-norm ``w`` of
    ``K w = rhs``, ``ξ = −(K Kᵀ)⁻¹ rhs`` by a QR of ``Kᵀ`` in long double. It involves no
    inverse of a task covariance (no cancellation of ``S⁻¹ (b − J x)`` as covariances
    vanish); None where ``K`` is too ill-conditioned (cond > 1e6) for long double."""
    m, k = JL.shape[0], B.shape[0]
    K = np.concatenate(
        [np.concatenate([JL, -LS], axis=1), np.concatenate([B, np.zeros((k, m), _LD)], axis=1)]
    )
    rhs = np.concatenate([r, d])
    _, R = _ld_qr(K.T)
    dg = np.abs(np.diag(R))
    if not dg.min() > 1e-6 * dg.max():
        return None
    y = _ld_forward(R.T, rhs)  # Rᵀ y = rhs
    xi = np.zeros_like(y)
    for i in range(len(y) - 1, -1, -1):  # R ξ' = y, ξ = −ξ'
        xi[i] = (y[i] - R[i, i + 1 :] @ xi[i + 1 :]) / R[i, i]
    return -xi[m:]


def _all_rows(lim: Limits, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every limit as a row of ``G x <= h`` (finite bounds only)."""
    rows, rhs = [], []
    eye = np.eye(n)
    if lim.qdd_max is not None:
        f = np.isfinite(lim.qdd_max)
        rows.append(eye[f])
        rhs.append(lim.qdd_max[f])
    if lim.qdd_min is not None:
        f = np.isfinite(lim.qdd_min)
        rows.append(-eye[f])
        rhs.append(-lim.qdd_min[f])
    if lim.G is not None:
        rows.append(lim.G)
        rhs.append(lim.h)
    return np.concatenate(rows), np.concatenate(rhs)


def _limited_reference(p: Problem, x: np.ndarray) -> np.ndarray | None:
    """The verified optimum of the limited problem: a primal active-set method in long
    double, started from the rows on which ``x`` lies (drop the row of the most negative
    multiplier, or add the most violated row, until the KKT conditions hold)."""
    G, h = _all_rows(p.limits, p.n)
    scale = np.linalg.norm(G, axis=1) * np.linalg.norm(x) + np.abs(h)
    active = (h - G @ x) / scale <= 1e-9
    for _ in range(4 * len(h) + 10):
        ref, ok, detail = active_set_reference(p, G, h, active)
        if ok:
            return ref
        if detail is None:
            return None
        rel_slack, rel_nu = detail
        idx = np.flatnonzero(active)
        if rel_nu.size and rel_nu.min() < -1e-7:
            active[idx[np.argmin(rel_nu)]] = False
        else:
            out = np.where(active, np.inf, rel_slack)
            active[np.argmin(out)] = True
    return None


class Tally:
    """Counts of outcomes per solver configuration, and the failures met."""

    def __init__(self):
        self.counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
        self.failures: list[str] = []

    def record(self, label: str, fn, check) -> None:
        try:
            sol = fn()
        except SolverError as err:
            self.counts[label][f"refused:{err.status}"] += 1
            return
        except Exception as err:  # an untyped escape is what is counted
            self.counts[label]["UNTYPED"] += 1
            self.failures.append(f"{label}: untyped {type(err).__name__}: {err}")
            return
        why = check(sol)
        if why:
            self.counts[label]["WRONG"] += 1
            self.failures.append(f"{label}: {why}")
        else:
            self.counts[label]["ok"] += 1

    def report(self) -> str:
        lines = [
            f"{k:28s} " + ", ".join(f"{s} {c}" for s, c in sorted(v.items()))
            for k, v in sorted(self.counts.items())
        ]
        return "\n".join(lines + self.failures[:10])


def _rel(x, ref) -> float:
    return float(np.linalg.norm(x - ref) / max(np.linalg.norm(ref), 1e-300))


#: A reference whose own error bound exceeds this cannot judge an answer to REL_TOL.
REF_BOUND = 1e-8


def _close(ref, bound):
    def check(sol):
        if not np.all(np.isfinite(sol.qdd)):
            return "non-finite vector returned"
        if not bound <= REF_BOUND:
            return f"answered a problem that long double cannot pin down (bound {bound:.1e})"
        e = _rel(sol.qdd, ref)
        return f"relative error {e:.2e} > {REL_TOL:g}" if not e <= REL_TOL else ""

    return check


def _limited(p: Problem):
    def check(sol):
        viol = limit_violations(p.limits, sol.qdd)
        if not viol <= FEASIBILITY_TOL:
            return f"limit row violated by {viol:.2e} of its scale"
        ref = _limited_reference(p, sol.qdd)
        if ref is None:
            return "no active set near the answer is optimal (KKT fails in long double)"
        e = _rel(sol.qdd, ref)
        return f"relative error {e:.2e} > {REL_TOL:g} (limits)" if not e <= REL_TOL else ""

    return check


def test_fuzz_no_wrong_answer_is_called_optimal():
    rng = np.random.default_rng(20261216)
    tally = Tally()
    bayes = {
        "bayesian(one_step)": get_solver("bayesian"),
        "bayesian(recursive)": get_solver("bayesian", form="recursive"),
    }
    main_qp = {b: get_solver("qp", backend=b) for b in ("daqp", "osqp")}
    other_qp = {b: get_solver("qp", backend=b) for b in available_backends() if b not in main_qp}
    for i in range(N_PROBLEMS):
        p = fuzz_problem(rng)
        ref, bound = reference(p)
        for label, s in bayes.items():
            tally.record(label, lambda s=s, p=p: s.solve(p), _close(ref, bound))
        if i % 2 == 0:
            for b, s in main_qp.items():
                tally.record(f"qp[{b}]", lambda s=s, p=p: s.solve(p), _close(ref, bound))
        if i % 40 == 0:
            for b, s in other_qp.items():
                tally.record(f"qp[{b}]", lambda s=s, p=p: s.solve(p), _close(ref, bound))
        if i % 4 == 0:  # the same problem with limits
            pl = Problem(p.prior, p.tasks, fuzz_limits(rng, p, ref))
            for b, s in main_qp.items():
                tally.record(f"qp[{b}]+limits", lambda s=s, pl=pl: s.solve(pl), _limited(pl))
            if i % 80 == 0:
                for b, s in other_qp.items():
                    tally.record(f"qp[{b}]+limits", lambda s=s, pl=pl: s.solve(pl), _limited(pl))
    report = tally.report()
    print("\n" + report)
    assert not tally.failures, report
    for label in bayes:  # the closed form must mostly answer these, not mostly refuse
        c = tally.counts[label]
        assert c["ok"] >= 0.5 * sum(c.values()), report


@pytest.mark.parametrize("scale", [1e300, 1e-300])
def test_extreme_prior_covariance_is_answered_or_refused(scale):
    """A prior covariance of 1e300 leaves the tasks alone to decide (the least-squares /
    minimum-norm answer of the tasks, not qdd = 0); 1e-300 pins qdd to the prior mean."""
    rng = np.random.default_rng(3)
    n = 6
    J = rng.standard_normal((3, n))
    task = TaskTerm("t", J, np.zeros(3), Gaussian(rng.standard_normal(3), 1e-2 * np.eye(3)))
    mu = rng.standard_normal(n)
    p = Problem(Gaussian(mu, scale * np.eye(n)), [task])
    # the limit the answer tends to: μ + J⁺ (b − J μ) (huge prior), μ (tiny prior)
    want = mu + np.linalg.pinv(J) @ (task.target.mean - J @ mu) if scale > 1 else mu
    for form in ("one_step", "recursive"):
        try:
            qdd = get_solver("bayesian", form=form).solve(p).qdd
        except SolverError as err:
            assert err.status in ("inaccurate", "non-finite"), err
            continue
        np.testing.assert_allclose(qdd, want, rtol=1e-6, atol=1e-9 * np.linalg.norm(want))
