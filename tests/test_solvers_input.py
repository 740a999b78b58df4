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
