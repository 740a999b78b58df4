"""Sec. V-B on the iCub: each hand reaches its target at its own time (time-varying importance)."""

from __future__ import annotations

import numpy as np
import pytest

from experiments._common import compose_config
from experiments.icub_v_b import run
from experiments.icub_v_b.__main__ import markdown
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError

REACHED = 0.01  # [m] a hand at its own target time (observed 1.3 mm, 1.1 mm)
AWAY = 0.05  # [m] the other hand at that time (observed 13 cm, 18 cm)


def cfg(*overrides):
    return compose_config("icub_v_b", list(overrides))


@pytest.fixture(scope="module")
def bayesian():
    return run.run(cfg("solver=bayesian"), quiet=True)


def test_each_hand_reaches_its_target_at_its_own_time(bayesian):
    r = bayesian
    assert r["failure"] == ""
    assert r["target_times"] == {"left": 1.0, "right": 2.0}
    e, o = r["error_at_time"], r["other_at_time"]
    assert e["left"] < REACHED and e["right"] < REACHED
    # at t1 the right hand is not yet at its target; at t2 the left hand has left its own
    assert o["left"] > AWAY and o["right"] > AWAY
    # and the right hand is not there before its importance rises (t < t2 - lead - ramp)
    t, d = np.asarray(r["times"]), r["distance"]
    assert d["right"][t < 1.2].min() > AWAY
    # the left hand leaves after its window: far from its target at the end
    assert d["left"][-1] > AWAY
    # within the torque limits, torso moving (the hip is the fixed base)
    assert r["peak_torque_ratio"] < 1.0
    assert max(r["torso_max_dq_deg"].values()) > 1.0


def test_the_schedule_is_what_separates_the_hands():
    # both attractors always tight: the right hand is at its target at t1 already
    r = run.run(cfg("solver=bayesian", "importance.loose=1e-4"), quiet=True)
    assert r["failure"] == ""
    assert r["error_at_time"]["left"] < REACHED and r["other_at_time"]["left"] < REACHED


def test_importance_schedule():
    cov = run.importance(1.0, cfg().importance)  # tight on [0.4, 1.2], ramps of 0.2 s
    for t in (0.4, 1.0, 1.2):
        assert cov(t) == pytest.approx(1e-4)
    for t in (0.0, 0.2, 1.4, 3.0):
        assert cov(t) == pytest.approx(1e2)
    assert cov(0.3) == pytest.approx(1e-1)  # log-linear: halfway in log10


def test_table_lists_the_solver(bayesian):
    assert "| bayesian | 0." in markdown({"bayesian": bayesian})


def test_malformed_config():
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg("solver.name=simplex"))
    assert e.value.param == "solver.name"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("importance.tight=1e3"))
    assert e.value.param == "importance.tight"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg("hands.right.time=3.0"))
    assert e.value.param == "hands.right.time"
    with pytest.raises(ShapeError) as e:
        run.check_config(cfg("hands.left.target=[0.3,0.1]"))
    assert e.value.param == "hands.left.target"
    with pytest.raises(InvalidInputError) as e:  # 90 cm in front: out of reach
        run.run(cfg("hands.left.target=[0.9,0.1,0.8]"), quiet=True)
    assert e.value.param == "hands.left.target"
