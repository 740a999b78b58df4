"""``hqp``, the strict hierarchical QP: against ``nullspace`` without limits, against ``qp``
with a single feasible task, against a ``cvxpy`` cascade with limits; strictness (a lower
level never gains at a higher one's expense, limits included), and its typed errors."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from problems import random_cov, random_problem, with_covariances

from wbc.errors import (
    InfeasibleError,
    InvalidInputError,
    NotPSDError,
    SolverTimeoutError,
    UnknownNameError,
)
from wbc.solvers import (
    Gaussian,
    Limits,
    Problem,
    TaskTerm,
    available_backends,
    available_solvers,
    get_solver,
)
from wbc.solvers._qp import limit_violations

#: hqp fixes each level's task rows exactly for the levels below (they move only in the null
#: space of the rows fixed above); its answers differ from an exact hierarchy by the
#: backend's tolerances and the limit relaxation below.
STRICT_RTOL = 1e-6
#: Below the first level a limit row left tight may go ``tol`` (1e-10 for daqp) of its own
#: scale past its bound (``limit_violations``' scale); ten times that for the rounding.
LIMIT_RTOL = 1e-9


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def whitened_residuals(p: Problem, x) -> list[float]:
    """|L_i⁻¹ (J_i x + bias_i − μ_i)| per task, in the order of the problem."""
    out = []
    for t in p.tasks:
        L = np.linalg.cholesky(t.target.cov)
        out.append(float(np.linalg.norm(np.linalg.solve(L, t.J @ x + t.bias - t.target.mean))))
    return out


def cvxpy_cascade(p: Problem, band: float = 1e-6) -> np.ndarray:
    """The lexicographic problem solved level by level with cvxpy (clarabel): each task's
    whitened residual minimised subject to the limits and to every higher task's ``J_i x``
    held within ``band (1 + |J_i x*|)`` of its optimum; last the prior."""
    n = p.n
    x = cp.Variable(n)
    cons = []
    lim = p.limits
    if lim is not None:
        if lim.qdd_min is not None:
            cons.append(x >= lim.qdd_min)
        if lim.qdd_max is not None:
            cons.append(x <= lim.qdd_max)
        if lim.G is not None:
            cons.append(lim.G @ x <= lim.h)
        if lim.A is not None:
            cons.append(lim.A @ x == lim.b)
    opts = {"solver": cp.CLARABEL, "tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
    for t in p.tasks:
        W = np.linalg.inv(np.linalg.cholesky(t.target.cov))
        cp.Problem(cp.Minimize(cp.sum_squares(W @ (t.J @ x + t.bias - t.target.mean))), cons).solve(
            **opts
        )
        v = t.J @ x.value
        cons = [*cons, cp.abs(t.J @ x - v) <= band * (1 + np.abs(v))]
    Wq = np.linalg.inv(np.linalg.cholesky(p.prior.cov))
    cp.Problem(cp.Minimize(cp.sum_squares(Wq @ (x - p.prior.mean))), cons).solve(**opts)
    return np.asarray(x.value)


def cutting_limits(rng, p: Problem, x) -> Limits:
    """Bounds and general rows that cut off ``x`` (0 stays feasible)."""
    width = np.abs(x) * rng.uniform(0.2, 0.9, p.n) + 0.05
    G = rng.standard_normal((3, p.n))
    G *= np.sign(G @ x)[:, None]
    return Limits(qdd_min=-width, qdd_max=width, G=G, h=0.5 * (G @ x))


# --- without limits: the null-space hierarchy -------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_hqp_equals_nullspace_when_every_task_is_feasible(seed):
    """Fewer task rows than joints (full rank): every task is met exactly, whatever its
    covariance, and both solvers then take the point nearest the prior mean in the Σ_q⁻¹
    metric (nullspace: weighted pseudo-inverses with W⁻¹ = Σ_q; hqp: the prior level)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(12, 41))
    dims = [int(rng.integers(1, 4)) for _ in range(int(rng.integers(1, 4)))]
    p = random_problem(rng, n=n, dims=dims)
    want = get_solver("nullspace").solve(p).qdd
    sol = get_solver("hqp").solve(p)
    assert rel(sol.qdd, want) < STRICT_RTOL
    assert max(whitened_residuals(p, sol.qdd)) < 1e-6  # the bands: tol · ‖C_i‖ (1 + |z|)
    assert [lv["name"] for lv in sol.info["levels"]] == [*p.task_names, "prior"]


@pytest.mark.parametrize("seed", range(6))
def test_hqp_equals_nullspace_with_conflicting_tasks(seed):
    """More task rows than joints: the lower tasks are met only in least squares. With
    identity task covariances hqp's whitened residual is nullspace's Euclidean one, so the two
    compute the same hierarchy; the prior weighting Σ_q is random (not I)."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(4, 12))
    dims = [int(rng.integers(2, 6)) for _ in range(int(rng.integers(2, 5)))]
    base = random_problem(rng, n=n, dims=dims)
    p = with_covariances(base, random_cov(rng, n, 0.5), [np.eye(m) for m in dims])
    want = get_solver("nullspace").solve(p).qdd
    got = get_solver("hqp").solve(p).qdd
    assert rel(got, want) < STRICT_RTOL


@pytest.mark.parametrize("seed", range(4))
def test_hqp_with_equality_limits_equals_nullspace_with_them_first(seed):
    """Equality limits (with a redundant row) are hqp's level 0; nullspace computes the same
    hierarchy with the equality rows as its first task (met exactly), the tasks below them
    (identity covariances: conflicting ones met in least squares) and the prior last."""
    rng = np.random.default_rng(400 + seed)
    n = int(rng.integers(6, 20))
    dims = [int(rng.integers(2, 6)) for _ in range(int(rng.integers(2, 4)))]
    base = random_problem(rng, n=n, dims=dims)
    r = int(rng.integers(1, n // 2))
    A = rng.standard_normal((r, n))
    A = np.vstack([A, A[:1] * 3.0])
    b = A @ rng.standard_normal(n)
    p = with_covariances(base, base.prior.cov, [np.eye(m) for m in dims], Limits(A=A, b=b))
    rows = TaskTerm("limits", A, np.zeros(r + 1), Gaussian(b, np.eye(r + 1)))
    want = get_solver("nullspace").solve(Problem(p.prior, [rows, *p.tasks])).qdd
    got = get_solver("hqp").solve(p).qdd
    assert rel(got, want) < STRICT_RTOL
    np.testing.assert_allclose(A @ got, b, atol=1e-9 * (1 + np.abs(b).max()))


def test_strict_priority_between_conflicting_tasks():
    """Two tasks on the same rows with different targets: the first is met exactly, the
    second as well as the first allows (here: not at all on the shared rows, exactly on its
    own extra row); swapping the order swaps the winner."""
    rng = np.random.default_rng(8)
    n = 6
    J = rng.standard_normal((2, n))
    extra = rng.standard_normal((1, n))
    prior = Gaussian(rng.standard_normal(n), random_cov(rng, n))
    t1 = TaskTerm("high", J, np.zeros(2), Gaussian(np.array([1.0, 2.0]), random_cov(rng, 2)))
    J2 = np.vstack([J, extra])
    t2 = TaskTerm("low", J2, np.zeros(3), Gaussian(np.array([-3.0, 0.0, 4.0]), np.eye(3)))
    x = get_solver("hqp").solve(Problem(prior, [t1, t2])).qdd
    np.testing.assert_allclose(J @ x, [1.0, 2.0], atol=1e-8)
    np.testing.assert_allclose(extra @ x, [4.0], atol=1e-8)
    x = get_solver("hqp").solve(Problem(prior, [t2, t1])).qdd
    np.testing.assert_allclose(J2 @ x, [-3.0, 0.0, 4.0], atol=1e-8)


def shared_direction_problem(seed: int, bounds: bool = False) -> Problem:
    """A standing-robot-like hierarchy (the shape that made the earlier ``hqp``, which held
    each level by band rows next to the equalities, find no point at its posture or prior
    level on seeds 0, 3 and 13): contact-like equalities with redundant rows; a centre-of-mass
    task, one row almost along an equality row; two tasks on the same three rows (one frame,
    different targets: the second is wholly set by the first); a posture on most joints.
    ``bounds``: box limits the equality-only answer leaves inside (so it stays the answer)."""
    rng = np.random.default_rng(seed)
    n = 14
    A = rng.standard_normal((4, n))
    A = np.vstack([A, 2.0 * A[:2]])
    b = A @ rng.standard_normal(n)
    frame = rng.standard_normal((3, n))
    com = np.vstack([A[:1] + 1e-3 * rng.standard_normal(n), rng.standard_normal((2, n))])
    tasks = [
        TaskTerm("com", com, np.zeros(3), Gaussian(rng.standard_normal(3), 1e-2 * np.eye(3))),
        TaskTerm("avoid", frame, np.zeros(3), Gaussian(rng.standard_normal(3), 0.3 * np.eye(3))),
        TaskTerm("lib", frame, np.zeros(3), Gaussian(rng.standard_normal(3), np.eye(3))),
        TaskTerm(
            "posture",
            np.eye(n)[2:],
            np.zeros(n - 2),
            Gaussian(rng.standard_normal(n - 2), np.eye(n - 2)),
        ),
    ]
    p = Problem(Gaussian(np.zeros(n), 100.0 * np.eye(n)), tasks, Limits(A=A, b=b))
    if not bounds:
        return p
    x = lexicographic_lstsq(p)
    lim = Limits(qdd_min=x - 1.0, qdd_max=x + 1.0, A=A, b=b)
    return Problem(p.prior, tasks, lim)


def lexicographic_lstsq(p: Problem, rcond: float = 1e-10, level_rcond: float = 0.0) -> np.ndarray:
    """The hierarchy of an equality-only problem by numpy least squares on null spaces, in
    the prior's whitened variable ``x = μ_q + L_q z``: ``z`` the minimum-norm solution of
    the equalities, then per task the least-squares step within what is left free
    (``lstsq``), the free space shrunk by that task's row space (``scipy`` ``null_space``),
    last the point nearest the prior mean. ``level_rcond``: both ``lstsq`` and
    ``null_space`` also cut the singular values of a task's rows on the free space below
    that fraction of their largest (their own ``rcond`` semantics: no step there, the
    direction stays free); hqp's smooth band above the cut (``level_rcond`` to twice it)
    has no counterpart here, so a problem with a singular value in it is refused."""
    import scipy.linalg

    Lq = np.linalg.cholesky(p.prior.cov)
    mu = p.prior.mean
    Az, bz = p.limits.A @ Lq, p.limits.b - p.limits.A @ mu
    z = np.linalg.lstsq(Az, bz, rcond=rcond)[0]
    N = scipy.linalg.null_space(Az, rcond=rcond)
    for t in p.tasks:
        W = np.linalg.inv(np.linalg.cholesky(t.target.cov))
        C = W @ t.J @ Lq
        d = W @ (t.target.mean - t.bias - t.J @ mu)
        M = C @ N
        if M.size and np.linalg.norm(M, 2) > rcond * np.linalg.norm(C, 2):
            cut = max(rcond * np.linalg.norm(C, 2) / np.linalg.norm(M, 2), level_rcond)
            s = np.linalg.svd(M, compute_uv=False) / np.linalg.norm(M, 2)
            band = (s > level_rcond) & (s < 2.0 * level_rcond)
            assert not np.any(band), f"{t.name}: singular values {s[band]} in hqp's band"
            z = z + N @ np.linalg.lstsq(M, d - C @ z, rcond=cut)[0]
            N = N @ scipy.linalg.null_space(M, rcond=cut)
    z = z - N @ (N.T @ z)
    return mu + Lq @ z


@pytest.mark.parametrize("seed", [0, 3, 13, 21])
def test_levels_sharing_directions_with_the_equalities(seed):
    """The shared-direction hierarchy (seeds where band rows found no point): hqp solves it,
    equals the numpy null-space cascade, keeps the equalities, gives the task wholly set by
    the one above it no directions of its own (``rank`` 0), and leaves every level's
    residual where that level set it."""
    p = shared_direction_problem(seed)
    sol = get_solver("hqp", rcond=0).solve(p)  # the exact cascade
    want = lexicographic_lstsq(p)
    assert rel(sol.qdd, want) < STRICT_RTOL
    lim = p.limits
    np.testing.assert_allclose(lim.A @ sol.qdd, lim.b, atol=1e-9 * (1 + np.abs(lim.b).max()))
    levels = {lv["name"]: lv for lv in sol.info["levels"]}
    assert levels["lib"]["rank"] == 0 and levels["avoid"]["rank"] == 3
    for lv, r in zip(sol.info["levels"], whitened_residuals(p, sol.qdd)):
        assert abs(r - lv["residual"]) <= 1e-9 * (1 + r), lv["name"]


@pytest.mark.parametrize("seed", [0, 3, 13, 21])
def test_a_level_leaves_the_directions_it_has_nearly_lost(seed):
    """The same hierarchy at the default ``rcond``: the centre-of-mass row that lies almost
    along an equality row is a direction the equalities nearly set (its singular value on
    their null space 1e-3 of the level's largest): the level takes no step there and leaves
    it free, as ``lstsq`` / ``null_space`` with that ``rcond`` on the level's own scale do;
    the other levels are as in the exact cascade."""
    from wbc.solvers._hqp import RCOND

    p = shared_direction_problem(seed)
    sol = get_solver("hqp").solve(p)
    want = lexicographic_lstsq(p, level_rcond=RCOND)
    assert rel(sol.qdd, want) < STRICT_RTOL
    assert rel(want, lexicographic_lstsq(p)) > 1e-4  # the cut changes the answer
    lim = p.limits
    np.testing.assert_allclose(lim.A @ sol.qdd, lim.b, atol=1e-9 * (1 + np.abs(lim.b).max()))
    levels = {lv["name"]: lv for lv in sol.info["levels"]}
    assert levels["com"]["dropped"] == 1 and levels["com"]["rank"] == 2
    assert levels["lib"]["rank"] == 0 and levels["avoid"]["rank"] == 3


def band_problem(sigma: float) -> Problem:
    """x (3,) ~ N(0, I); task ``a``: x0 = 1; task ``b``: x1 = 2 and
    ``cos θ x0 + sin θ x2 = 3`` with ``sin θ = sigma`` (identity covariances, orthonormal
    rows: with every direction free ``b``'s singular values are 1 and 1). On what ``a``
    leaves free they are 1 and ``sigma``: ``a`` has nearly set ``b``'s second row (its
    retention is ``sigma``). The exact step along x2 is ``(3 − cos θ) / sigma``; none leaves
    x2 to the prior (0)."""
    prior = Gaussian(np.zeros(3), np.eye(3))
    a = TaskTerm("a", np.array([[1.0, 0.0, 0.0]]), [0.0], Gaussian([1.0], [[1.0]]))
    Jb = np.array([[0.0, 1.0, 0.0], [np.sqrt(1.0 - sigma**2), 0.0, sigma]])
    b = TaskTerm("b", Jb, np.zeros(2), Gaussian([2.0, 3.0], np.eye(2)))
    return Problem(prior, [a, b])


def band_exact(sigma: float) -> float:
    """The exact (undamped) x2 of :func:`band_problem`."""
    return (3.0 - np.sqrt(1.0 - sigma**2)) / sigma


def test_a_task_s_own_uneven_covariance_is_not_a_lost_direction():
    """A top-level task whose covariance is uneven (standard deviations 1e-3 apart) but
    whose rows are independent and free loses nothing: hqp at its default ``rcond`` equals
    ``nullspace`` and the exact cascade, no direction dropped or filtered (the retention
    ``σ_j(C Z) / σ_j(C)`` is 1 whatever the task's own weighting)."""
    prior = Gaussian(np.zeros(4), np.eye(4))
    for cov in (np.diag([1e-6, 1e-2]), np.diag([1e-6, (1e-3 / 1.5e-2) ** 2])):
        t = TaskTerm("t", np.eye(4)[:2], np.zeros(2), Gaussian([1.0, 1.0], cov))
        p = Problem(prior, [t], Limits(qdd_min=-10 * np.ones(4), qdd_max=10 * np.ones(4)))
        sol = get_solver("hqp").solve(p)
        np.testing.assert_allclose(sol.qdd, [1.0, 1.0, 0.0, 0.0], atol=1e-8)
        assert rel(sol.qdd, get_solver("hqp", rcond=0).solve(p).qdd) < STRICT_RTOL
        (lv, _prior) = sol.info["levels"]
        assert lv["dropped"] == 0 and lv["filtered"] == 0 and lv["rank"] == 2


def test_near_singular_directions_enter_a_level_smoothly():
    """Along a direction whose singular value crosses the band ``[rcond, 2 rcond]`` of the
    level's largest, the step goes from none (below: the direction dropped and left free,
    the prior's 0) to the exact one (above: nullspace's, undamped) without a jump, and is
    the fraction ``φ = 3u² − 2u³`` (C¹) of the exact one in between, never more; the other
    directions are exact throughout."""
    rc = 1e-2
    hqp = get_solver("hqp", rcond=rc)
    sigmas = rc * np.linspace(0.5, 2.5, 201)
    x2 = []
    for s in sigmas:
        p = band_problem(s)
        sol = hqp.solve(p)
        x = sol.qdd
        np.testing.assert_allclose(x[:2], [1.0, 2.0], atol=1e-8)
        x2.append(x[2])
        u = min(max(s / rc - 1.0, 0.0), 1.0)
        phi = u * u * (3.0 - 2.0 * u)
        phi = phi if phi >= 1e-6 else 0.0
        assert abs(x[2] - phi * band_exact(s)) <= 1e-6 * (1 + band_exact(s)), (s, x[2])
        exact = get_solver("nullspace").solve(p).qdd
        if s >= 2 * rc:
            assert rel(x, exact) < STRICT_RTOL
        levels = {lv["name"]: lv for lv in sol.info["levels"]}
        assert levels["b"]["dropped"] == (1 if s <= rc else 0)
        assert levels["b"]["filtered"] == (1 if rc < s < 2 * rc else 0)
    x2 = np.array(x2)
    assert np.all(x2[sigmas <= rc] == 0.0)
    assert np.all(np.abs(x2) <= band_exact(sigmas) + 1e-9)  # never past the exact step
    # no jump: neighbouring sigmas (1 % of rcond apart) move x2 by at most 1.5 % of the
    # exact step at rcond; the hard cut (a direction taken exactly as soon as it passes
    # rcond) jumps by all of it
    assert np.max(np.abs(np.diff(x2))) < 0.015 * band_exact(rc)
    assert get_solver("hqp", rcond=0).solve(band_problem(0.5 * rc)).qdd[2] == pytest.approx(
        band_exact(0.5 * rc), rel=1e-6
    )


@pytest.mark.parametrize("backend", ["clarabel", "piqp"])
def test_shared_directions_with_bounds_on_other_backends(backend):
    """The same hierarchy with box limits and the equalities on clarabel (whose duals come
    as lists: once a TypeError in the stationarity check) and piqp: the answer equals the
    numpy cascade (the bounds are not active there) and keeps every limit."""
    if backend not in available_backends():
        pytest.skip(f"{backend} not installed")
    for seed in (0, 3):
        p = shared_direction_problem(seed, bounds=True)
        sol = get_solver("hqp", backend=backend, rcond=0).solve(p)
        assert sol.info["backend"] == backend
        assert rel(sol.qdd, lexicographic_lstsq(p)) < 1e-5
        assert limit_violations(p.limits, sol.qdd) <= 1e-8


# --- with limits ------------------------------------------------------------------------------


def test_a_lower_task_never_gains_at_a_limit_or_a_higher_task():
    """x0 + x1 <= 1 at level 0; task 1 wants x1 = 0, task 2 wants x0 = 5 (and is far more
    precise). The hierarchy gives x = (1, 0, 0): task 2 takes what the limit leaves after
    task 1, no more; a weighted QP with the same covariances trades task 1 for task 2."""
    prior = Gaussian(np.zeros(3), np.eye(3))
    t1 = TaskTerm("keep_x1", np.array([[0.0, 1.0, 0.0]]), [0.0], Gaussian([0.0], [[1.0]]))
    t2 = TaskTerm("push_x0", np.array([[1.0, 0.0, 0.0]]), [0.0], Gaussian([5.0], [[1e-6]]))
    lim = Limits(G=np.array([[1.0, 1.0, 0.0]]), h=np.array([1.0]))
    p = Problem(prior, [t1, t2], lim)
    x = get_solver("hqp").solve(p).qdd
    np.testing.assert_allclose(x, [1.0, 0.0, 0.0], atol=1e-8)
    assert lim.violation(x) <= 1e-12
    x_qp = get_solver("qp").solve(p).qdd
    assert x_qp[1] < -1.0  # the weighted objective gives task 1 up for task 2


@pytest.mark.parametrize("seed", range(5))
def test_hqp_with_limits_equals_a_cvxpy_cascade(seed):
    """Random problems with bounds and rows that cut the free answer: hqp keeps every limit,
    matches the cascade solved level by level in cvxpy (its bands of 1e-6 make it the
    looser of the two), and no level's residual at the end exceeds the one it had at its
    own level (a lower level never gains at a higher one's expense)."""
    rng = np.random.default_rng(200 + seed)
    base = random_problem(rng, n=int(rng.integers(6, 25)))
    free = get_solver("nullspace").solve(base).qdd
    lim = cutting_limits(rng, base, free)
    p = Problem(base.prior, base.tasks, lim)
    sol = get_solver("hqp").solve(p)
    assert lim.violation(sol.qdd) <= 1e-9 * (1 + np.abs(sol.qdd).max())
    ref = cvxpy_cascade(p)
    got_r, ref_r = whitened_residuals(p, sol.qdd), whitened_residuals(p, ref)
    np.testing.assert_allclose(got_r, ref_r, atol=1e-4 * (1 + max(ref_r)))
    assert rel(sol.qdd, ref) < 1e-3
    for lv, r in zip(sol.info["levels"], got_r):
        assert r <= lv["residual"] + 1e-6, (lv["name"], r, lv["residual"])  # the bands


@pytest.mark.parametrize("seed", range(4))
def test_one_feasible_task_equals_qp_with_the_task_as_an_equality(seed):
    """With one task that the limits allow to be met, the hierarchy meets it and then takes
    the prior's best point: that is qp with no task, the task's rows as equalities."""
    rng = np.random.default_rng(300 + seed)
    n = int(rng.integers(5, 30))
    base = random_problem(rng, n=n, dims=[int(rng.integers(1, min(n, 6)))])
    (t,) = base.tasks
    x_ok = rng.standard_normal(n)  # a point that meets the task and lies inside the limits
    task = TaskTerm(t.name, t.J, t.bias, Gaussian(t.J @ x_ok + t.bias, t.target.cov))
    G = rng.standard_normal((4, n))
    lim = Limits(qdd_min=x_ok - 0.3, qdd_max=x_ok + 0.4, G=G, h=G @ x_ok + 0.1)
    hqp = get_solver("hqp").solve(Problem(base.prior, [task], lim)).qdd
    eq = lim & Limits(A=t.J, b=task.target.mean - t.bias)
    qp = get_solver("qp").solve(Problem(base.prior, [], eq)).qdd
    assert rel(hqp, qp) < STRICT_RTOL
    assert limit_violations(lim, hqp) <= LIMIT_RTOL


def test_hqp_with_equalities_and_redundant_rows():
    """Equality limits with redundant rows (as four contact points on one rigid foot): the
    independent part goes to the backend; the answer holds every row and matches qp with the
    first task as a further equality when that task is feasible."""
    rng = np.random.default_rng(12)
    n = 14
    base = random_problem(rng, n=n, dims=[3, 2])
    A = rng.standard_normal((4, n))
    A = np.vstack([A, rng.standard_normal((3, 4)) @ A])
    b = A @ rng.standard_normal(n)
    p = Problem(base.prior, base.tasks, Limits(A=A, b=b))
    x = get_solver("hqp").solve(p).qdd
    np.testing.assert_allclose(A @ x, b, atol=1e-9 * (1 + np.abs(b).max()))
    # 4 + 3 + 2 = 9 independent rows < n: every task is met, then the prior
    rows = Limits(A=np.vstack([A, p.J]), b=np.concatenate([b, p.b]))
    want = get_solver("bayesian").solve(Problem(base.prior, [], rows)).qdd
    assert rel(x, want) < STRICT_RTOL


@pytest.mark.parametrize(("backend", "rtol"), [("piqp", 1e-5), ("clarabel", 1e-3)])
def test_other_backends_agree(backend, rtol):
    """On its default band (``BAND_TOL``) a backend agrees with daqp to about that band
    (clarabel: 1e-7, so 1e-3 in the command), or refuses with a typed error."""
    if backend not in available_backends():
        pytest.skip(f"{backend} not installed")
    for seed in range(3):
        rng = np.random.default_rng(21 + seed)
        base = random_problem(rng, n=int(rng.integers(5, 20)), dims=[2, 3])
        lim = cutting_limits(rng, base, get_solver("nullspace").solve(base).qdd)
        p = Problem(base.prior, base.tasks, lim)
        want = get_solver("hqp").solve(p).qdd
        got = get_solver("hqp", backend=backend).solve(p)
        assert got.info["backend"] == backend
        assert rel(got.qdd, want) < rtol
        assert lim.violation(got.qdd) <= 1e-6


def test_hqp_on_the_planar_arm_with_torque_limits():
    """A fixed-base experiment's problem (the 3-link planar arm, a reach whose torques exceed
    the limits, built by the Controller): hqp keeps the torque limits, equals the cvxpy
    cascade, and the closed loop in MuJoCo stays within them."""
    from wbc.control import Controller, RobotLimits, simulate
    from wbc.robots import get_robot
    from wbc.tasks import Attractor, DefaultPrior

    robot = get_robot("planar", n_links=3)
    tau_max = np.array([40.0, 20.0, 8.0])
    reach = Attractor("reach", "ee", [2.0, -1.0], kp=100.0, axes=(0, 1))
    ctrl = Controller(
        robot.model,
        DefaultPrior(kd=2.0),
        [reach],
        "hqp",
        limits=RobotLimits(tau_max=tau_max),
        dt=0.01,
    )
    q0 = np.array(robot.q_home, dtype=float)
    p = ctrl.problem(0.0, q0, np.zeros(3))
    assert p.limits is not None
    x = get_solver("hqp").solve(p).qdd
    assert limit_violations(p.limits, x) <= LIMIT_RTOL
    assert rel(x, cvxpy_cascade(p)) < 1e-3
    roll = simulate(robot, ctrl, 1.0)
    assert np.all(np.abs(roll.tau) <= tau_max * (1 + 1e-6))
    assert np.any(np.abs(roll.tau) >= tau_max * (1 - 1e-3))  # the limits were active


# --- errors -----------------------------------------------------------------------------------


def test_hqp_is_registered():
    assert "hqp" in available_solvers()
    assert get_solver("hqp").supports_limits


def test_infeasible_limits_raise_with_problem_and_status():
    rng = np.random.default_rng(1)
    base = random_problem(rng, n=4, dims=[2])
    G = np.vstack([np.eye(4)[0], -np.eye(4)[0]])
    p = Problem(base.prior, base.tasks, Limits(G=G, h=np.array([-1.0, -1.0])))  # x0<=-1, x0>=1
    with pytest.raises(InfeasibleError) as err:
        get_solver("hqp").solve(p)
    assert err.value.problem is p and err.value.status == "infeasible"
    assert err.value.backend == "daqp"


def test_bad_options_and_covariances():
    with pytest.raises(UnknownNameError):
        get_solver("hqp", backend="nope")
    if "quadprog" in available_backends():
        with pytest.raises(InvalidInputError, match="semi-definite") as err:
            get_solver("hqp", backend="quadprog")
        assert err.value.param == "backend"
    for tol in (0.0, 1.0, -1e-9, True):
        with pytest.raises(InvalidInputError):
            get_solver("hqp", tol=tol)
    for rcond in (0.5, 1.0, -1e-3, True, False, "1e-2"):
        with pytest.raises(InvalidInputError) as err:
            get_solver("hqp", rcond=rcond)
        assert err.value.param == "rcond"
    assert get_solver("hqp", rcond=0).rcond == 0.0
    with pytest.raises(InvalidInputError):
        get_solver("hqp", time_limit=0.0)
    rng = np.random.default_rng(1)
    base = random_problem(rng, n=4, dims=[2])
    p = with_covariances(base, np.eye(4), [np.diag([1.0, 0.0])])
    with pytest.raises(NotPSDError) as err:
        get_solver("hqp").solve(p)
    assert err.value.param == "problem.tasks[0].target.cov"
    p = with_covariances(base, np.diag([1.0, 1.0, 1.0, 0.0]), [np.eye(2)])
    with pytest.raises(NotPSDError) as err:
        get_solver("hqp").solve(p)
    assert err.value.param == "problem.prior.cov"


def test_time_limit_bounds_the_cascade():
    rng = np.random.default_rng(2)
    p = random_problem(rng, n=30, dims=[6, 6, 6, 6])
    with pytest.raises(SolverTimeoutError) as err:
        get_solver("hqp", time_limit=1e-7).solve(p)
    assert err.value.time_limit <= 1e-7 and err.value.status == "timeout"
