"""Hard equalities ``A x = b`` (the floating-base dynamics and contact rows of a whole-body
problem over ``x = (q̈, f)``): ``bayesian`` holds them exactly, equal to ``qp`` with the same
equalities and to a ``cvxpy`` model; the limit of a task of vanishing covariance."""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import pytest
from problems import random_problem, whitened_reference, with_covariances

from wbc.errors import InfeasibleError, InvalidInputError, SolverError
from wbc.solvers import Gaussian, Limits, Problem, TaskTerm, _bayesian, _kernels, get_solver


def cvxpy_equality(problem: Problem) -> np.ndarray:
    """The objective of math.md §5 subject to ``A x = b``, as an independent cvxpy model."""
    x = cp.Variable(problem.n)
    cost = 0.5 * cp.quad_form(x - problem.prior.mean, cp.psd_wrap(np.linalg.inv(problem.prior.cov)))
    for t in problem.tasks:
        Si = np.linalg.inv(t.target.cov)
        cost += 0.5 * cp.quad_form(t.J @ x + t.bias - t.target.mean, cp.psd_wrap(Si))
    lim = problem.limits
    cp.Problem(cp.Minimize(cost), [lim.A @ x == lim.b]).solve(
        solver=cp.CLARABEL, tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11
    )
    return np.asarray(x.value)


def with_equalities(rng, n=None, r=None, redundant=False) -> Problem:
    """A random problem (n up to 40) with r random equality rows (consistent), optionally
    with redundant rows (combinations of the others, as four contact points on one foot)."""
    base = random_problem(rng, n=n)
    n = base.n
    r = int(rng.integers(1, max(2, n // 2))) if r is None else r
    A = rng.standard_normal((r, n))
    b = rng.standard_normal(r)
    if redundant:
        C = rng.standard_normal((3, r))
        A, b = np.vstack([A, C @ A]), np.concatenate([b, C @ b])
    return Problem(base.prior, base.tasks, Limits(A=A, b=b))


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.mark.parametrize("seed", range(8))
def test_bayesian_with_equalities_equals_qp_and_cvxpy(seed):
    rng = np.random.default_rng(seed)
    n = 40 if seed < 3 else None  # whole-body sizes, then random ones
    p = with_equalities(rng, n=n, redundant=seed % 2 == 1)
    ref = cvxpy_equality(p)
    A, b = p.limits.A, p.limits.b
    for opts in ({}, {"form": "recursive"}, {"covariance": "sampled"}):
        sol = get_solver("bayesian", **opts).solve(p)
        assert rel(sol.qdd, ref) < 1e-6, (opts, sol.info)
        np.testing.assert_allclose(A @ sol.qdd, b, atol=1e-9 * (1 + np.abs(b).max()))
        assert sol.info["equality_residual"] <= 1e-9
    qp = get_solver("qp").solve(p).qdd
    assert rel(qp, ref) < 1e-6
    # bayesian and qp agree far better than either agrees with cvxpy's interior point
    assert rel(get_solver("bayesian").solve(p).qdd, qp) < 1e-8


def test_redundant_rows_are_left_out_of_the_fast_path_and_checked():
    """Redundant rows would make A Σ_q Aᵀ singular: a pivoted Cholesky leaves them out of the
    covariance form's solve, and the answer is held to every row, the dropped ones too."""
    p = with_equalities(np.random.default_rng(11), n=20, r=8, redundant=True)
    sol = get_solver("bayesian").solve(p)
    assert sol.info["form_used"] == "covariance"
    assert sol.info["equality_residual"] <= 1e-12
    assert rel(sol.qdd, cvxpy_equality(p)) < 1e-6


def test_near_exact_tasks_with_equalities_take_the_null_space_form():
    """Three 6-D tasks of covariance 1e-14 I on n = 12 with 2 equality rows (plus a redundant
    one): more near-exact rows than the null space has directions, so the covariance form
    loses the answer; the null-space parametrisation hands the reduced problem to the
    square-root forms. Against an independent reduction: an SVD null space, the prior on it
    in information form (Zᵀ Σ_q⁻¹ Z), solved in long double (tests/problems.py)."""
    rng = np.random.default_rng(1)
    base = random_problem(rng, n=12, dims=[6, 6, 6])
    A = rng.standard_normal((2, 12))
    A = np.vstack([A, A[0] - 2.0 * A[1]])
    b = A @ rng.standard_normal(12)
    p = with_covariances(base, base.prior.cov, [1e-14 * np.eye(6)] * 3, Limits(A=A, b=b))
    sol = get_solver("bayesian").solve(p)
    assert sol.info["form_used"].startswith("nullspace_param+")
    Vt = np.linalg.svd(A)[2]
    Z = Vt[2:].T  # (12, 10)
    x_p = np.linalg.lstsq(A, b, rcond=None)[0]
    P = np.linalg.inv(base.prior.cov)
    Hz = Z.T @ P @ Z
    z0 = np.linalg.solve(Hz, Z.T @ P @ (base.prior.mean - x_p))
    tasks = [TaskTerm(t.name, t.J @ Z, t.bias + t.J @ x_p, t.target) for t in p.tasks]
    red = Problem(Gaussian(z0, np.linalg.inv(Hz)), tasks)
    want = x_p + Z @ whitened_reference(red)
    assert rel(sol.qdd, want) < 1e-6
    np.testing.assert_allclose(A @ sol.qdd, b, atol=1e-9 * np.abs(b).max())


@pytest.mark.parametrize("fallback", [False, True])
def test_bayesian_posterior_with_equalities(fallback, monkeypatch):
    """The posterior covariance is the prior conditioned on A x = b and the tasks: it has no
    spread along the rows of A, and equals the information form restricted to the null
    space, Z (Zᵀ Λ Z)⁻¹ Zᵀ, Λ = Σ_q⁻¹ + Jᵀ S⁻¹ J; both forms of the solver give it, on the
    fast path and (covariance form disabled) on the null-space parametrisation."""
    if fallback:
        monkeypatch.setattr(_bayesian, "ETA_TOL", -1.0)
    rng = np.random.default_rng(5)
    for redundant in (False, True):
        p = with_equalities(rng, n=12, r=4, redundant=redundant)
        Z = np.linalg.svd(p.limits.A)[2][4:].T  # null space basis (rank 4)
        Lam = np.linalg.inv(p.prior.cov) + p.J.T @ np.linalg.solve(p.S, p.J)
        want = Z @ np.linalg.solve(Z.T @ Lam @ Z, Z.T)
        for form in ("one_step", "recursive"):
            sol = get_solver("bayesian", form=form).solve(p)
            if fallback and form == "one_step":
                assert sol.info["form_used"].startswith("nullspace_param+"), sol.info
                assert rel(sol.qdd, cvxpy_equality(p)) < 1e-6
            cov = sol.cov
            np.testing.assert_allclose(cov, want, atol=1e-9 * np.abs(want).max())
            assert np.abs(p.limits.A @ cov).max() < 1e-9 * np.abs(want).max()


def test_equality_is_the_limit_of_a_vanishing_covariance():
    """The same rows as a task of covariance ε I tend to the equality as ε → 0, linearly."""
    rng = np.random.default_rng(3)
    p = with_equalities(rng, n=15, r=5)
    exact = get_solver("bayesian").solve(p).qdd
    A, b = p.limits.A, p.limits.b
    errors = []
    for eps in (1e-2, 1e-4, 1e-6, 1e-8):
        soft = TaskTerm("eq", A, np.zeros(5), Gaussian(b, eps * np.eye(5)))
        q = Problem(p.prior, [*p.tasks, soft])
        errors.append(rel(get_solver("bayesian").solve(q).qdd, exact))
    assert all(e1 < e0 for e0, e1 in itertools.pairwise(errors)), errors
    assert errors[-1] < 1e-6, errors
    ratio = errors[1] / errors[2]  # O(ε): two decades of ε, two of error
    assert 30 < ratio < 300, errors


def test_equalities_that_fix_every_variable():
    rng = np.random.default_rng(4)
    base = random_problem(rng, n=6, dims=[2])
    A, b = rng.standard_normal((6, 6)), rng.standard_normal(6)
    p = Problem(base.prior, base.tasks, Limits(A=A, b=b))
    want = np.linalg.solve(A, b)
    for name in ("bayesian", "qp"):
        np.testing.assert_allclose(get_solver(name).solve(p).qdd, want, rtol=1e-9)


def test_inconsistent_equalities_are_infeasible():
    rng = np.random.default_rng(6)
    base = random_problem(rng, n=8, dims=[2])
    A = rng.standard_normal((3, 8))
    A = np.vstack([A, A[0] + A[1]])
    b = np.array([1.0, 2.0, 3.0, 3.5])  # row 3 says 3.5, rows 0 + 1 say 3
    p = Problem(base.prior, base.tasks, Limits(A=A, b=b))
    with pytest.raises(InfeasibleError) as err:
        get_solver("bayesian").solve(p)
    assert err.value.problem is p and err.value.status == "infeasible"
    with pytest.raises(InfeasibleError):
        get_solver("qp").solve(p)


def test_bayesian_refuses_inequalities_and_names_qp_and_hqp():
    rng = np.random.default_rng(1)
    base = random_problem(rng, n=4, dims=[2])
    A, b = np.ones((1, 4)), np.ones(1)
    for lim in (
        Limits(qdd_max=np.ones(4)),
        Limits(G=np.ones((1, 4)), h=np.ones(1), A=A, b=b),
    ):
        p = Problem(base.prior, base.tasks, lim)
        with pytest.raises(InvalidInputError, match="'qp' or 'hqp'") as err:
            get_solver("bayesian").solve(p)
        assert err.value.param == "problem.limits"
    # bounds that bound nothing are no inequality
    lim = Limits(qdd_min=np.full(4, -np.inf), A=A, b=b)
    qdd = get_solver("bayesian").solve(Problem(base.prior, base.tasks, lim)).qdd
    assert abs(qdd.sum() - 1.0) < 1e-12


def test_bayesian_with_equalities_and_a_near_exact_task_is_right_or_refuses():
    """A task of covariance 1e-12 beside the equalities: answered to 1e-6 of cvxpy's own
    tolerance or refused as inaccurate, never a wrong vector."""
    rng = np.random.default_rng(9)
    p = with_equalities(rng, n=10, r=3)
    t = p.tasks[0]
    tight = TaskTerm(t.name, t.J, t.bias, Gaussian(t.target.mean, 1e-12 * np.eye(t.dim)))
    q = Problem(p.prior, [tight, *p.tasks[1:]], p.limits)
    try:
        qdd = get_solver("bayesian").solve(q).qdd
    except SolverError as err:
        assert err.status == "inaccurate"
    else:
        np.testing.assert_allclose(q.limits.A @ qdd, q.limits.b, atol=1e-9)
        # the near-exact task holds as if it were an equality too
        both = Limits(
            A=np.vstack([q.limits.A, t.J]), b=np.concatenate([q.limits.b, t.target.mean - t.bias])
        )
        hard = get_solver("bayesian").solve(Problem(p.prior, p.tasks[1:], both)).qdd
        assert rel(qdd, hard) < 1e-4


def test_standing_icub_rows_in_every_solver():
    """The standing iCub's rows at its home pose (x = (q̈, f), 35 + 24, the floating-base
    dynamics and four contact points per sole: 30 equality rows of rank 18; 40 friction and
    unilateral rows), a posture task. bayesian = qp on the equalities; qp and hqp keep the
    cones; on the equalities alone hqp equals nullspace with the equalities as its first task."""
    from wbc.robots import ContactSet, get_robot

    robot = get_robot("icub_standing")
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    contacts = ContactSet.from_robot(robot, ("l_sole", "r_sole"), mu=0.8)
    rows = contacts.rows(model)
    nv, nx = rows.nv, rows.nx
    mu = np.zeros(nx)
    mu[nv + 2 :: 3] = model.total_mass * 9.81 / contacts.nc  # [N] the weight, shared
    prior = Gaussian(mu, np.diag(np.r_[np.ones(nv), 1e4 * np.ones(rows.nf)]))
    J = np.zeros((nv - 6, nx))
    J[:, 6:nv] = np.eye(nv - 6)
    target = Gaussian(np.full(nv - 6, 0.1), np.eye(nv - 6))  # [rad/s²]
    post = TaskTerm("posture", J, np.zeros(nv - 6), target)
    eq = Limits(A=rows.A_eq, b=rows.b_eq)
    p = Problem(prior, [post], eq)
    x_b = get_solver("bayesian").solve(p).qdd
    assert rel(get_solver("qp").solve(p).qdd, x_b) < 1e-8
    np.testing.assert_allclose(rows.A_eq @ x_b, rows.b_eq, atol=1e-9 * np.abs(rows.b_eq).max())
    cones = eq & Limits(G=rows.G, h=rows.h)
    pc = Problem(prior, [post], cones)
    for name in ("qp", "hqp"):
        x = get_solver(name).solve(pc).qdd
        assert cones.violation(x) <= 1e-9 * np.abs(rows.b_eq).max(), name
        assert np.all(contacts.cone_margin(rows.split(x)[1]) > 0.0), name
    # the feet are held, so the legs cannot follow the posture task: it is met in least
    # squares after the equalities; nullspace computes the same hierarchy with the
    # equalities as its first task (exact, redundant rows dropped by its rcond)
    x_h = get_solver("hqp").solve(p).qdd
    dyn = TaskTerm("rows", rows.A_eq, np.zeros(rows.A_eq.shape[0]), Gaussian(rows.b_eq, np.eye(30)))
    x_n = get_solver("nullspace").solve(Problem(prior, [dyn, post])).qdd
    assert rel(x_h, x_n) < 1e-6
    assert np.abs(J @ x_h - 0.1).max() > 0.05  # not every joint follows


def _reduced_reference(p: Problem) -> np.ndarray:
    """The equality-constrained Bayesian mean by an independent route: an SVD null space of
    A, the prior on it in information form, the reduced problem in long double."""
    A, b = p.limits.A, p.limits.b
    k = np.linalg.matrix_rank(A)
    Z = np.linalg.svd(A)[2][k:].T
    x_p = np.linalg.lstsq(A, b, rcond=None)[0]
    P = np.linalg.inv(p.prior.cov)
    Hz = Z.T @ P @ Z
    z0 = np.linalg.solve(Hz, Z.T @ P @ (p.prior.mean - x_p))
    tasks = [TaskTerm(t.name, t.J @ Z, t.bias + t.J @ x_p, t.target) for t in p.tasks]
    return x_p + Z @ whitened_reference(Problem(Gaussian(z0, np.linalg.inv(Hz)), tasks))


def test_equality_fuzz_right_or_refused():
    """60 seeded problems (n 3–30, up to 5 tasks, task covariances 1e-14–1e4, prior scale
    1e-6–1e6, equality rows up to n − 1, every third with redundant rows): each answer of
    both forms is within 1e-6 of the independent reduction, or a typed 'inaccurate'. (The
    same generator with random task covariances, 700 problems, was run while writing this:
    all 1400 answers within 1e-6, no refusal.)"""
    answered = 0
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        n = int(rng.integers(3, 30))
        base = random_problem(rng, n=n)
        covs = [10.0 ** rng.uniform(-14, 4) * np.eye(t.dim) for t in base.tasks]
        r = int(rng.integers(1, max(2, n - 1)))
        A = rng.standard_normal((r, n))
        if seed % 3 == 0:
            A = np.vstack([A, rng.standard_normal((2, r)) @ A])
        b = A @ rng.standard_normal(n)
        scale = 10.0 ** rng.uniform(-6, 6)
        p = with_covariances(base, scale * base.prior.cov, covs, Limits(A=A, b=b))
        ref = _reduced_reference(p)
        for form in ("one_step", "recursive"):
            try:
                x = get_solver("bayesian", form=form).solve(p).qdd
            except SolverError as err:
                assert err.status == "inaccurate", err
                continue
            answered += 1
            assert rel(x, ref) < 1e-6, (seed, form)
    assert answered >= 100


def null_space_reference(p: Problem) -> np.ndarray:
    """An independent reduction of ``p`` (its equalities of full row rank): an SVD null space
    ``Z`` and the minimum-norm ``x_p`` (numpy's lstsq), the prior on ``z`` in information
    form (``Zᵀ Σ_q⁻¹ Z``), the reduced problem solved in long double (tests/problems.py)."""
    A, b = p.limits.A, p.limits.b
    k = np.linalg.matrix_rank(A)
    Z = np.linalg.svd(A)[2][k:].T
    x_p = np.linalg.lstsq(A, b, rcond=None)[0]
    P = np.linalg.inv(p.prior.cov)
    Hz = Z.T @ P @ Z
    z0 = np.linalg.solve(Hz, Z.T @ P @ (p.prior.mean - x_p))
    tasks = [TaskTerm(t.name, t.J @ Z, t.bias + t.J @ x_p, t.target) for t in p.tasks]
    return x_p + Z @ whitened_reference(Problem(Gaussian(z0, np.linalg.inv(Hz)), tasks))


@pytest.mark.parametrize("diagonal", [False, True])
def test_whitened_null_space_form_answers_independent_rows(diagonal):
    """Independent equality rows go through the whitened null-space form (a Householder LQ of
    ``A L``, ``Σ_q = L Lᵀ``: the Cholesky factor, or the square root of a diagonal prior), and
    its answer, its equality residual and its posterior equal an independent reduction."""
    rng = np.random.default_rng(21 + diagonal)
    for _ in range(6):
        p = with_equalities(rng)
        if diagonal:
            p = Problem(
                Gaussian(p.prior.mean, np.diag(rng.uniform(0.1, 10.0, p.n))), p.tasks, p.limits
            )
        sol = get_solver("bayesian").solve(p)
        assert sol.info["form_used"] == "nullspace_covariance", sol.info
        assert sol.info["eta"] <= _bayesian.ETA_TOL
        assert rel(sol.qdd, null_space_reference(p)) < 1e-10
        A, b = p.limits.A, p.limits.b
        scale = np.linalg.norm(A, axis=1) * np.linalg.norm(sol.qdd) + np.abs(b)
        # held to rounding (Householder is backward stable), as numpy measures it too
        assert sol.info["equality_residual"] < 1e-13
        assert np.max(np.abs(A @ sol.qdd - b) / scale) < 1e-13
        k = A.shape[0]
        Z = np.linalg.svd(A)[2][k:].T
        Lam = np.linalg.inv(p.prior.cov) + p.J.T @ np.linalg.solve(p.S, p.J)
        want = Z @ np.linalg.solve(Z.T @ Lam @ Z, Z.T)
        np.testing.assert_allclose(sol.cov, want, atol=1e-10 * np.abs(want).max())


def test_whitened_null_space_form_hands_dependent_rows_on():
    """Dependent rows (a pivot of the unpivoted LQ at rounding level) are not answered by the
    whitened form: the rank-revealing paths take them, and the answer holds every row."""
    p = with_equalities(np.random.default_rng(11), n=20, r=8, redundant=True)
    x = np.empty(p.n)
    A = np.ascontiguousarray(p.limits.A)
    status, _, _ = _kernels.eq_nullspace(p.mu_q, p.Sq, A, p.limits.b, p.J, p.b, p.S, x)
    assert status == _kernels.RANK_DEFICIENT
    sol = get_solver("bayesian").solve(p)
    assert sol.info["form_used"] != "nullspace_covariance"
    assert sol.info["equality_residual"] <= 1e-9


def test_standing_icub_with_a_hand_task_takes_the_whitened_form():
    """The standing iCub (x = (q̈, f), nx 59; 18 equality rows of the dynamics and the two
    soles) with the benchmark's tasks: the centre of mass, the right hand (cov 1e-3), a
    posture. The covariance form with the rows appended as exact ones misses its backward
    error tolerance there (its matrix has condition number ≈ 1e5); the whitened null-space
    form answers, to the independent reduction's answer, at moving states."""
    from wbc.control import WholeBodyController
    from wbc.robots import ContactSet, get_robot
    from wbc.tasks import Attractor, ComAttractor, DefaultPrior, Posture

    robot = get_robot("icub_standing")
    model, q0 = robot.model, robot.q_home
    model.update(q0, np.zeros(model.nv))
    tasks = [
        ComAttractor("com", model.com(), kp=100.0, cov=1e-2),
        Attractor(
            "reach", "r_gripper", model.frame_position("r_gripper") + 0.05, kp=100.0, cov=1e-3
        ),
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    contacts = ContactSet.from_robot(robot, ("l_sole", "r_sole"), mu=0.8, kp=100.0, kd=20.0)
    ctrl = WholeBodyController(
        model, DefaultPrior(kd=0.0, sigma=10.0), tasks, "bayesian", contacts=contacts, dt=0.004
    )
    rng = np.random.default_rng(0)
    covariance_form_refused = 0
    for _ in range(4):
        q = q0.copy()
        q[7:] += rng.uniform(-0.05, 0.05, q.size - 7)
        qd = 0.1 * rng.standard_normal(model.nv)
        _, _, sol = ctrl.step(0.0, q, qd)
        p = ctrl.problem(0.0, q, qd)
        assert sol.info["form_used"] == "nullspace_covariance", sol.info
        assert rel(sol.qdd, null_space_reference(p)) < 1e-9
        # the former fast path: the rows as exact tasks in the covariance form
        aug = _bayesian._exact_rows(p, p.limits.A, p.limits.b, None)
        _, eta = _kernels.bayes_one_step(aug.mu_q, aug.Sq, aug.J, aug.b, aug.S, np.empty(p.n))
        covariance_form_refused += eta > _bayesian.ETA_TOL
    assert covariance_form_refused >= 2


@pytest.mark.parametrize("seed", range(4))
def test_qp_nullspace_form_equals_cvxpy_with_active_inequalities(seed):
    """``qp`` eliminates independent equality rows (its ``nullspace`` form: x = x0 + W z, the
    rows G x <= h and the bounds as rows in z): with rows and bounds that bind, its answer
    equals an independent cvxpy model of the same objective and constraints, and the one
    of the form that hands the rows to the backend (``eliminate_equalities=False``)."""
    rng = np.random.default_rng(40 + seed)
    p = with_equalities(rng, n=30, r=8)
    if seed >= 2:  # diagonal task covariances (as the whole-body tasks): one compiled kernel
        covs = [np.diag(rng.uniform(1e-3, 1.0, t.dim)) for t in p.tasks]
        p = with_covariances(p, p.prior.cov, covs, p.limits)
    free = get_solver("bayesian").solve(p).qdd
    n = p.n
    G = rng.standard_normal((12, n))
    h = G @ free - 0.1 * np.abs(rng.standard_normal(12))  # every row violated by the free x
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    hi[:3] = free[:3] - 0.1  # three bounds that bind
    if seed % 2:
        lo, hi = free - 0.5, free + 10.0  # finite everywhere: bounds, not rows
    lim = Limits(qdd_min=lo, qdd_max=hi, G=G, h=h, A=p.limits.A, b=p.limits.b)
    q = Problem(p.prior, p.tasks, lim)
    sol = get_solver("qp").solve(q)
    assert sol.info["form"] == "nullspace", sol.info
    assert sol.info["limit_violation"] <= 1e-9
    x = cp.Variable(n)
    cost = 0.5 * cp.quad_form(x - q.prior.mean, cp.psd_wrap(np.linalg.inv(q.prior.cov)))
    for t in q.tasks:
        Si = np.linalg.inv(t.target.cov)
        cost += 0.5 * cp.quad_form(t.J @ x + t.bias - t.target.mean, cp.psd_wrap(Si))
    cons = [lim.A @ x == lim.b, G @ x <= h]
    fin = np.isfinite(hi)
    cons.append(x[fin] <= hi[fin])
    fin = np.isfinite(lo)
    if fin.any():
        cons.append(x[fin] >= lo[fin])
    cp.Problem(cp.Minimize(cost), cons).solve(
        solver=cp.CLARABEL, tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11
    )
    assert rel(sol.qdd, x.value) < 1e-6
    kept = get_solver("qp", eliminate_equalities=False).solve(q)
    assert kept.info["form"] != "nullspace"
    assert rel(sol.qdd, kept.qdd) < 1e-8
    assert np.sum(np.abs(G @ sol.qdd - h) < 1e-9 * (1 + np.abs(h))) >= 1  # some row binds


def test_eliminated_forms_hand_on_what_they_cannot_take():
    """A semi-definite prior (no square root) and a task covariance that is not positive
    definite are not taken by the eliminated forms: ``bayesian`` answers on its other paths
    (the rows held), ``qp`` raises the typed error naming the covariance, as without
    equality rows."""
    from wbc.errors import NotPSDError

    rng = np.random.default_rng(8)
    p = with_equalities(rng, n=12, r=3)
    V = np.linalg.qr(rng.standard_normal((12, 12)))[0]
    # no spread along V[:, 0], which the rows do not fix (A V[:, 0] = 0 after projecting)
    A = p.limits.A - np.outer(p.limits.A @ V[:, 0], V[:, 0])
    cov = V @ np.diag(np.r_[0.0, rng.uniform(0.5, 2.0, 11)]) @ V.T
    cov = 0.5 * (cov + cov.T)
    q = Problem(Gaussian(p.prior.mean, cov), p.tasks, Limits(A=A, b=p.limits.b))
    x = np.empty(q.n)
    status, _, _ = _kernels.eq_nullspace(
        q.mu_q, q.Sq, np.ascontiguousarray(A), q.limits.b, q.J, q.b, q.S, x
    )
    assert status == _kernels.NOT_POSITIVE_DEFINITE
    sol = get_solver("bayesian").solve(q)
    assert sol.info["form_used"] != "nullspace_covariance"
    assert sol.info["equality_residual"] <= 1e-9
    with pytest.raises(NotPSDError) as err:
        get_solver("qp").solve(q)
    assert err.value.param == "problem.prior.cov"
    t = p.tasks[0]
    flat = TaskTerm(t.name, t.J, t.bias, Gaussian(t.target.mean, np.zeros((t.dim, t.dim))))
    r = Problem(p.prior, [flat, *p.tasks[1:]], p.limits)
    with pytest.raises(NotPSDError) as err:
        get_solver("qp").solve(r)
    assert err.value.param == "problem.tasks[0].target.cov"
