"""The four solvers against each other, against cvxpy, and against their limit cases."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from problems import random_cov, random_problem, whitened_reference, with_covariances

from wbc.errors import SolverError
from wbc.solvers import (
    Gaussian,
    Limits,
    Problem,
    TaskTerm,
    available_backends,
    available_solvers,
    get_solver,
    joint_limits,
    torque_limits,
)
from wbc.solvers._bayesian import bayesian_reference

seeds = st.integers(0, 2**32 - 1)

#: Agreement with the closed form, per backend: (absolute, relative to max|qdd|).
#: Active-set and direct solvers (daqp, quadprog, clarabel on small problems) are exact to
#: rounding; the first-order / interior-point ones stop at their tolerances.
BACKEND_TOL = {
    "daqp": 1e-8,
    "quadprog": 1e-8,
    "proxqp": 1e-6,
    "piqp": 1e-6,
    "clarabel": 1e-6,
    "osqp": 1e-5,
    "scs": 1e-5,
    "highs": 1e-5,
}


def scale(x) -> float:
    return 1.0 + float(np.max(np.abs(x)))


def cvxpy_solve(problem: Problem, limits: Limits | None = None) -> np.ndarray:
    """The objective of math.md §5 written independently as a cvxpy model."""
    n = problem.n
    x = cp.Variable(n)
    Sq_inv = np.linalg.inv(problem.prior.cov)
    cost = 0.5 * cp.quad_form(x - problem.prior.mean, cp.psd_wrap(Sq_inv))
    for t in problem.tasks:
        Si = np.linalg.inv(t.target.cov)
        cost += 0.5 * cp.quad_form(t.J @ x + t.bias - t.target.mean, cp.psd_wrap(Si))
    cons = []
    if limits is not None:
        if limits.qdd_min is not None:
            cons.append(x >= limits.qdd_min)
        if limits.qdd_max is not None:
            cons.append(x <= limits.qdd_max)
        if limits.G is not None:
            cons.append(limits.G @ x <= limits.h)
    cp.Problem(cp.Minimize(cost), cons).solve(
        solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10
    )
    return np.asarray(x.value)


# --- bayesian: its forms against each other and against independent formulations ----------


@given(seeds)
def test_bayesian_forms_agree_with_information_form(seed):
    p = random_problem(np.random.default_rng(seed))
    ref = bayesian_reference(p)  # Λ⁻¹ (Σ_q⁻¹ μ_q + Σ J_iᵀ Σ_i⁻¹ b_i), plain numpy
    one = get_solver("bayesian").solve(p)
    rec = get_solver("bayesian", form="recursive").solve(p)
    np.testing.assert_allclose(one.qdd, ref, atol=1e-9 * scale(ref))
    np.testing.assert_allclose(rec.qdd, ref, atol=1e-9 * scale(ref))
    # posterior covariance = (Σ_q⁻¹ + Jᵀ S⁻¹ J)⁻¹
    post = np.linalg.inv(np.linalg.inv(p.prior.cov) + p.J.T @ np.linalg.solve(p.S, p.J))
    np.testing.assert_allclose(one.cov, post, atol=1e-9 * scale(post))
    np.testing.assert_allclose(rec.cov, post, atol=1e-9 * scale(post))


@given(seeds)
def test_bayesian_equals_qp_on_every_backend_and_cvxpy(seed):
    p = random_problem(np.random.default_rng(seed))
    mean = get_solver("bayesian").solve(p).qdd
    np.testing.assert_allclose(cvxpy_solve(p), mean, atol=1e-5 * scale(mean))
    for backend in available_backends():
        qdd = get_solver("qp", backend=backend).solve(p).qdd
        tol = BACKEND_TOL.get(backend, 1e-5)
        np.testing.assert_allclose(qdd, mean, atol=tol * scale(mean), err_msg=backend)


@given(seeds)
def test_bayesian_does_not_depend_on_task_order(seed):
    rng = np.random.default_rng(seed)
    p = random_problem(rng)
    perm = rng.permutation(len(p.tasks))
    q = Problem(p.prior, [p.tasks[i] for i in perm])
    for form in ("one_step", "recursive"):
        a = get_solver("bayesian", form=form).solve(p)
        b = get_solver("bayesian", form=form).solve(q)
        np.testing.assert_allclose(a.qdd, b.qdd, atol=1e-9 * scale(a.qdd))
        np.testing.assert_allclose(a.cov, b.cov, atol=1e-9 * scale(a.cov))


def test_single_task_matches_paper_equations():
    """Eq. 7–9 written out: J# = Σ_q Jᵀ(Σ + J Σ_q Jᵀ)⁻¹, μ' = J# b + (I − J# J) μ_q,
    Σ' = (I − J# J) Σ_q + J# Σ J#ᵀ (tasks sampled)."""
    rng = np.random.default_rng(3)
    p = random_problem(rng, n=7, dims=[3])
    Sq, mu, (t,) = p.prior.cov, p.prior.mean, p.tasks
    J, S, b = t.J, t.target.cov, t.target.mean - t.bias
    Jsharp = Sq @ J.T @ np.linalg.inv(S + J @ Sq @ J.T)
    mean = Jsharp @ b + (np.eye(7) - Jsharp @ J) @ mu
    sampled = (np.eye(7) - Jsharp @ J) @ Sq + Jsharp @ S @ Jsharp.T
    for form in ("one_step", "recursive"):
        sol = get_solver("bayesian", form=form, covariance="sampled").solve(p)
        np.testing.assert_allclose(sol.qdd, mean, atol=1e-12)
        np.testing.assert_allclose(sol.cov, sampled, atol=1e-12)


@given(seeds)
def test_sampled_covariance_forms_agree_with_closed_form(seed):
    """Σ_post + Σ_post (Σ J_iᵀ Σ_i⁻¹ J_i) Σ_post (math.md §4), one-step and recursive."""
    p = random_problem(np.random.default_rng(seed))
    info = p.J.T @ np.linalg.solve(p.S, p.J)
    post = np.linalg.inv(np.linalg.inv(p.prior.cov) + info)
    want = post + post @ info @ post
    for form in ("one_step", "recursive"):
        got = get_solver("bayesian", form=form, covariance="sampled").solve(p).cov
        np.testing.assert_allclose(got, want, atol=1e-8 * scale(want), err_msg=form)


def test_sampled_covariance_matches_monte_carlo():
    """Sampling every task's target and the commanded mean spreads as the 'sampled' cov."""
    rng = np.random.default_rng(11)
    p = random_problem(rng, n=5, dims=[2, 2])
    sol = get_solver("bayesian", covariance="sampled").solve(p)
    post = get_solver("bayesian").solve(p).cov
    solver = get_solver("bayesian", covariance=None)
    draws = []
    for _ in range(4000):
        tasks = [
            TaskTerm(
                t.name,
                t.J,
                t.bias,
                Gaussian(rng.multivariate_normal(t.target.mean, t.target.cov), t.target.cov),
            )
            for t in p.tasks
        ]
        draws.append(solver.solve(Problem(p.prior, tasks)).qdd)
    mc = np.cov(np.array(draws).T) + post
    # 4000 samples: relative error of a covariance entry ~ sqrt(2/4000) ≈ 2 %
    np.testing.assert_allclose(mc, sol.cov, atol=0.08 * np.max(np.abs(sol.cov)))


def test_condition_numbers_and_cut_off():
    rng = np.random.default_rng(5)
    p = random_problem(rng, n=8, dims=[3, 2])
    # numpy recursion for the reference condition numbers
    Sig = p.prior.cov.copy()
    conds = []
    for t in p.tasks:
        A = t.target.cov + t.J @ Sig @ t.J.T
        conds.append(np.linalg.cond(A))
        K = Sig @ t.J.T @ np.linalg.inv(A)
        Sig = Sig - K @ t.J @ Sig
    info = get_solver("bayesian", form="recursive").solve(p).info
    np.testing.assert_allclose(list(info["condition_numbers"].values()), conds, rtol=1e-8)
    # Hold the first task tightly; a third task that asks for one of its rows again (with
    # another target) and for one free direction is ill-conditioned given the first.
    t1 = p.tasks[0]
    tight = TaskTerm(t1.name, t1.J, t1.bias, Gaussian(t1.target.mean, 1e-8 * np.eye(3)))
    J3 = np.vstack([t1.J[0], rng.standard_normal(8)])
    conflict = TaskTerm(
        "conflict", J3, np.zeros(2), Gaussian(np.array([50.0, -50.0]), 1e-10 * np.eye(2))
    )
    p = Problem(p.prior, [tight, p.tasks[1]])
    q = Problem(p.prior, [*p.tasks, conflict])
    cut = get_solver("bayesian", max_condition=1e6).solve(q)
    assert cut.info["tasks_used"] == [t1.name, "task1"]
    assert cut.info["tasks_skipped"] == ["conflict"]
    assert cut.info["condition_numbers"]["conflict"] > 1e6
    np.testing.assert_allclose(cut.qdd, get_solver("bayesian").solve(p).qdd, atol=1e-8)
    full = whitened_reference(q)  # long double: the near-exact conflict is ill-conditioned
    assert np.linalg.norm(full - cut.qdd) > 1.0  # the conflict would have changed it
    try:  # the solver answers it to 1e-6 or refuses it as inaccurate, never a wrong vector
        got = get_solver("bayesian").solve(q).qdd
    except SolverError as err:
        assert err.status == "inaccurate"
    else:
        np.testing.assert_allclose(got, full, atol=1e-6 * np.linalg.norm(full))


# --- the limit cases: strict hierarchy, damped least squares -------------------------------


@pytest.mark.parametrize("weighting", ["identity", "dynamic"])
def test_bayesian_tends_to_nullspace_as_eps_vanishes(weighting):
    """Σ_1 = ε² I, Σ_2 = ε I: the Bayesian mean → the strict hierarchy as ε → 0 (math.md §6)."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        n = int(rng.integers(6, 15))
        m1, m2 = int(rng.integers(1, 4)), int(rng.integers(1, 4))
        base = random_problem(rng, n=n, dims=[m1, m2])
        Sq = np.eye(n) if weighting == "identity" else np.linalg.inv(random_cov(rng, n, 1.0))
        strict = (
            get_solver("nullspace").solve(with_covariances(base, Sq, [np.eye(m1), np.eye(m2)])).qdd
        )
        errors = []
        for eps in (1e-2, 1e-4, 1e-6):
            p = with_covariances(base, Sq, [eps**2 * np.eye(m1), eps * np.eye(m2)])
            errors.append(np.linalg.norm(get_solver("bayesian").solve(p).qdd - strict))
        assert errors[2] < 1e-4 * scale(strict), errors
        assert errors[2] < errors[1] < errors[0], errors


def test_nullspace_is_strict_when_tasks_conflict():
    """Two tasks on the same rows with different targets: the first one wins exactly."""
    rng = np.random.default_rng(8)
    n = 6
    J = rng.standard_normal((2, n))
    prior = Gaussian(rng.standard_normal(n), np.eye(n))
    t1 = TaskTerm("high", J, np.zeros(2), Gaussian(np.array([1.0, 2.0]), np.eye(2)))
    t2 = TaskTerm("low", J, np.zeros(2), Gaussian(np.array([-3.0, 0.0]), np.eye(2)))
    qdd = get_solver("nullspace").solve(Problem(prior, [t1, t2])).qdd
    np.testing.assert_allclose(J @ qdd, [1.0, 2.0], atol=1e-10)
    qdd = get_solver("nullspace").solve(Problem(prior, [t2, t1])).qdd
    np.testing.assert_allclose(J @ qdd, [-3.0, 0.0], atol=1e-10)
    # the Bayesian combination with equal covariances meets neither: it compromises
    xdd = J @ get_solver("bayesian").solve(Problem(prior, [t1, t2])).qdd
    assert np.linalg.norm(xdd - [1.0, 2.0]) > 0.5
    assert np.linalg.norm(xdd - [-3.0, 0.0]) > 0.5


@given(seeds, st.floats(1e-4, 10.0))
def test_damped_equals_bayesian_with_isotropic_covariances(seed, lam):
    p = random_problem(np.random.default_rng(seed))
    iso = with_covariances(p, np.eye(p.n), [lam * np.eye(t.dim) for t in p.tasks])
    want = get_solver("bayesian", form="recursive").solve(iso).qdd
    got = get_solver("damped", lam=lam).solve(p).qdd  # ignores p's covariances
    np.testing.assert_allclose(got, want, atol=1e-8 * scale(want))


# --- qp with limits ---------------------------------------------------------------------------


def random_limits(rng, p: Problem) -> Limits:
    """Bounds and general rows that cut off the unconstrained optimum; 0 stays feasible."""
    free = bayesian_reference(p)
    width = np.abs(free) * rng.uniform(0.2, 0.9, p.n) + 0.05
    G = rng.standard_normal((3, p.n))
    G *= np.sign(G @ free)[:, None]  # orient each row so that G free > 0 ...
    return Limits(qdd_min=-width, qdd_max=width, G=G, h=0.5 * (G @ free))  # ... and cut it


@given(seeds)
def test_qp_respects_limits_and_equals_cvxpy(seed):
    rng = np.random.default_rng(seed)
    base = random_problem(rng)
    limits = random_limits(rng, base)
    p = Problem(base.prior, base.tasks, limits)
    want = cvxpy_solve(p, limits)
    for backend in available_backends():
        sol = get_solver("qp", backend=backend).solve(p)
        tol = max(BACKEND_TOL.get(backend, 1e-5), 1e-5)  # cvxpy/clarabel is the reference
        assert limits.violation(sol.qdd) <= 1e-6 * scale(limits.h), backend
        np.testing.assert_allclose(sol.qdd, want, atol=tol * scale(want), err_msg=backend)


def test_qp_infinite_bounds_are_no_bounds():
    rng = np.random.default_rng(2)
    base = random_problem(rng, n=6, dims=[2])
    free = bayesian_reference(base)
    lo = np.full(6, -np.inf)
    lo[0] = free[0] + 1.0  # one active bound, the rest absent
    p = Problem(base.prior, base.tasks, Limits(qdd_min=lo))
    for backend in available_backends():
        qdd = get_solver("qp", backend=backend).solve(p).qdd
        assert qdd[0] >= lo[0] - 1e-6, backend
        np.testing.assert_allclose(qdd[0], lo[0], atol=1e-5, err_msg=backend)


def test_joint_and_torque_limit_builders():
    rng = np.random.default_rng(4)
    n, dt = 5, 0.01
    q, qd = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    q_max, qd_max = np.full(n, 1.2), np.full(n, 1.5)
    lim = joint_limits(q, qd, dt, q_min=-q_max, q_max=q_max, qd_max=qd_max, qdd_max=50.0)
    for qdd in (lim.qdd_min, lim.qdd_max):  # the extreme commands stay within every limit
        assert np.all(np.abs(qd + qdd * dt) <= qd_max + 1e-9)
        assert np.all(np.abs(q + qd * dt + 0.5 * qdd * dt**2) <= q_max + 1e-9)
        assert np.all(np.abs(qdd) <= 50.0 + 1e-9)
    M, h = random_cov(rng, n, 1.0), rng.standard_normal(n)
    tl = torque_limits(M, h, -np.ones(n), np.ones(n))
    base = random_problem(rng, n=n, dims=[3])
    (t,) = base.tasks  # ask for far more acceleration than the torques allow
    greedy = TaskTerm(t.name, t.J, t.bias, Gaussian(100.0 * t.target.mean, t.target.cov))
    p = Problem(base.prior, [greedy], tl & lim)
    qdd = get_solver("qp").solve(p).qdd
    tau = M @ qdd + h
    assert np.all(np.abs(tau) <= 1.0 + 1e-6)
    assert np.max(np.abs(tau)) > 0.99  # the torque limit is active


# --- failures are typed errors, never garbage --------------------------------------------------


def test_qp_infeasible_raises_with_problem_and_status():
    from wbc.errors import InfeasibleError

    rng = np.random.default_rng(1)
    base = random_problem(rng, n=4, dims=[2])
    G = np.vstack([np.eye(4)[0], -np.eye(4)[0]])
    p = Problem(base.prior, base.tasks, Limits(G=G, h=np.array([-1.0, -1.0])))  # x0<=-1, x0>=1
    for backend in available_backends():
        with pytest.raises(InfeasibleError) as err:
            get_solver("qp", backend=backend).solve(p)
        assert err.value.problem is p
        assert err.value.backend == backend
        assert err.value.status == "infeasible"


def test_unlimited_solvers_refuse_limits():
    from wbc.errors import InvalidInputError

    rng = np.random.default_rng(1)
    base = random_problem(rng, n=4, dims=[2])
    p = Problem(base.prior, base.tasks, Limits(qdd_max=np.ones(4)))
    for name in ("bayesian", "damped", "nullspace"):
        with pytest.raises(InvalidInputError, match="limits"):
            get_solver(name).solve(p)


def test_qp_needs_definite_covariances():
    from wbc.errors import NotPSDError

    rng = np.random.default_rng(1)
    base = random_problem(rng, n=4, dims=[2])
    p = with_covariances(base, np.eye(4), [np.diag([1.0, 0.0])])
    with pytest.raises(NotPSDError) as err:
        get_solver("qp").solve(p)
    assert err.value.param == "problem.tasks[0].target.cov"
    # the closed form handles a semi-definite task covariance (an exact task)
    qdd = get_solver("bayesian").solve(p).qdd
    t = p.tasks[0]
    assert abs((t.J @ qdd + t.bias - t.target.mean)[1]) < 1e-9


def test_bayesian_singular_raises():
    from wbc.errors import SolverError

    n = 3
    J = np.vstack([np.eye(n)[0], np.eye(n)[0]])  # two identical exact rows
    prior = Gaussian(np.zeros(n), np.eye(n))
    p = Problem(prior, [TaskTerm("t", J, np.zeros(2), Gaussian(np.ones(2), np.zeros((2, 2))))])
    for form in ("one_step", "recursive"):
        with pytest.raises(SolverError, match="positive definite"):
            get_solver("bayesian", form=form).solve(p)


def test_available_solvers():
    assert {"bayesian", "qp", "nullspace", "damped"} <= set(available_solvers())
    assert {"daqp", "proxqp", "osqp", "piqp", "clarabel", "quadprog"} <= set(available_backends())


# --- issue 10: near-exact tasks, the cases that used to return wrong vectors as "optimal" -----


def _answer_or_refusal(solver, p, ref, tol=1e-6):
    """The solver's answer is within ``tol`` of the long-double reference, or it refuses with
    a typed 'inaccurate'; returns whether it answered."""
    try:
        qdd = solver.solve(p).qdd
    except SolverError as err:
        assert err.status == "inaccurate", err
        return False
    assert np.linalg.norm(qdd - ref) <= tol * np.linalg.norm(ref), solver
    return True


def test_more_near_exact_task_rows_than_joints():
    """Three 6-D tasks with S = 1e-14 I on n = 10: the covariance form was 13 % off (one-step)
    and 6.5 % (recursive); now both answer to 1e-6 through the stacked square-root form."""
    rng = np.random.default_rng(1)
    base = random_problem(rng, n=10, dims=[6, 6, 6])
    p = with_covariances(base, base.prior.cov, [1e-14 * np.eye(6)] * 3)
    ref = whitened_reference(p)
    for form in ("one_step", "recursive"):
        sol = get_solver("bayesian", form=form).solve(p)
        np.testing.assert_allclose(sol.qdd, ref, atol=1e-9 * np.linalg.norm(ref))
    assert get_solver("bayesian").solve(p).info["form_used"] == "stacked"
    # the posterior covariance of the square-root form: (Σ_q⁻¹ + Jᵀ S⁻¹ J)⁻¹, which here is
    # ≈ (Jᵀ S⁻¹ J)⁻¹ (the tasks fix every joint); compare with the information form in numpy
    info = np.linalg.inv(p.prior.cov) + p.J.T @ np.linalg.solve(p.S, p.J)
    np.testing.assert_allclose(get_solver("bayesian").solve(p).cov, np.linalg.inv(info), rtol=1e-6)
    for backend in ("daqp", "osqp", "clarabel"):
        _answer_or_refusal(get_solver("qp", backend=backend), p, ref)


@pytest.mark.parametrize("cov", [1e-8, 1e-12])
def test_qp_with_a_near_exact_task_is_right_or_refuses(cov):
    """n = 8, one 2-D task with S = cov I: the information form P = Σ_q⁻¹ + Jᵀ S⁻¹ J made daqp
    95 % and osqp 98 % wrong at 1e-12 (osqp 5 % at 1e-8), all 'optimal'."""
    rng = np.random.default_rng(1)
    random_problem(rng, n=10, dims=[6, 6, 6])  # the draw order
    base = random_problem(rng, n=8, dims=[2])
    p = with_covariances(base, base.prior.cov, [cov * np.eye(2)])
    ref = whitened_reference(p)
    np.testing.assert_allclose(get_solver("bayesian").solve(p).qdd, ref, rtol=1e-9)
    answered = [
        _answer_or_refusal(get_solver("qp", backend=b), p, ref) for b in available_backends()
    ]
    assert answered[available_backends().index("daqp")]  # the default backend answers it


def test_backward_error_refuses_a_row_that_overflows():
    """A task row whose residual is NaN (inf − inf: an overflowing product) is not met: the
    backward error of the covariance form's check is inf, never 0 (before: the NaN compared
    false and the row counted as met)."""
    from wbc.solvers import _kernels

    J = np.array([[1e308, 1e308], [1.0, 0.0]])
    x = np.array([10.0, -10.0])  # J x overflows to inf − inf in the first row
    b, S, lam = np.zeros(2), np.eye(2), np.zeros(2)
    assert _kernels._task_rows_eta(J, b, S, x, lam) == np.inf
    x_ok = np.array([0.0, 0.0])
    assert _kernels._task_rows_eta(J, b, S, x_ok, lam) == 0.0
