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
    out = {s: run.run(cfg(f"solver={s}"), quiet=True) for s in ("bayesian", "qp", "damped")}
    out["equal"] = run.run(cfg("priorities=equal"), quiet=True)
    out["sampled"] = run.run(cfg("stochastic=true", "trial=1"), quiet=True)
    return out


def test_bayesian_meets_all_three_tasks(records):
    r = records["bayesian"]
    assert r["failure"] == ""
    mx = r["max_error"]
    assert mx["left_hand"] < 1e-3 and mx["right_hand"] < 1e-3  # experts: within 1 mm
    assert mx["hip_height"] < 0.02  # the hip stays at 2.5 m within 2 cm (demos: σ ≈ 8 mm)
    assert mx["hip"] < 0.06  # and within the primitive's spread (σ_x ≈ 6 cm) of its mean
    # the hip really moved along its primitive (x from -0.75 towards 0.75 m)
    assert r["hip_path"][-1][0] - r["hip_path"][0][0] > 0.5


def test_the_hip_yields_where_it_was_demonstrated_loosely(records):
    # weight_shares: every task is realised (6 compatible rows on 13 joints), shares sum to 1
    sh = records["bayesian"]["shares"]
    assert np.all(sh["left_hand"] > 1.9 / 13) and np.all(sh["right_hand"] > 1.9 / 13)
    total = sum(np.asarray(v) for v in sh.values())
    np.testing.assert_allclose(total, 1.0, atol=1e-9)
    # per direction: the hip yields more in x (demonstrated sd ≈ 6 cm) than in height
    # (≈ 8 mm), by a wide margin, at every instant; equal priorities yield in height ≥ 5× more
    learned = 1 - np.asarray(records["bayesian"]["hip_direction_share"])
    equal = 1 - np.asarray(records["equal"]["hip_direction_share"])
    sd = np.asarray(records["bayesian"]["hip_sd"])
    assert np.all(sd[:, 0] > 3 * sd[:, 1])
    assert np.all(learned[:, 0] > 3 * learned[:, 1])
    assert np.all(equal[:, 1] > 5 * learned[:, 1])
    # and that is what keeps the height: equal priorities give a larger height error
    eq, le = records["equal"]["max_error"], records["bayesian"]["max_error"]
    assert eq["hip_height"] > 2 * le["hip_height"]


def test_sampled_commands_differ_but_stay_within_the_spread(records):
    s, d = records["sampled"], records["bayesian"]
    assert s["failure"] == "" and s["stochastic"]
    assert not np.allclose(s["hip_path"], d["hip_path"])
    assert s["max_error"]["hip_height"] < 0.03
    assert s["max_error"]["left_hand"] < 1e-3


def test_qp_is_bayesian_without_limits(records):
    np.testing.assert_allclose(
        records["qp"]["hip_path"], records["bayesian"]["hip_path"], atol=1e-6
    )


def test_table_lists_every_run(records):
    table = markdown({k: records[k] for k in ("bayesian", "qp", "damped")}, [records["sampled"]])
    for s in ("bayesian", "qp", "damped"):
        assert f"| {s} |" in table
    assert "sampled (1 of 1 runs" in table


def test_malformed_config():
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg("solver.name=simplex"))
    assert e.value.param == "solver.name"
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg("priorities=strict"))
    assert e.value.param == "priorities"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("dt=0"))
    assert e.value.param == "dt"
    with pytest.raises(ShapeError) as e:
        run.check_config(cfg("hands.left_target=[1.0,2.0,3.0]"))
    assert e.value.param == "hands.left_target"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("hip.n_demos=1"))
    assert e.value.param == "hip.n_demos"
