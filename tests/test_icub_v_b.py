"""Sec. V-B on the iCub: each hand's importance over time is learned from demonstrations."""

from __future__ import annotations

import numpy as np
import pytest
from hydra.errors import HydraException
from vb_cells import as_run, assert_refused, compose_cell

from experiments.icub_v_b import EXPERIMENT, run
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError

REACHED = 0.03  # [m] a hand at its own target time with learned priorities (observed 1.5, 2.2 cm)
AWAY = 0.05  # [m] the other hand at that time (observed 13.5, 7.2 cm)
LIMITED = ("limits.kind=damper",)
HQP = ("solver=hqp", "++solver.options.tol=1e-5", *LIMITED)


def cfg(*overrides):
    return compose_cell("icub_v_b", overrides)


@pytest.fixture(scope="module")
def records():
    return {m: run.run(cfg(f"priorities={m}")) for m in ("learned", "equal")}


def test_each_hand_meets_its_target_at_its_own_time(records):
    r = records["learned"]
    assert r["failure"] == ""
    assert r["target_times"] == {"left": 1.0, "right": 2.0}
    e, o = r["error_at_time"], r["other_at_time"]
    assert e["left"] < REACHED and e["right"] < REACHED
    assert o["left"] > AWAY and o["right"] > AWAY  # the other hand yields at that time
    assert r["peak_torque_ratio"] < 1.0
    # the demonstrations are what is tight at each hand's own time, loose elsewhere
    sd, t = r["hand_sd"], np.asarray(r["share_times"])
    for h, other in (("left", "right"), ("right", "left")):
        k = int(np.argmin(np.abs(t - r["target_times"][h])))
        assert sd[h][k] < 0.005 and sd[other][k] > 5 * sd[h][k]


def test_equal_priorities_miss_where_the_learned_ones_meet(records):
    learned, equal = records["learned"]["error_at_time"], records["equal"]["error_at_time"]
    assert records["equal"]["failure"] == ""
    assert max(equal.values()) > AWAY  # at least one hand misses by more than 5 cm
    assert max(equal.values()) > 3 * max(learned.values())


def test_the_learned_share_follows_the_precise_hand(records):
    for mode, factor in (("learned", 2.0),):
        r = records[mode]
        t, sh = np.asarray(r["share_times"]), r["shares"]
        k1 = int(np.argmin(np.abs(t - 1.0)))
        k2 = int(np.argmin(np.abs(t - 2.0)))
        assert sh["left_hand"][k1] > factor * sh["right_hand"][k1]
        assert sh["right_hand"][k2] > factor * sh["left_hand"][k2]
        total = sum(np.asarray(v) for v in sh.values())
        np.testing.assert_allclose(total, 1.0, atol=1e-9)
    # equal priorities: the two hands' shares stay within a factor 1.5 of each other
    sh = records["equal"]["shares"]
    ratio = np.asarray(sh["left_hand"]) / np.asarray(sh["right_hand"])
    assert ratio.max() < 1.5 and ratio.min() > 1 / 1.5


def test_cells_are_the_rows_of_the_table():
    cells = EXPERIMENT.cells(cfg(), [])
    tol = "++solver.options.tol=1e-05"
    for cell in (
        ["solver=bayesian"],
        ["solver=damped"],
        ["solver=nullspace", "order=[left,right]"],
        ["solver=nullspace", "order=[right,left]"],
        ["solver=qp", "limits.kind=damper"],
        ["solver=hqp", "order=[left,right]", "limits.kind=damper", tol],
        ["solver=hqp", "order=[right,left]", "limits.kind=damper", tol],
        ["solver=hqp", "limits.kind=one_step", tol],
        ["priorities=time_average"],
        ["priorities=equal"],
        ["priorities=literal"],
        *(["stochastic=true", f"trial={k}"] for k in range(5)),
    ):
        assert cell in cells, cell
    assert len(cells) == 16
    # a solver that is not chosen takes its extra cells with it
    few = EXPERIMENT.cells(cfg("solvers=[bayesian]", "ablations=[]", "trials=0"), [])
    assert few == [["solver=bayesian"]]


def test_table_lists_every_run(records, tmp_path):
    runs = [as_run(cfg(f"priorities={m}"), r, m) for m, r in records.items()]
    failed = dict(records["learned"], failure="InfeasibleError: made up")
    runs.append(as_run(cfg("priorities=literal"), failed, "failed"))
    EXPERIMENT.report(cfg("frames=false"), runs, tmp_path)
    table = (tmp_path / "icub_v_b.md").read_text()
    assert "| bayesian(form=one_step), learned | 1." in table
    assert "| bayesian(form=one_step), equal | " in table
    assert "| bayesian(form=one_step), literal | failed: InfeasibleError: made up |" in table
    assert (tmp_path / "distance.png").stat().st_size > 0


MALFORMED = [  # (overrides, error, the key it names): the domain checks of run.check
    (["solver.name=simplex"], UnknownNameError, "solver.name"),
    (["priorities=strict"], UnknownNameError, "priorities"),
    (["order=[left,left]"], InvalidInputError, "order"),
    (["hands.right.time=3.0"], InvalidInputError, "hands.right.time"),
    (["hands.left.target=[0.3,0.1]"], ShapeError, "hands.left.target"),
    (
        ["hands.left.knots=[[1.0,0.4,0.1,0.7,0.01],[2.0,0.4,0.1,0.7,0.01]]"],
        InvalidInputError,
        "hands.left.knots",
    ),
    (["solver=qp", "limits.kind=soft"], UnknownNameError, "limits.kind"),
    (["limits.kind=damper"], InvalidInputError, "limits.kind"),  # bayesian: no inequalities
    (
        ["solver=qp", "limits.kind=damper", "limits.margin_deg=0"],
        InvalidInputError,
        "limits.margin_deg",
    ),
    (["limited=[soft]"], UnknownNameError, "limited"),
]


@pytest.mark.parametrize(("overrides", "error", "param"), MALFORMED)
def test_malformed_config(overrides, error, param):
    assert_refused(EXPERIMENT, run.check, cfg(*overrides), error, param)


def test_the_expert_gives_up_on_an_unreachable_target():
    with pytest.raises(InvalidInputError) as e:  # 90 cm in front: the expert refuses every path
        run.run(cfg("hands.left.target=[0.9,0.1,0.8]", "demos.max_redraws=3"))
    assert e.value.param == "hands.left.knots"


@pytest.mark.parametrize("bad", ["robust=maybe", "hands.left.time=soon", "limits.kinds=none"])
def test_types_and_keys_are_the_schemas(bad):
    with pytest.raises(HydraException):
        cfg(bad)


def test_a_fixed_hierarchy_realises_both_commands_in_either_order(records):
    # 6 task rows on 17 joints: the stacked Jacobian keeps full rank, so nullspace realises
    # both hands' commands whatever the order (same path); what it cannot do is let the
    # loose hand yield, and it runs into the shoulder limits (docs/results.md)
    a = run.run(cfg("solver=nullspace"))
    b = run.run(cfg("solver=nullspace", "order=[right,left]"))
    assert a["failure"] == "" and b["failure"] == ""
    for h in run.HANDS:
        np.testing.assert_allclose(a["distance"][h], b["distance"][h], atol=1e-6)
    learned = records["learned"]["error_at_time"]
    assert sum(learned.values()) < sum(a["error_at_time"].values())


def test_damper_limits_keep_a_joint_inside_its_range_less_the_margin():
    # an independent double integrator driven by the most aggressive acceleration the bounds
    # allow (towards the lower end, from rest and from speed) never passes q_min + margin,
    # and the bounds never cross, whatever q and qd
    class Joint:
        q_min, q_max = np.array([-1.0]), np.array([0.5])
        tau_max = np.array([np.inf])

    lim = run.DamperLimits(kp=100.0, margin=0.05, torque=False)
    j = Joint()
    rng = np.random.default_rng(0)
    for _ in range(200):
        j.q, j.qd = rng.uniform(-1.5, 1.0, 1), rng.uniform(-20, 20, 1)
        b = lim(j, 0.0, 0.005)
        assert b.qdd_min[0] < b.qdd_max[0]
    with pytest.raises(InvalidInputError) as e:  # the range is 1.5 rad: margins up to 0.75
        run.DamperLimits(kp=100.0, margin=0.75, torque=False)(j, 0.0, 0.005)
    assert e.value.param == "limits.margin_deg"
    j.q, j.qd = np.array([j.q_max[0] - 0.05]), np.array([0.0])
    assert abs(lim(j, 0.0, 0.005).qdd_max[0]) < 1e-12  # at rest on the margin: no push outwards
    dt = 1e-4
    for qd0 in (0.0, -1.0):
        q, qd, low = np.array([0.3]), np.array([qd0]), np.inf
        for _ in range(int(3.0 / dt)):
            j.q, j.qd = q, qd
            a = lim(j, 0.0, dt).qdd_min
            q, qd = q + qd * dt + 0.5 * a * dt**2, qd + a * dt
            low = min(low, float(q[0]))
        assert low > j.q_min[0] + 0.05 - 1e-3
        assert low < j.q_min[0] + 0.05 + 1e-2  # and it does get there (the bound is not loose)


@pytest.fixture(scope="module")
def limited():
    runs = {
        "qp": run.run(cfg("solver=qp", *LIMITED)),
        "left": run.run(cfg(*HQP)),
        "right": run.run(cfg(*HQP, "order=[right,left]")),
    }
    for r in runs.values():
        assert r["failure"] == ""
    return runs


def test_a_limit_respecting_hierarchy_sacrifices_the_lower_hand(limited, records):
    # hqp with the joint-range and torque limits at level 0: the first hand is met within
    # 1.5 cm (observed 0.69, 1.33), the second missed by more than 3.5 cm (4.24, 4.03);
    # with the same limits qp's learned weights meet both within 2.5 cm (1.55, 1.64), and
    # bayesian (no limits in the solver) within REACHED
    other = {"left": "right", "right": "left"}
    for first in ("left", "right"):
        e = limited[first]["error_at_time"]
        assert limited[first]["order"] == [first, other[first]]
        assert e[first] < 0.015
        assert e[other[first]] > 0.035
        assert e[other[first]] > 2 * limited["qp"]["error_at_time"][other[first]]
    assert max(limited["qp"]["error_at_time"].values()) < 0.025
    assert max(records["learned"]["error_at_time"].values()) < REACHED
    # the limit-aware rows stay (nearly) within the ranges (observed 0.00°, 0.21°, 0.29°
    # past one), the limit-blind learned run is pressed into MuJoCo's limits (1.36°)
    for r in limited.values():
        assert r["past_limit_deg"] < 0.5
    assert records["learned"]["past_limit_deg"] > 1.0


def test_one_step_position_limits_become_infeasible():
    # RobotLimits lets a shoulder reach its limit at speed and then asks for a stop within
    # one 5 ms step: beyond its torque limit, so level 0 is infeasible (t = 0.915 s)
    r = run.run(cfg("solver=hqp", "++solver.options.tol=1e-5", "limits.kind=one_step"))
    assert r["failure"].startswith("InfeasibleError")
    assert "level 0" in r["failure"]
