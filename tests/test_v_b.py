"""Sec. V-B in a reduced form: a hip primitive and two expert attractors, all met."""

from __future__ import annotations

import numpy as np
import pytest

from experiments._common import compose_config
from experiments.v_b import run
from experiments.v_b.__main__ import markdown
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError


def cfg(*overrides):
    return compose_config("v_b", ["duration=1.5", *overrides])


@pytest.fixture(scope="module")
def records():
    return {s: run.run(cfg(f"solver={s}"), quiet=True) for s in ("bayesian", "qp", "damped")}


def test_bayesian_meets_all_three_tasks(records):
    r = records["bayesian"]
    assert r["failure"] == ""
    mx = r["max_error"]
    assert mx["left_hand"] < 1e-3 and mx["right_hand"] < 1e-3  # experts: within 1 mm
    assert mx["hip_height"] < 0.02  # the hip stays at 2.5 m within 2 cm (demos: σ ≈ 8 mm)
    assert mx["hip"] < 0.06  # and within the primitive's spread (σ_x ≈ 6 cm) of its mean
    # the hip really moved along its primitive (x from -0.75 towards 0.75 m)
    assert r["hip_path"][-1][0] - r["hip_path"][0][0] > 0.5


def test_qp_is_bayesian_without_limits(records):
    np.testing.assert_allclose(
        records["qp"]["hip_path"], records["bayesian"]["hip_path"], atol=1e-6
    )


def test_table_lists_every_solver(records):
    table = markdown(records)
    for s in records:
        assert f"| {s} |" in table


def test_malformed_config():
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg("solver.name=simplex"))
    assert e.value.param == "solver.name"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("dt=0"))
    assert e.value.param == "dt"
    with pytest.raises(ShapeError) as e:
        run.check_config(cfg("hands.left_target=[1.0,2.0,3.0]"))
    assert e.value.param == "hands.left_target"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("hip.n_demos=1"))
    assert e.value.param == "hip.n_demos"
