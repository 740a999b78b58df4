"""Bad input to the solver contract: each gets a typed error naming the parameter."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.errors import (
    InvalidInputError,
    NonFiniteError,
    NotPSDError,
    ShapeError,
    UnknownNameError,
)
from wbc.solvers import Gaussian, Limits, Problem, TaskTerm, get_solver


def good_task(n=4, m=2, name="ee"):
    return TaskTerm(name, np.ones((m, n)), np.zeros(m), Gaussian(np.zeros(m), np.eye(m)))


def test_gaussian_wrong_shapes():
    with pytest.raises(ShapeError) as e:
        Gaussian(np.zeros(3), np.eye(2))
    assert e.value.param == "gaussian.cov"
    with pytest.raises(ShapeError) as e:
        Gaussian(np.zeros((3, 1)), np.eye(3))
    assert e.value.param == "gaussian.mean"


def test_gaussian_nan_and_inf():
    with pytest.raises(NonFiniteError) as e:
        Gaussian([0.0, np.nan], np.eye(2))
    assert e.value.param == "gaussian.mean"
    with pytest.raises(NonFiniteError) as e:
        Gaussian([0.0, 0.0], np.diag([1.0, np.inf]))
    assert e.value.param == "gaussian.cov"


def test_gaussian_non_symmetric_cov():
    with pytest.raises(NotPSDError, match="not symmetric") as e:
        Gaussian(np.zeros(2), [[1.0, 0.5], [0.0, 1.0]])
    assert e.value.param == "gaussian.cov"


def test_gaussian_indefinite_cov():
    with pytest.raises(NotPSDError, match="positive semi-definite"):
        Gaussian(np.zeros(2), [[1.0, 2.0], [2.0, 1.0]])


def test_task_jacobian_shape_and_nan():
    target = Gaussian(np.zeros(2), np.eye(2))
    with pytest.raises(ShapeError) as e:
        TaskTerm("ee", np.ones((3, 4)), np.zeros(2), target)
    assert e.value.param == "ee.J"
    with pytest.raises(ShapeError) as e:
        TaskTerm("ee", np.ones((2, 4)), np.zeros(3), target)
    assert e.value.param == "ee.bias"
    with pytest.raises(NonFiniteError) as e:
        TaskTerm("ee", np.full((2, 4), np.inf), np.zeros(2), target)
    assert e.value.param == "ee.J"
    with pytest.raises(InvalidInputError) as e:
        TaskTerm("ee", np.ones((2, 4)), np.zeros(2), (np.zeros(2), np.eye(2)))
    assert e.value.param == "ee.target"


def test_problem_column_mismatch_and_duplicates():
    prior = Gaussian(np.zeros(5), np.eye(5))
    with pytest.raises(ShapeError) as e:
        Problem(prior, [good_task(n=4)])
    assert e.value.param == "tasks[0].J"
    prior = Gaussian(np.zeros(4), np.eye(4))
    with pytest.raises(InvalidInputError) as e:
        Problem(prior, [good_task(), good_task()])
    assert e.value.param == "tasks[1].name"
    with pytest.raises(ShapeError) as e:
        Problem(prior, [good_task()], Limits(qdd_max=np.ones(3)))
    assert e.value.param == "limits"


def test_limits_malformed():
    with pytest.raises(InvalidInputError) as e:
        Limits(qdd_min=np.ones(3), qdd_max=np.zeros(3))
    assert e.value.param == "limits.qdd_min"
    with pytest.raises(InvalidInputError) as e:
        Limits(G=np.ones((2, 3)))
    assert e.value.param == "limits.G"
    with pytest.raises(ShapeError) as e:
        Limits(G=np.ones((2, 3)), h=np.ones(3))
    assert e.value.param == "limits.h"
    with pytest.raises(InvalidInputError):
        Limits(qdd_max=np.array([1.0, np.nan]))


def test_unknown_solver_name():
    with pytest.raises(UnknownNameError) as e:
        get_solver("bayesain")
    assert e.value.param == "name"
    assert "bayesian" in str(e.value)


def test_unknown_backend_name():
    with pytest.raises(UnknownNameError) as e:
        get_solver("qp", backend="gurobi_but_wrong")
    assert e.value.param == "backend"
    assert "daqp" in str(e.value)


def test_unknown_option():
    with pytest.raises(InvalidInputError) as e:
        get_solver("bayesian", lam=1.0)
    assert e.value.param == "lam"
    with pytest.raises(InvalidInputError) as e:
        get_solver("damped", lam=-1.0)
    assert e.value.param == "lam"
    with pytest.raises(InvalidInputError) as e:
        get_solver("bayesian", form="two_step")
    assert e.value.param == "form"


def test_an_overflowing_command_is_an_error_not_a_result():
    """Finite but huge inputs that overflow: every solver raises instead of returning inf."""
    from wbc.errors import SolverError

    n = 3
    prior = Gaussian(np.full(n, 1e308), np.eye(n))
    task = TaskTerm("t", np.eye(n), np.zeros(n), Gaussian(np.full(n, -1e308), np.eye(n)))
    p = Problem(prior, [task])
    for name, opts in (
        ("bayesian", {}),
        ("bayesian", {"form": "recursive"}),
        ("damped", {}),
        ("nullspace", {}),
    ):
        with pytest.raises(SolverError) as e:
            get_solver(name, **opts).solve(p)
        assert e.value.status == "non-finite", name


def test_limit_builders_reject_bad_bounds():
    from wbc.errors import InfeasibleError
    from wbc.solvers import joint_limits, torque_limits

    q, qd = np.zeros(3), np.zeros(3)
    with pytest.raises(InvalidInputError) as e:
        joint_limits(q, qd, np.inf, qd_max=1.0)
    assert e.value.param == "dt"
    with pytest.raises(ShapeError) as e:
        joint_limits(q, qd, 0.01, q_max=np.ones(2))
    assert e.value.param == "q_max"
    with pytest.raises(InvalidInputError) as e:
        joint_limits(q, qd, 0.01, qd_max=-1.0)
    assert e.value.param == "qd_max"
    with pytest.raises(InvalidInputError) as e:
        joint_limits(q, qd, 0.01, q_min=1.0, q_max=-1.0)
    assert e.value.param == "q_min"
    with pytest.raises(InfeasibleError, match="joints \\[1\\]"):  # too fast to stop in time
        joint_limits(q, np.array([0.0, 50.0, 0.0]), 0.01, q_max=0.1, qdd_max=10.0)
    M, h = np.eye(3), np.zeros(3)
    with pytest.raises(NonFiniteError) as e:
        torque_limits(M, h, -np.ones(3), np.array([1.0, np.nan, 1.0]))
    assert e.value.param == "tau_max"
    with pytest.raises(InvalidInputError) as e:
        torque_limits(M, h, np.ones(3), -np.ones(3))
    assert e.value.param == "tau_min"
    with pytest.raises(ShapeError) as e:
        torque_limits(M, h, -np.ones(2), np.ones(3))
    assert e.value.param == "tau_min"


def test_non_string_names_and_non_sequences_are_typed_errors():
    with pytest.raises(UnknownNameError):
        get_solver(["bayesian"])
    with pytest.raises(InvalidInputError) as e:
        get_solver("bayesian", covariance=["posterior"])
    assert e.value.param == "covariance"
    with pytest.raises(UnknownNameError):
        get_solver("qp", backend=["daqp"])
    with pytest.raises(InvalidInputError) as e:
        Problem(Gaussian(np.zeros(2), np.eye(2)), 5)
    assert e.value.param == "tasks"
    with pytest.raises(InvalidInputError) as e:
        Limits(qdd_min=["a", "b"])
    assert e.value.param == "limits.qdd_min"


# --- issue 10: inputs that were silently misread, limits per row, bounded solve times --------


def test_numbers_are_real_numbers_not_booleans_or_strings():
    for bad in (True, False, "0.1", 1 + 2j, [0.1], None):
        with pytest.raises(InvalidInputError) as e:
            get_solver("damped", lam=bad)
        assert e.value.param == "lam"
    assert get_solver("damped", lam=np.float32(0.5)).lam == 0.5  # numpy scalars are numbers
    assert get_solver("damped", lam=2).lam == 2.0
    with pytest.raises(InvalidInputError) as e:
        get_solver("bayesian", max_condition=True)
    assert e.value.param == "max_condition"


@pytest.mark.parametrize("rcond", [0.0, 1.0, 10.0, -1e-3, True, "1e-12"])
def test_nullspace_rcond_must_be_a_fraction(rcond):
    with pytest.raises(InvalidInputError) as e:
        get_solver("nullspace", rcond=rcond)
    assert e.value.param == "rcond"


def test_complex_and_boolean_arrays_are_refused_not_cast():
    z = np.array([1.0 + 1e-3j, 2.0])
    with pytest.raises(InvalidInputError, match="complex") as e:
        Gaussian(z, np.eye(2))
    assert e.value.param == "gaussian.mean"
    with pytest.raises(InvalidInputError, match="complex") as e:
        Gaussian(np.zeros(2), np.eye(2) * (1 + 0j))
    assert e.value.param == "gaussian.cov"
    target = Gaussian(np.zeros(2), np.eye(2))
    with pytest.raises(InvalidInputError, match="complex") as e:
        TaskTerm("ee", np.ones((2, 3), dtype=complex), np.zeros(2), target)
    assert e.value.param == "ee.J"
    with pytest.raises(InvalidInputError, match="booleans") as e:
        TaskTerm("ee", np.ones((2, 3), dtype=bool), np.zeros(2), target)
    assert e.value.param == "ee.J"
    with pytest.raises(InvalidInputError, match="complex") as e:
        Limits(qdd_max=z)
    assert e.value.param == "limits.qdd_max"
    with pytest.raises(InvalidInputError, match="complex") as e:
        Limits(G=np.ones((1, 2), dtype=complex), h=np.ones(1))
    assert e.value.param == "limits.G"
    with pytest.raises(InvalidInputError, match="strings") as e:
        Gaussian(["1", "2"], np.eye(2))
    assert e.value.param == "gaussian.mean"


def test_narrow_floats_and_integers_are_widened_exactly():
    m16 = np.array([0.1, -2.5], dtype=np.float16)
    g = Gaussian(m16, np.eye(2, dtype=np.float32))
    assert g.mean.dtype == np.float64 and g.cov.dtype == np.float64
    np.testing.assert_array_equal(g.mean, m16.astype(np.float64))  # exact, not re-rounded
    g = Gaussian(np.array([1, 2], dtype=np.int8), np.eye(2, dtype=np.int64))
    np.testing.assert_array_equal(g.mean, [1.0, 2.0])


def test_torque_limits_that_bound_nothing_are_an_error():
    from wbc.solvers import torque_limits

    M, h = np.eye(3), np.zeros(3)
    with pytest.raises(InvalidInputError, match="bound nothing"):
        torque_limits(M, h, -np.inf, np.inf)
    with pytest.raises(InvalidInputError) as e:
        torque_limits(M, h, -np.ones(3), np.array([1.0, -np.inf, 1.0]))
    assert e.value.param == "tau_max"
    with pytest.raises(InvalidInputError) as e:
        torque_limits(M, h, np.array([np.inf, -1.0, -1.0]), np.ones(3))
    assert e.value.param == "tau_min"
    # one infinite side of one joint means that joint has no bound on that side
    lim = torque_limits(M, h, -np.ones(3), np.array([1.0, np.inf, 1.0]))
    assert lim.G.shape == (5, 3)  # 2 upper rows + 3 lower rows


def _qp_problem(limits=None, n=4):
    rng = np.random.default_rng(0)
    task = TaskTerm("t", rng.standard_normal((2, n)), np.zeros(2), Gaussian(np.ones(2), np.eye(2)))
    return Problem(Gaussian(np.zeros(n), np.eye(n)), [task], limits)


def _fake_backend(monkeypatch, x, delay=0.0, record=None):
    """Make qpsolvers return ``x`` (after ``delay`` s) as a found solution with zero duals."""
    import time

    import qpsolvers

    def solve_problem(problem, solver, **kwargs):
        if record is not None:
            record.update(kwargs)
        time.sleep(delay)
        sol = qpsolvers.Solution(problem)
        sol.found, sol.x = True, np.array(x, dtype=float)
        sol.z = None if problem.G is None else np.zeros(problem.G.shape[0])
        sol.y = None if problem.A is None else np.zeros(problem.A.shape[0])
        sol.z_box = np.zeros(len(x))
        return sol

    monkeypatch.setattr("wbc.solvers._qp.qpsolvers.solve_problem", solve_problem)


def test_a_point_outside_a_small_row_is_an_error_whatever_the_other_rows(monkeypatch):
    """The issue's case: a point 15.8 outside a row with h = 4e-6 was accepted because
    another row's h was large (one tolerance for all rows); now each row is judged on its
    own scale."""
    from wbc.errors import SolverError

    n = 4
    G = np.vstack([np.eye(n)[0], np.eye(n)[1]])
    h = np.array([4e-6, 1e8])
    p = _qp_problem(Limits(G=G, h=h), n)
    bad = np.array([15.8 + 4e-6, 0.0, 0.0, 0.0])
    _fake_backend(monkeypatch, bad)
    assert 15.8 < 1e-6 * (1.0 + np.max(np.abs(h)))  # what the old check would have accepted
    with pytest.raises(SolverError) as e:
        get_solver("qp").solve(p)
    assert e.value.status == "inaccurate"
    assert "violates a limit row" in str(e.value)


def test_a_point_that_is_not_optimal_is_an_error(monkeypatch):
    """A backend that claims 'found' for a point that is feasible but not the minimiser
    fails the stationarity check (its duals cannot balance the gradient)."""
    from wbc.errors import SolverError

    p = _qp_problem()
    _fake_backend(monkeypatch, np.full(4, 0.3))
    with pytest.raises(SolverError, match="optimality conditions") as e:
        get_solver("qp").solve(p)
    assert e.value.status == "inaccurate"


def test_a_hanging_backend_without_a_time_option_ends_in_the_typed_timeout(monkeypatch):
    """quadprog has no time-limit option: the watchdog gives up at the limit, with the time."""
    from wbc.errors import SolverTimeoutError

    p = _qp_problem()
    _fake_backend(monkeypatch, np.zeros(4), delay=2.0)
    solver = get_solver("qp", backend="quadprog", time_limit=0.05)
    with pytest.raises(SolverTimeoutError) as e:
        solver.solve(p)
    assert e.value.status == "timeout" and e.value.backend == "quadprog"
    assert e.value.time_limit == 0.05
    assert 0.05 <= e.value.elapsed < 1.0  # it did not wait for the hang to end
    assert "0.05" in str(e.value)
    # the next solve gets a fresh worker (the hung one is abandoned) and succeeds
    _fake_backend(monkeypatch, get_solver("bayesian").solve(p).qdd)
    assert solver.solve(p).status == "optimal"


def test_a_slow_backend_that_holds_the_gil_raises_the_timeout_when_it_returns(monkeypatch):
    from wbc.errors import SolverTimeoutError

    p = _qp_problem()
    _fake_backend(monkeypatch, np.zeros(4), delay=0.2)
    with pytest.raises(SolverTimeoutError) as e:
        get_solver("qp", backend="proxqp", time_limit=0.05).solve(p)
    assert e.value.elapsed >= 0.2 and e.value.backend == "proxqp"


def test_a_backend_time_option_is_passed_and_an_overrun_is_the_typed_timeout(monkeypatch):
    from wbc.errors import SolverTimeoutError

    p = _qp_problem()
    seen = {}
    _fake_backend(monkeypatch, np.zeros(4), delay=0.2, record=seen)
    with pytest.raises(SolverTimeoutError) as e:
        get_solver("qp", backend="daqp", time_limit=0.05).solve(p)
    assert seen["time_limit"] == 0.05  # daqp's own option
    assert e.value.elapsed >= 0.2
    with pytest.raises(InvalidInputError) as e:
        get_solver("qp", time_limit=-1.0)
    assert e.value.param == "time_limit"


def test_qp_status_strings_are_clean():
    """osqp used to report qpsolvers' PendingDeprecationWarning as its status."""
    from wbc.errors import SolverError

    n = 3
    G = np.vstack([np.eye(n)[0], -np.eye(n)[0]])
    p = _qp_problem(Limits(G=G, h=np.array([-1.0, -1.0])), n)  # infeasible
    with pytest.raises(SolverError) as e:
        get_solver("qp", backend="osqp").solve(p)
    assert "deprecat" not in str(e.value).lower()
    assert "raise_error" not in str(e.value)


def test_recursive_form_never_raises_a_raw_linalg_error():
    """Overflowing recursion: a typed SolverError, not numpy's LinAlgError."""
    from wbc.errors import SolverError

    n = 3
    prior = Gaussian(np.zeros(n), 1e300 * np.eye(n))
    tasks = [
        TaskTerm(f"t{i}", 1e5 * np.eye(n), np.zeros(n), Gaussian(np.full(n, 1e300), np.eye(n)))
        for i in range(3)
    ]
    try:
        sol = get_solver("bayesian", form="recursive").solve(Problem(prior, tasks))
    except SolverError as err:
        assert err.status in ("non-finite", "inaccurate", "singular")
    else:
        assert np.all(np.isfinite(sol.qdd))
