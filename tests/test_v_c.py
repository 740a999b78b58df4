"""Sec. V-C in a reduced form: prioritised hand primitives beat per-combination ones."""

from __future__ import annotations

import numpy as np
import pytest

from experiments._common import compose_config
from experiments.v_c import run
from experiments.v_c.__main__ import stats
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError


def cfg(*overrides):
    return compose_config("v_c", list(overrides))


@pytest.fixture(scope="module")
def records():
    """One trial, 5 demonstrations per combination, all nine combinations."""
    return run.trial(cfg("n_demos=[5]", "n_trials=1", "dt=0.01"), 0)


def test_prioritisation_beats_per_combination_primitives_at_5_demos(records):
    assert len(records) == 2 * 9 and not any(r["failure"] for r in records)
    rows = {r["method"]: r for r in stats(records)}
    ours, base = rows["prioritised"], rows["per_combination"]
    assert ours["score_mean"] > base["score_mean"]
    assert ours["score_median_combination"] > base["score_median_combination"]
    assert ours["rms_hand_error_m"] < 0.25  # both hands near their true end-points (≈ 0.16)
    for r in records:  # the right hand ends on the +x side, the left on the -x side
        if r["method"] == "prioritised":
            assert r["final"][0][0] < 0 < r["final"][1][0]


def test_demonstrations_reach_noisy_end_points():
    from wbc.robots import get_robot

    c = cfg()
    robot = get_robot("planar_two_arm")
    pool = run.demonstrations(c, robot, np.random.default_rng(0), 2)
    assert set(pool) == set(run.combinations(c)) and len(pool) == 9
    tg = run.targets(c)
    for (i, j), ds in pool.items():
        for d in ds:
            assert np.linalg.norm(d["left_hand"][-1] - tg["left_hand"][i]) < 0.5
            assert np.linalg.norm(d["right_hand"][-1] - tg["right_hand"][j]) < 0.5
            np.testing.assert_allclose(d["q"][0], robot.q_home, atol=1e-4)


def test_malformed_config():
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("n_demos=[1]"))
    assert e.value.param == "n_demos"
    with pytest.raises(ShapeError) as e:
        run.check_config(cfg("targets.left=[[1.0,2.0,3.0]]"))
    assert e.value.param == "targets.left"
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg("solver.name=simplex"))
    assert e.value.param == "solver.name"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("n_trials=0"))
    assert e.value.param == "n_trials"
