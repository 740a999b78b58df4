"""One data path: every constructor checks, and a mis-shaped or non-finite input raises a
typed error (``wbc.errors``) wherever it enters.

The paths that used to skip the checks (``Gaussian.trusted``, ``TaskTerm.trusted``,
``Problem.trusted``, the library-geometry registry, the controller's sniffing of library
priors and tasks, ``RobotModel.update(check=False)``, ``ProMPController``'s unchecked
acceleration) are gone; each test here feeds the corresponding path a bad input, or
compares what the quick checks accept with an independent reference (eigenvalues, plain
numpy stacking).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from problems import random_cov, random_problem

from wbc._validation import PSD_RTOL
from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, NonFiniteError, NotPSDError, ShapeError
from wbc.promp import GaussianBasis, ProMP, ProMPController
from wbc.robots import get_robot
from wbc.robots._pin import pin
from wbc.solvers import Gaussian, Limits, Problem, TaskTerm, available_solvers, get_solver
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


# ----------------------------------------------------------------------------- Gaussian


def test_gaussian_refuses_mis_shaped_and_non_finite_arrays():
    with pytest.raises(ShapeError) as err:
        Gaussian(np.zeros(2), np.eye(3))
    assert err.value.param == "gaussian.cov"
    with pytest.raises(ShapeError) as err:
        Gaussian(np.zeros((2, 1)), np.eye(2))
    assert err.value.param == "gaussian.mean"
    with pytest.raises(ShapeError):
        Gaussian(np.zeros(3), np.eye(3)[:, :2])
    for bad in (np.nan, np.inf, -np.inf):
        mean = np.zeros(3)
        mean[1] = bad
        with pytest.raises(NonFiniteError) as err:
            Gaussian(mean, np.eye(3))
        assert err.value.param == "gaussian.mean"
        cov = np.eye(3)
        cov[2, 2] = bad
        with pytest.raises(NonFiniteError) as err:
            Gaussian(np.zeros(3), cov, name="prior")
        assert err.value.param == "prior.cov"
    with pytest.raises(NotPSDError, match="not symmetric"):
        Gaussian(np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(NotPSDError, match="min eigenvalue"):  # a diagonal one
        Gaussian(np.zeros(2), np.diag([1.0, -1e-3]))
    with pytest.raises(NotPSDError, match="min eigenvalue"):  # a dense one (Cholesky)
        Gaussian(np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]))


def _with_min_eigenvalue(rng, k, lam_min, scale=1.0):
    """A symmetric (k, k) matrix with eigenvalues in [lam_min, scale], one of them lam_min."""
    Q, _ = np.linalg.qr(rng.standard_normal((k, k)))
    w = np.concatenate(([lam_min], rng.uniform(0.2 * scale, scale, k - 1)))
    A = (Q * w) @ Q.T
    return 0.5 * (A + A.T)


@pytest.mark.parametrize("k", [2, 3, 6, 12])
def test_quick_psd_check_agrees_with_the_eigenvalues(k):
    """The constructor's compiled check (a Cholesky factorisation of ``cov + tol I``) accepts
    and refuses what the eigenvalue test ``λ_min >= −PSD_RTOL · max|cov|`` does, away from
    the boundary (within a few roundings of it either answer is right)."""
    rng = np.random.default_rng(k)
    for _ in range(40):
        scale = 10.0 ** rng.uniform(-6, 6)
        for rel in (-1e-2, -1e-6, -10 * PSD_RTOL, -0.1 * PSD_RTOL, 0.0, 1e-12, 1e-3):
            A = _with_min_eigenvalue(rng, k, rel * scale, scale)
            lam = np.linalg.eigvalsh(A)[0]
            tol = PSD_RTOL * np.abs(A).max()
            if abs(lam + tol) < 1e-3 * tol:
                continue  # on the boundary
            if lam >= -tol:
                g = Gaussian(np.zeros(k), A)
                np.testing.assert_array_equal(g.cov, g.cov.T)
            else:
                with pytest.raises(NotPSDError):
                    Gaussian(np.zeros(k), A)
    # singular PSD matrices (exact tasks) are accepted: zero, rank one, a zero diagonal entry
    v = rng.standard_normal(k)
    for A in (np.zeros((k, k)), np.outer(v, v), np.diag(np.r_[0.0, np.ones(k - 1)])):
        Gaussian(np.zeros(k), A)


def test_gaussian_keeps_exactly_symmetric_float64_arrays_and_symmetrises_others():
    rng = np.random.default_rng(0)
    mean, cov = rng.standard_normal(4), random_cov(rng, 4)
    g = Gaussian(mean, cov)
    assert g.mean is mean and g.cov is cov
    off = cov.copy()
    off[0, 1] += 1e-12  # within the tolerance: replaced by the symmetric part
    g = Gaussian(mean, off)
    np.testing.assert_array_equal(g.cov, g.cov.T)
    np.testing.assert_allclose(g.cov, cov, atol=1e-12)
    g = Gaussian(list(mean), np.asfortranarray(cov).astype(np.float32))  # converted
    assert g.mean.dtype == np.float64 and g.cov.dtype == np.float64
    np.testing.assert_allclose(g.cov, cov, rtol=1e-6)
    g = Gaussian(mean[::2], cov[::2, ::2])  # strided views: checked in place
    np.testing.assert_array_equal(g.cov, cov[::2, ::2])


# ----------------------------------------------------------------------------- TaskTerm


def test_taskterm_refuses_mis_shaped_and_non_finite_arrays():
    target = Gaussian(np.zeros(3), np.eye(3))
    with pytest.raises(ShapeError) as err:
        TaskTerm("ee", np.zeros((2, 4)), np.zeros(3), target)
    assert err.value.param == "ee.J"
    with pytest.raises(ShapeError) as err:
        TaskTerm("ee", np.zeros((3, 4)), np.zeros(2), target)
    assert err.value.param == "ee.bias"
    with pytest.raises(ShapeError) as err:
        TaskTerm("ee", np.zeros(12), np.zeros(3), target)
    assert err.value.param == "ee.J"
    for bad in (np.nan, np.inf):
        J = np.zeros((3, 4))
        J[2, 3] = bad
        with pytest.raises(NonFiniteError) as err:
            TaskTerm("ee", J, np.zeros(3), target)
        assert err.value.param == "ee.J"
        with pytest.raises(NonFiniteError) as err:
            TaskTerm("ee", np.zeros((3, 4)), np.array([0.0, bad, 0.0]), target)
        assert err.value.param == "ee.bias"
    with pytest.raises(InvalidInputError) as err:
        TaskTerm("ee", np.zeros((3, 4)), np.zeros(3), (np.zeros(3), np.eye(3)))
    assert err.value.param == "ee.target"
    with pytest.raises(InvalidInputError) as err:
        TaskTerm("", np.zeros((3, 4)), np.zeros(3), target)
    assert err.value.param == "name"
    # a Fortran-ordered J is kept C-contiguous, other dtypes converted
    term = TaskTerm("ee", np.asfortranarray(np.ones((3, 4))), np.zeros(3, np.float32), target)
    assert term.J.flags.c_contiguous and term.bias.dtype == np.float64


# ----------------------------------------------------------------------------- Problem


def test_problem_refuses_the_mis_shaped_problem_of_issue_9():
    """J (2, 4) under a prior of size 2: once returned as "optimal" by every solver through
    ``Problem.trusted``; the one constructor refuses it, so no solver ever sees it."""
    prior = Gaussian(np.zeros(2), np.eye(2))
    term = TaskTerm("ee", np.ones((2, 4)), np.zeros(2), Gaussian(np.zeros(2), np.eye(2)))
    with pytest.raises(ShapeError) as err:
        Problem(prior, [term])
    assert err.value.param == "tasks[0].J"
    assert not hasattr(Problem, "trusted")
    assert not hasattr(TaskTerm, "trusted")
    assert not hasattr(Gaussian, "trusted")


def test_problem_rechecks_terms_changed_after_construction():
    """The attributes of a term can be reassigned: the Problem checks the types and shapes
    its compiled kernels rely on (O(1) per term) and refuses what does not fit."""
    prior = Gaussian(np.zeros(4), np.eye(4))

    def term():
        return TaskTerm("ee", np.ones((3, 4)), np.zeros(3), Gaussian(np.zeros(3), np.eye(3)))

    t = term()
    t.J = np.ones((3, 4), dtype=np.float32)
    with pytest.raises(ShapeError, match="float32") as err:
        Problem(prior, [t])
    assert err.value.param == "tasks[0]"
    t = term()
    t.target.mean = np.zeros((3, 1))  # a 2-D mean: never handed to the kernels
    with pytest.raises(ShapeError):
        Problem(prior, [t])
    t = term()
    t.target.mean = [0.0, 0.0, 0.0]
    with pytest.raises(ShapeError):
        Problem(prior, [t])
    t = term()
    t.J = np.ones((2, 4))
    with pytest.raises(ShapeError):
        Problem(prior, [t])
    t = term()
    t.bias = np.zeros(2)
    with pytest.raises(ShapeError) as err:
        Problem(prior, [t])
    assert err.value.param == "tasks[0]"
    t = term()
    t.target.cov = np.eye(2)
    with pytest.raises(ShapeError):
        Problem(prior, [t])
    t = term()
    t.target = "not a Gaussian"
    with pytest.raises(InvalidInputError) as err:
        Problem(prior, [t])
    assert err.value.param == "tasks[0].target"
    bad_prior = Gaussian(np.zeros(4), np.eye(4))
    bad_prior.cov = np.eye(3)
    with pytest.raises(ShapeError) as err:
        Problem(bad_prior, [term()])
    assert err.value.param == "prior.cov"
    bad_prior.cov = [[1.0]]
    with pytest.raises(ShapeError):
        Problem(bad_prior)


def test_problem_refuses_an_overflowing_target_minus_bias():
    prior = Gaussian(np.zeros(2), np.eye(2))
    t = TaskTerm("ee", np.eye(2), np.array([-1e308, 0.0]), Gaussian(np.full(2, 1e308), np.eye(2)))
    with pytest.raises(NonFiniteError) as err:
        Problem(prior, [t])
    assert err.value.param == "tasks[0]"


@pytest.mark.parametrize("seed", range(6))
def test_problem_arrays_equal_plain_numpy_stacking(seed):
    rng = np.random.default_rng(seed)
    dims = [[], [3], [3, 7], [6, 6, 3, 3], [1], [2, 1, 4]][seed]
    p = random_problem(rng, n=7 + seed, dims=dims)
    n = p.n
    want = {
        "J": np.concatenate([t.J for t in p.tasks]) if dims else np.zeros((0, n)),
        "b": np.concatenate([t.target.mean - t.bias for t in p.tasks]) if dims else np.zeros(0),
        "S": scipy.linalg.block_diag(*[t.target.cov for t in p.tasks])
        if dims
        else np.zeros((0, 0)),
        "offsets": np.cumsum([0, *dims]).astype(np.int64),
        "mu_q": p.prior.mean,
        "Sq": p.prior.cov,
    }
    for name in ARRAYS:
        got = getattr(p, name)
        np.testing.assert_array_equal(got, want[name].reshape(got.shape), err_msg=name)
        assert got.flags.c_contiguous, name
        assert got.dtype == (np.int64 if name == "offsets" else np.float64), name
    for name in ("b", "S", "J"):  # fresh arrays, not views of the terms
        for t in p.tasks:
            assert not np.shares_memory(getattr(p, name), t.J)
            assert not np.shares_memory(getattr(p, name), t.target.cov)
    if dims:
        np.testing.assert_allclose(
            get_solver("bayesian").solve(p).qdd, bayesian_reference(p), rtol=1e-8, atol=1e-9
        )


def test_problem_makes_float64_c_contiguous_arrays():
    """Whatever layout or dtype the inputs have, the kernels get float64 C-contiguous
    arrays (their compiled entry points require it)."""
    rng = np.random.default_rng(1)
    n = 5
    J1 = np.asfortranarray(rng.standard_normal((3, n)))
    J2 = rng.standard_normal((n, 2 * n))[:, ::2]  # non-contiguous view
    mean_q = rng.standard_normal(2 * n)[::2]
    prior = Gaussian(mean_q, np.asfortranarray(random_cov(rng, n)))
    t1 = TaskTerm(
        "a", J1, rng.standard_normal(3).astype(np.float32), Gaussian(np.ones(3), np.eye(3))
    )
    t2 = TaskTerm(
        "b", J2, np.zeros(n), Gaussian(np.zeros(n), np.asfortranarray(random_cov(rng, n)))
    )
    t1b = TaskTerm("a2", J1, np.zeros(3), Gaussian(np.ones(3), np.eye(3)))
    for terms in ([t1], [t2], [t1, t2], [t1, t1b]):
        p = Problem(prior, terms)
        for name in ARRAYS:
            a = getattr(p, name)
            assert a.flags.c_contiguous, name
            assert a.dtype == (np.int64 if name == "offsets" else np.float64), name
        # the kernels read the arrays right: against the information form in plain numpy
        want = bayesian_reference(p)
        np.testing.assert_allclose(get_solver("bayesian").solve(p).qdd, want, atol=1e-9)


def test_problem_keeps_limits_and_drops_empty_ones():
    p = random_problem(np.random.default_rng(2), n=4, dims=[2])
    lim = Limits(qdd_min=-np.ones(4), qdd_max=np.ones(4))
    assert Problem(p.prior, p.tasks, lim).limits is lim
    assert Problem(p.prior, p.tasks, Limits()).limits is None
    with pytest.raises(ShapeError):
        Problem(p.prior, p.tasks, Limits(qdd_min=-np.ones(3)))
    with pytest.raises(InvalidInputError, match="duplicate task name"):
        Problem(p.prior, [p.tasks[0], p.tasks[0]])


def test_dtype_instances_and_byte_order():
    """float64 arrays whose dtype is an equal but distinct object (arrays made by compiled
    code) take the quick path; byte-swapped ones are converted, never read raw."""
    from wbc.solvers import _kernels as solver_kernels

    # an array returned by a compiled kernel: 0 + (I + I)⁻¹ I (0 − 0) = 0
    status, made = solver_kernels.damped_least_squares(np.zeros(3), np.eye(3), np.zeros(3), 1.0)
    assert status == solver_kernels.OK
    np.testing.assert_array_equal(made, np.zeros(3))
    g = Gaussian(made, np.eye(3))
    assert g.mean is made
    t = TaskTerm("a", np.eye(3), made, g)
    p = Problem(Gaussian(np.zeros(3), np.eye(3)), [t])
    np.testing.assert_array_equal(p.b, np.zeros(3))
    swapped = np.arange(3.0).astype(">f8")
    g = Gaussian(swapped, np.eye(3).astype(">f8"))
    assert g.mean.dtype == np.float64 and g.mean.dtype.isnative
    t = TaskTerm("b", np.eye(3).astype(">f8"), swapped, g)
    p = Problem(Gaussian(np.zeros(3), np.eye(3)), [t])
    np.testing.assert_array_equal(p.b, np.zeros(3))  # mean − bias = 0
    np.testing.assert_array_equal(p.J, np.eye(3))
    t.bias = swapped  # reassigned raw: refused, not misread
    with pytest.raises(ShapeError):
        Problem(Gaussian(np.zeros(3), np.eye(3)), [t])


@pytest.mark.parametrize("name", available_solvers())
def test_every_solver_gets_only_checked_problems(name):
    """A solver is handed a Problem, and a Problem exists only checked: a NaN anywhere is
    refused before any solver runs."""
    rng = np.random.default_rng(3)
    p = random_problem(rng, n=6, dims=[3, 2])
    bad = p.tasks[0].target.mean.copy()
    bad[0] = np.nan
    with pytest.raises(NonFiniteError):
        Problem(p.prior, [TaskTerm("x", p.tasks[0].J, p.tasks[0].bias, Gaussian(bad, np.eye(3)))])
    get_solver(name).solve(p)  # the checked problem is solved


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


def test_update_has_one_checked_path(panda):
    """No unchecked update: ``check=False`` is gone; lists and other dtypes take the
    converting path to the same results as float64 arrays."""
    model = panda.model
    rng = np.random.default_rng(3)
    q = model.random_configuration(rng)
    qd = rng.standard_normal(model.nv)
    with pytest.raises(TypeError):
        model.update(q, qd, check=False)
    for _ in range(3):
        q = model.random_configuration(rng)
        qd = rng.standard_normal(model.nv).astype(np.float32)
        model.update(q, qd.astype(np.float64))
        ref = _model_state(model)
        model.update(model.neutral(), np.zeros(model.nv))
        model.update(list(q), qd)  # a list and float32: converted exactly
        for key, val in _model_state(model).items():
            np.testing.assert_array_equal(val, ref[key], err_msg=key)


def test_update_copies_the_state(panda):
    model = panda.model
    q, qd = np.array(panda.q_home), np.full(model.nv, 0.1)
    qq, vv = q.copy(), qd.copy()
    model.update(qq, vv)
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
def test_acceleration_equals_batch_and_gains(options):
    """``acceleration`` (the one per-tick path: it checks ``t`` and ``y``, its Gaussian is
    checked) against the batch path and the gains."""
    pm = _promp(2)
    dt = 0.01
    ctrl = ProMPController(pm, dt, **options)
    rng = np.random.default_rng(6)
    times = [0.0, 0.37, 0.5, 0.505, 0.99, 1.0, 2.5]  # grid, off-grid, the end, after it
    for t in times:
        y0 = pm.mean(min(t, 1.0))
        for y in (y0, y0 + 0.05 * rng.standard_normal(4), y0 + 3.0 * rng.standard_normal(4)):
            g = ctrl.acceleration(t, y)
            np.testing.assert_array_equal(g.mean, ctrl.acceleration(float(t), list(y)).mean)
            # The batch path (einsum, scipy's expit) computes it the long way round.
            batch = ctrl.mean_acceleration(t, y[None])[0]
            np.testing.assert_allclose(g.mean, batch, rtol=1e-12, atol=1e-12)
            K, k, cov_u = ctrl.gains(t)
            np.testing.assert_allclose(g.cov, ctrl.priority_cov(t), rtol=1e-15, atol=1e-300)
            np.testing.assert_allclose(ctrl.command_cov(t), cov_u / dt, rtol=1e-15, atol=0)
            if not ctrl.robust:
                np.testing.assert_allclose(g.mean, K @ y + k, rtol=1e-12, atol=1e-12)
    # Fresh arrays: changing one result does not change the next.
    g = ctrl.acceleration(0.5, pm.mean(0.5))
    g.cov[:] = 0.0
    g.mean[:] = 0.0
    assert np.all(np.diag(ctrl.acceleration(0.5, pm.mean(0.5)).cov) > 0)
    assert not hasattr(ctrl, "_acceleration_trusted")


def test_acceleration_validates():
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
    with pytest.raises(ShapeError) as err:
        ctrl.acceleration(0.1, np.zeros(3))
    assert err.value.param == "y"
    # Other numeric types for t and y go through the converting path.
    a = ctrl.acceleration(np.float64(0.3), [0.1, 0.0])
    b = ctrl.acceleration(0.3, np.array([0.1, 0.0]))
    np.testing.assert_array_equal(a.mean, b.mean)
    c = ctrl.acceleration(1, np.array([0.1, 0.0], dtype=np.float32))
    np.testing.assert_allclose(c.mean, ctrl.acceleration(1.0, np.array([0.1, 0.0])).mean)


def test_a_corrupted_promp_controller_raises_in_its_task(panda):
    """The former unchecked ProMP path: a NaN in the controller's gains now raises a typed
    error naming the task, where it used to reach the solver as a target."""
    model = panda.model
    model.update(panda.q_home, np.full(model.nv, 0.2))
    ctrl = ProMPController(_promp(3), 0.01)
    task = FrameProMPTask("ee", panda.ee_frame, ctrl)
    task.compute_term(model, 0.3)
    ctrl._grid_arrays[1][30][:] = np.nan  # k_t at t = 0.3 s
    with pytest.raises(NonFiniteError) as err:
        task.compute_term(model, 0.3)
    assert err.value.param == "ee.target.mean"
    ctrl = ProMPController(_promp(3), 0.01)
    ctrl._grid_arrays[2][30][0, 1] += 1.0  # the priority at 0.3 s: no longer symmetric
    with pytest.raises(NotPSDError):
        ctrl.acceleration(0.3, np.zeros(6))


def test_tasks_call_the_controllers_acceleration(panda):
    """No sniffing of the controller's class: a task calls ``acceleration`` whatever it is,
    and a replaced controller is picked up."""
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


def _independent_terms(model, tasks, t):
    """The terms of ``tasks`` from the model's geometry and each task's law, computed here
    (not through ``Task.compute_term``)."""
    terms = []
    for task in tasks:
        J = np.asarray(task.compute_jacobian(model), dtype=float)
        x = task.compute_position(model)
        target = task.compute_target(t, x, J @ model.qd)
        terms.append(TaskTerm(task.name, J, task.compute_bias(model), target))
    return terms


def test_controller_problem_equals_independently_built_problem(panda):
    model = panda.model
    rng = np.random.default_rng(7)
    for prior, tasks in _controllers(panda):
        ctrl = Controller(model, prior, tasks, dt=0.01)
        assert not hasattr(ctrl, "_trusted_terms")
        for t in (0.0, 0.25, 0.333):
            q = model.random_configuration(rng)
            qd = rng.standard_normal(model.nv)
            p = ctrl.problem(t, q, qd)
            ref = Problem(prior.compute_prior(model, t), _independent_terms(model, tasks, t))
            assert_same_problem(p, ref)
            qdd, tau, _ = ctrl.step(t, q, qd)
            with pytest.raises(TypeError):  # no unchecked step
                ctrl.step(t, q, qd, check=False)
            np.testing.assert_array_equal(qdd, get_solver("bayesian").solve(ref).qdd)
            np.testing.assert_allclose(tau, model.inverse_dynamics(qdd), atol=1e-9)


class _WideJacobian(FrameTask):
    """A geometry with one column too many."""

    def compute_jacobian(self, model):
        return np.hstack([super().compute_jacobian(model), np.zeros((self.dim, 1))])

    def compute_target(self, t, x, xd):
        return Gaussian(np.zeros(self.dim), np.eye(self.dim))


class _BadCovariance(FrameTask):
    def compute_target(self, t, x, xd):
        return Gaussian(np.zeros(self.dim), np.eye(self.dim + 1))


class _NaNJacobian(Attractor):
    """A library law on a geometry that returns a NaN: the law sees a NaN velocity."""

    def compute_jacobian(self, model):
        J = super().compute_jacobian(model).copy()
        J[0, 0] = np.nan
        return J


class _RenamedTerm(FrameTask):
    def compute_target(self, t, x, xd):
        return Gaussian(np.zeros(self.dim), np.eye(self.dim))

    def compute_term(self, model, t):
        term = super().compute_term(model, t)
        return TaskTerm("same", term.J, term.bias, term.target)


def test_inconsistent_terms_are_refused(panda):
    model = panda.model
    q, qd = np.array(panda.q_home), np.full(model.nv, 0.1)
    ctrl = Controller(model, DefaultPrior(), [_WideJacobian("wide", panda.ee_frame)], dt=0.01)
    with pytest.raises(ShapeError) as err:
        ctrl.step(0.0, q, qd)
    assert err.value.param == "wide.J"
    ctrl = Controller(model, DefaultPrior(), [_BadCovariance("cov", panda.ee_frame)], dt=0.01)
    with pytest.raises(ShapeError) as err:
        ctrl.step(0.0, q, qd)
    assert err.value.param == "cov.target.cov"
    assert "t = 0 s" in str(err.value)
    nan = _NaNJacobian("nan", panda.ee_frame, np.zeros(3), kp=1.0)
    ctrl = Controller(model, DefaultPrior(), [nan], dt=0.01)
    with pytest.raises(NonFiniteError) as err:
        ctrl.step(0.0, q, qd)
    assert err.value.param == "nan.J"
    twins = [_RenamedTerm("a", panda.ee_frame), _RenamedTerm("b", panda.ee_frame)]
    ctrl = Controller(model, DefaultPrior(), twins, dt=0.01)
    with pytest.raises(InvalidInputError, match="duplicate task name"):
        ctrl.step(0.0, q, qd)


class _WrongSize:
    """A joint controller stand-in that returns a Gaussian of the wrong dimension."""

    n_dims = 7
    dt = 0.01

    def acceleration(self, t, y):
        return Gaussian(np.zeros(3), np.eye(3))


class _NaNPrior(DefaultPrior):
    def compute_prior(self, model, t):
        g = super().compute_prior(model, t)
        return Gaussian(np.full(model.nv, np.nan), g.cov, name="prior")


def test_priors_are_checked(panda):
    model = panda.model
    q = np.array(panda.q_home)
    ctrl = Controller(model, JointPrior(_WrongSize()), [])
    with pytest.raises(ShapeError) as err:
        ctrl.step(0.0, q, np.zeros(model.nv))
    assert err.value.param == "controller"
    ctrl = Controller(model, _NaNPrior(), [], dt=0.01)
    with pytest.raises(NonFiniteError) as err:
        ctrl.step(0.0, q, np.zeros(model.nv))
    assert err.value.param == "prior.mean"


def test_simulate_steps_the_controller_as_it_is(panda):
    """``simulate`` calls ``controller.step`` (no unchecked variant): the same rollout as
    an overridden step that calls it."""
    model = panda.model
    model.update(panda.q_home, np.zeros(model.nv))
    x0 = model.frame_position(panda.ee_frame)

    def run(wrapped):
        ctrl = Controller(
            model,
            DefaultPrior(kd=2.0),
            [Attractor("reach", panda.ee_frame, x0 + 0.05, kp=50.0)],
            dt=0.002,
        )
        if wrapped:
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
