"""The unchecked per-tick paths against the validated ones they stand in for.

``TaskTerm.trusted``, ``Problem.trusted``, ``RobotModel.update(check=False)`` (and the lazy
centre of mass), ``ProMPController._acceleration_trusted`` and the controller's use of them
must give the same arrays as the public, validating paths; the validated paths must still
raise the same typed errors.
"""

from __future__ import annotations

import numpy as np
import pytest
from problems import random_cov, random_problem

from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, NonFiniteError, ShapeError
from wbc.promp import GaussianBasis, ProMP, ProMPController
from wbc.robots import get_robot
from wbc.robots._pin import pin
from wbc.solvers import Gaussian, Limits, Problem, TaskTerm, get_solver
from wbc.solvers._bayesian import bayesian_reference
from wbc.tasks import (
    Attractor,
    ComAttractor,
    DefaultPrior,
    FrameProMPTask,
    FrameTask,
    JointPrior,
    Posture,
)

ARRAYS = ("J", "b", "S", "offsets", "mu_q", "Sq")


@pytest.fixture(scope="module")
def panda():
    return get_robot("panda")


def assert_same_problem(a: Problem, b: Problem) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(x, y, err_msg=name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.flags.c_contiguous, name
    assert a.task_names == b.task_names
    assert a.limits is b.limits or (a.limits is None) == (b.limits is None)


# ----------------------------------------------------------------------------- solvers


@pytest.mark.parametrize("seed", range(6))
def test_trusted_problem_equals_validated(seed):
    rng = np.random.default_rng(seed)
    dims = [[], [3], [3, 7], [6, 6, 3, 3], [1], [2, 1, 4]][seed]
    p = random_problem(rng, n=7 + seed, dims=dims)
    terms = [TaskTerm.trusted(t.name, t.J, t.bias, t.target) for t in p.tasks]
    for t, u in zip(p.tasks, terms):
        assert (t.name, t.J, t.bias, t.target) == (u.name, u.J, u.bias, u.target)
        assert u.dim == t.dim
    fast = Problem.trusted(p.prior, terms)
    assert_same_problem(fast, Problem(p.prior, terms))
    assert_same_problem(fast, p)
    for name in ("b", "S", "J"):  # fresh arrays, not views of the terms
        for t in terms:
            assert not np.shares_memory(getattr(fast, name), t.J)
            assert not np.shares_memory(getattr(fast, name), t.target.cov)
    np.testing.assert_array_equal(
        get_solver("bayesian").solve(fast).qdd, get_solver("bayesian").solve(p).qdd
    )


def test_trusted_problem_makes_float64_c_contiguous_arrays():
    """Whatever layout or dtype trusted producers hand over, the kernels get float64
    C-contiguous arrays (their compiled entry points require it)."""
    rng = np.random.default_rng(1)
    n = 5
    J1 = np.asfortranarray(rng.standard_normal((3, n)))
    J2 = rng.standard_normal((n, 2 * n))[:, ::2]  # non-contiguous view
    mean_q = rng.standard_normal(2 * n)[::2]
    prior = Gaussian.trusted(mean_q, np.asfortranarray(random_cov(rng, n)))
    t1 = TaskTerm.trusted(
        "a", J1, rng.standard_normal(3).astype(np.float32), Gaussian.trusted(np.ones(3), np.eye(3))
    )
    t2 = TaskTerm.trusted(
        "b", J2, np.zeros(n), Gaussian.trusted(np.zeros(n), np.asfortranarray(random_cov(rng, n)))
    )
    t1b = TaskTerm.trusted("a2", J1, np.zeros(3), Gaussian.trusted(np.ones(3), np.eye(3)))
    for terms in ([t1], [t2], [t1, t2], [t1, t1b]):  # [t1, t1b]: every J Fortran-ordered
        fast = Problem.trusted(prior, terms)
        for name in ARRAYS:
            a = getattr(fast, name)
            assert a.flags.c_contiguous, name
            assert a.dtype == (np.int64 if name == "offsets" else np.float64), name
        assert_same_problem(fast, Problem(prior, terms))
        # the kernels read the arrays right: against the information form in plain numpy
        want = bayesian_reference(fast)
        np.testing.assert_allclose(get_solver("bayesian").solve(fast).qdd, want, atol=1e-9)


def test_trusted_problem_keeps_limits_and_drops_empty_ones():
    p = random_problem(np.random.default_rng(2), n=4, dims=[2])
    lim = Limits(qdd_min=-np.ones(4), qdd_max=np.ones(4))
    assert Problem.trusted(p.prior, p.tasks, lim).limits is lim
    assert Problem.trusted(p.prior, p.tasks, Limits()).limits is None
    assert_same_problem(Problem.trusted(p.prior, p.tasks, lim), Problem(p.prior, p.tasks, lim))


# ----------------------------------------------------------------------------- robots


def _model_state(model):
    out = {
        "q": model.q,
        "qd": model.qd,
        "M": model.mass_matrix(),
        "h": model.nonlinear_effects(),
        "com": model.com(),
        "com_jacobian": model.com_jacobian(),
        "com_bias": model.com_bias(),
    }
    for frame in ("panda_hand_tcp", "panda_link4"):
        out[f"{frame}.x"] = model.frame_position(frame)
        out[f"{frame}.J"] = model.frame_jacobian(frame)
        out[f"{frame}.v"] = model.frame_velocity(frame)
        out[f"{frame}.a"] = model.frame_bias(frame)
    return out


def test_update_unchecked_equals_checked(panda):
    model = panda.model
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = model.random_configuration(rng)
        qd = rng.standard_normal(model.nv)
        model.update(q, qd)
        ref = _model_state(model)
        model.update(model.neutral(), np.zeros(model.nv))
        model.update(q, qd, check=False)
        got = _model_state(model)
        for key in ref:
            np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
        # lists and other dtypes take the converting path: the same results
        model.update(list(q), qd.astype(np.float32).astype(np.float64).tolist())
        model.update(q, qd)
        for key, val in _model_state(model).items():
            np.testing.assert_array_equal(val, ref[key], err_msg=key)


def test_update_copies_the_state(panda):
    model = panda.model
    q, qd = np.array(panda.q_home), np.full(model.nv, 0.1)
    for check in (True, False):
        qq, vv = q.copy(), qd.copy()
        model.update(qq, vv, check=check)
        qq += 1.0
        vv += 1.0
        np.testing.assert_array_equal(model.q, q)
        np.testing.assert_array_equal(model.qd, qd)


def test_mass_matrix_is_exactly_symmetric_and_matches_pinocchio(panda):
    model = panda.model
    rng = np.random.default_rng(4)
    data = model.pin_model.createData()
    for _ in range(3):
        q = model.random_configuration(rng)
        model.update(q, rng.standard_normal(model.nv))
        M = model.mass_matrix()
        np.testing.assert_array_equal(M, M.T)
        ref = pin.crba(model.pin_model, data, q).copy()
        ref = np.triu(ref) + np.triu(ref, 1).T  # the upper triangle is always filled
        np.testing.assert_allclose(M, ref, rtol=0, atol=1e-14)
    # The path for a Pinocchio whose crba fills only the upper triangle.
    model._crba_full = False
    try:
        data.M[:] = 0.0
        upper = np.triu(pin.crba(model.pin_model, data, q))
        model.update(q, np.zeros(model.nv))
        np.testing.assert_array_equal(model.mass_matrix(), upper + np.triu(upper, 1).T)
    finally:
        model._crba_full = True


def test_centre_of_mass_is_that_of_the_last_update(panda):
    """The centre of mass is computed on first query: it must follow every update."""
    model = panda.model
    data = model.pin_model.createData()
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = model.random_configuration(rng)
        qd = rng.standard_normal(model.nv)
        model.update(q, qd)
        c = model.com()  # computed now
        pin.centerOfMass(model.pin_model, data, q, qd, np.zeros(model.nv))
        np.testing.assert_allclose(c, data.com[0], atol=1e-14)
        np.testing.assert_allclose(model.com_bias(), data.acom[0], atol=1e-12)
        Jc = pin.jacobianCenterOfMass(model.pin_model, data, q)
        np.testing.assert_allclose(model.com_jacobian(), Jc, atol=1e-14)


def test_checked_update_still_raises(panda):
    model = panda.model
    n = model.nv
    q = np.array(panda.q_home)
    with pytest.raises(ShapeError) as err:
        model.update(q[:-1], np.zeros(n))
    assert err.value.param == "q"
    with pytest.raises(NonFiniteError) as err:
        bad = np.zeros(n)
        bad[2] = np.nan
        model.update(q, bad)
    assert err.value.param == "qd"
    with pytest.raises(NonFiniteError):
        model.update(q, np.full(n, np.inf))
    mixed = np.zeros(n)
    mixed[:2] = np.inf, -np.inf
    with pytest.raises(NonFiniteError):  # and no floating-point warning (errors here)
        model.update(mixed, np.zeros(n))
    # Finite entries whose sum overflows are valid (the quick test falls back).
    model.update(q, np.full(n, 1e308))
    np.testing.assert_array_equal(model.qd, np.full(n, 1e308))
    model.update(q, np.zeros(n))


# ----------------------------------------------------------------------------- ProMP


def _promp(d: int, seed: int = 0) -> ProMP:
    rng = np.random.default_rng(seed)
    n = 8
    mean_w = np.concatenate([np.sin(np.linspace(0, 3, n) + a) for a in range(d)])
    A = rng.standard_normal((d * n, d * n)) * 0.3
    return ProMP(mean_w, A @ A.T / n + 0.01 * np.eye(d * n), 1.0, GaussianBasis.uniform(n), d)


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"robust": True},
        {"robust": True, "alpha": -3.0},
        {"precompute": False},
        {"robust": True, "precompute": False},
    ],
)
def test_lean_acceleration_equals_public_and_batch(options):
    pm = _promp(2)
    dt = 0.01
    ctrl = ProMPController(pm, dt, **options)
    rng = np.random.default_rng(6)
    times = [0.0, 0.37, 0.5, 0.505, 0.99, 1.0, 2.5]  # grid, off-grid, the end, after it
    for t in times:
        y0 = pm.mean(min(t, 1.0))
        for y in (y0, y0 + 0.05 * rng.standard_normal(4), y0 + 3.0 * rng.standard_normal(4)):
            lean = ctrl._acceleration_trusted(float(t), y)
            public = ctrl.acceleration(t, y)
            np.testing.assert_array_equal(lean.mean, public.mean)
            np.testing.assert_array_equal(lean.cov, public.cov)
            # The batch path (einsum, scipy's expit) computes it the long way round.
            batch = ctrl.mean_acceleration(t, y[None])[0]
            np.testing.assert_allclose(lean.mean, batch, rtol=1e-12, atol=1e-12)
            K, k, cov_u = ctrl.gains(t)
            np.testing.assert_allclose(lean.cov, ctrl.priority_cov(t), rtol=1e-15, atol=0)
            np.testing.assert_allclose(ctrl.command_cov(t), cov_u / dt, rtol=1e-15, atol=0)
            if not ctrl.robust:
                np.testing.assert_allclose(lean.mean, K @ y + k, rtol=1e-12, atol=1e-12)
    # Fresh arrays: changing one result does not change the next.
    g = ctrl.acceleration(0.5, pm.mean(0.5))
    g.cov[:] = 0.0
    g.mean[:] = 0.0
    assert np.all(np.diag(ctrl.acceleration(0.5, pm.mean(0.5)).cov) > 0)


def test_public_acceleration_still_validates():
    ctrl = ProMPController(_promp(1), 0.01)
    with pytest.raises(NonFiniteError) as err:
        ctrl.acceleration(0.1, [0.0, np.inf])
    assert err.value.param == "y"
    with pytest.raises(NonFiniteError) as err:
        ctrl.acceleration(0.1, np.array([np.inf, -np.inf]))
    assert err.value.param == "y"
    with pytest.raises(NonFiniteError) as err:
        ctrl.acceleration(float("nan"), [0.0, 0.0])
    assert err.value.param == "t"
    with pytest.raises(ShapeError):
        ctrl.acceleration(np.array([0.1, 0.2]), [0.0, 0.0])
    # Other numeric types for t and y go through the converting path.
    a = ctrl.acceleration(np.float64(0.3), [0.1, 0.0])
    b = ctrl.acceleration(0.3, np.array([0.1, 0.0]))
    np.testing.assert_array_equal(a.mean, b.mean)
    c = ctrl.acceleration(1, np.array([0.1, 0.0], dtype=np.float32))
    np.testing.assert_allclose(c.mean, ctrl.acceleration(1.0, np.array([0.1, 0.0])).mean)


def test_tasks_use_the_lean_path_unless_acceleration_is_overridden(panda):
    model = panda.model
    pm = _promp(3)
    plain = ProMPController(pm, 0.01)

    class Logged(ProMPController):
        calls = 0

        def acceleration(self, t, y):
            Logged.calls += 1
            return super().acceleration(t, y)

    logged = Logged(pm, 0.01)
    model.update(panda.q_home, np.full(model.nv, 0.2))
    a = FrameProMPTask("a", panda.ee_frame, plain).compute_term(model, 0.3)
    b = FrameProMPTask("b", panda.ee_frame, logged).compute_term(model, 0.3)
    assert Logged.calls == 1
    np.testing.assert_array_equal(a.target.mean, b.target.mean)
    y = np.concatenate((model.frame_position(panda.ee_frame), model.frame_velocity(panda.ee_frame)))
    np.testing.assert_allclose(a.target.mean, plain.acceleration(0.3, y).mean, atol=1e-12)
    # A replaced controller is picked up.
    task = FrameProMPTask("c", panda.ee_frame, plain)
    task.compute_term(model, 0.3)
    task._law.controller = logged
    task.compute_term(model, 0.3)
    assert Logged.calls == 2


# ----------------------------------------------------------------------------- control


def _controllers(panda):
    model = panda.model
    model.update(panda.q_home, np.zeros(model.nv))
    x0 = model.frame_position(panda.ee_frame)
    jp = ProMPController(_promp(7, seed=1), 0.01)
    ee = ProMPController(_promp(3, seed=2), 0.01, robust=True)
    return [
        (DefaultPrior(kd=2.0), [Attractor("reach", panda.ee_frame, x0 + 0.1, kp=50.0)]),
        (
            DefaultPrior(kd=2.0, weighting="inertia"),
            [
                Attractor("reach", panda.ee_frame, x0[[2, 0]] + 0.1, kp=50.0, axes=(2, 0)),
                Posture("posture", panda.q_home[[1, 3]], kp=10.0, joints=[1, 3]),
                ComAttractor("com", [0.0, 0.0], kp=5.0, axes=(0, 1)),
            ],
        ),
        (JointPrior(jp), [FrameProMPTask("ee", panda.ee_frame, ee)]),
    ]


def test_controller_problem_equals_validated_problem(panda):
    model = panda.model
    rng = np.random.default_rng(7)
    for prior, tasks in _controllers(panda):
        ctrl = Controller(model, prior, tasks, dt=0.01)
        assert ctrl._trusted_terms  # library prior and tasks: Problem.trusted
        for t in (0.0, 0.25, 0.333):
            q = model.random_configuration(rng)
            qd = rng.standard_normal(model.nv)
            p = ctrl.problem(t, q, qd)
            ref = Problem(
                prior.compute_prior(model, t), [task.compute_term(model, t) for task in tasks]
            )
            assert_same_problem(p, ref)
            qdd, tau, _ = ctrl.step(t, q, qd)
            qdd2, tau2, _ = ctrl.step(t, q, qd, check=False)
            np.testing.assert_array_equal(qdd, qdd2)
            np.testing.assert_array_equal(tau, tau2)
            np.testing.assert_array_equal(qdd, get_solver("bayesian").solve(ref).qdd)
            np.testing.assert_allclose(tau, model.inverse_dynamics(qdd), atol=1e-9)


class _WideJacobian(FrameTask):
    """A user geometry with one column too many (not a library geometry: checked)."""

    def compute_jacobian(self, model):
        return np.hstack([super().compute_jacobian(model), np.zeros((self.dim, 1))])

    def compute_target(self, t, x, xd):
        return Gaussian(np.zeros(self.dim), np.eye(self.dim))


class _BadCovariance(FrameTask):
    def compute_target(self, t, x, xd):
        return Gaussian.trusted(np.zeros(self.dim), np.eye(self.dim + 1))


class _RenamedTerm(FrameTask):
    def compute_target(self, t, x, xd):
        return Gaussian(np.zeros(self.dim), np.eye(self.dim))

    def compute_term(self, model, t):
        term = super().compute_term(model, t)
        return TaskTerm("same", term.J, term.bias, term.target)


def test_inconsistent_terms_are_refused(panda):
    model = panda.model
    q, qd = np.array(panda.q_home), np.zeros(model.nv)
    ctrl = Controller(model, DefaultPrior(), [_WideJacobian("wide", panda.ee_frame)], dt=0.01)
    with pytest.raises(ShapeError) as err:
        ctrl.step(0.0, q, qd)
    assert err.value.param == "wide.J"
    ctrl = Controller(model, DefaultPrior(), [_BadCovariance("cov", panda.ee_frame)], dt=0.01)
    with pytest.raises(ShapeError) as err:
        ctrl.step(0.0, q, qd)
    assert err.value.param == "cov.target"
    twins = [_RenamedTerm("a", panda.ee_frame), _RenamedTerm("b", panda.ee_frame)]
    ctrl = Controller(model, DefaultPrior(), twins, dt=0.01)
    assert not ctrl._trusted_terms  # a user compute_term: the validating Problem
    with pytest.raises(InvalidInputError, match="duplicate task name"):
        ctrl.step(0.0, q, qd)


class _WrongSize:
    """A joint controller stand-in that returns a Gaussian of the wrong dimension."""

    n_dims = 7
    dt = 0.01

    def acceleration(self, t, y):
        return Gaussian(np.zeros(3), np.eye(3))


def test_joint_prior_checks_a_stand_in_controller(panda):
    model = panda.model
    ctrl = Controller(model, JointPrior(_WrongSize()), [])
    assert ctrl._trusted_terms
    with pytest.raises(ShapeError) as err:
        ctrl.step(0.0, np.array(panda.q_home), np.zeros(model.nv))
    assert err.value.param == "controller"


def test_simulate_with_unchecked_states_equals_checked_steps(panda):
    model = panda.model
    model.update(panda.q_home, np.zeros(model.nv))
    x0 = model.frame_position(panda.ee_frame)

    def run(check):
        ctrl = Controller(
            model,
            DefaultPrior(kd=2.0),
            [Attractor("reach", panda.ee_frame, x0 + 0.05, kp=50.0)],
            dt=0.002,
        )
        if check:  # an overridden step: simulate calls it as it is (checked)
            step = ctrl.step
            ctrl.step = lambda t, q, qd: step(t, q, qd)
        return simulate(panda, ctrl, duration=0.05, record=())

    a, b = run(False), run(True)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)


def test_controller_refuses_a_non_finite_time(panda):
    model = panda.model
    pctrl = ProMPController(_promp(3), 0.01)
    ctrl = Controller(model, DefaultPrior(), [FrameProMPTask("ee", panda.ee_frame, pctrl)])
    for t in (np.nan, np.inf):
        with pytest.raises(NonFiniteError) as err:
            ctrl.step(t, np.array(panda.q_home), np.zeros(model.nv))
        assert err.value.param == "t"
