"""The standing V-D (experiments/v_d) and the contact switching it needs
(WholeBodyController.set_active): a controller with inactive contacts against one built
without them, the CoM margin against the closed form of a rectangle, one short reproduction
with and without support at the same target, and the summary rows."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from experiments.v_d import report, reproduce, scene
from wbc.control import WholeBodyController
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.robots import ContactSet, PointContact, get_robot
from wbc.solvers import available_solvers
from wbc.tasks import Attractor, DefaultPrior, Posture

DT = 0.004
FEET = reproduce.FEET
SOLVERS = [s for s in ("bayesian", "qp") if s in available_solvers()]


@pytest.fixture(scope="module")
def icub():
    return get_robot("icub_standing")


def _moving(robot, seed=0):
    rng = np.random.default_rng(seed)
    q = robot.q_home.copy()
    q[7:] += rng.uniform(-0.03, 0.03, q.size - 7)
    return q, 0.05 * rng.standard_normal(robot.model.nv)


def _controller(robot, solver, frames, active=None, anchors=None):
    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    contacts = ContactSet([PointContact(f, 0.8) for f in frames], kp=100.0, kd=20.0)
    contacts.hold(model, anchors)
    left = model.frame_position("l_gripper") + [0.05, 0.0, -0.05]
    tasks = [
        Attractor("left", "l_gripper", left, kp=50.0, cov=1e-2),
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    prior = DefaultPrior(kd=0.0, sigma=10.0)
    return WholeBodyController(model, prior, tasks, solver, contacts=contacts, dt=DT, active=active)


@pytest.mark.parametrize("solver", SOLVERS)
def test_inactive_contact_is_the_controller_without_it(icub, solver):
    """Feet + a hand point with the hand inactive gives the q̈, τ and foot forces of a
    controller built with the feet only (the hand's force exactly 0, its friction rows gone);
    switched on, the q̈, τ and forces of a controller built with all nine active."""
    q, qd = _moving(icub)
    model = icub.model
    model.update(icub.q_home, np.zeros(model.nv))
    frames = (*FEET, "l_gripper")
    anchors = np.array([model.frame_position(f) for f in frames])
    feet_only = _controller(icub, solver, FEET, anchors=anchors[:8])
    switching = _controller(icub, solver, frames, active=FEET, anchors=anchors)
    assert switching.active == FEET
    np.testing.assert_allclose(switching.f_static[:24], feet_only.f_static)
    np.testing.assert_array_equal(switching.f_static[24:], 0.0)
    a = feet_only.step(0.1, q, qd)
    b = switching.step(0.1, q, qd)
    scale = np.abs(a.tau).max()
    np.testing.assert_allclose(b.qdd, a.qdd, atol=1e-7 * max(1.0, np.abs(a.qdd).max()))
    np.testing.assert_allclose(b.tau, a.tau, atol=1e-7 * scale)
    np.testing.assert_allclose(b.solution.info["forces"][:8], a.solution.info["forces"], atol=1e-6)
    np.testing.assert_allclose(b.solution.info["forces"][8], 0.0, atol=1e-9)
    if switching.mode == "limits":  # the hand's pyramid and normal-force rows are left out
        p_feet = feet_only.problem(0.1, q, qd)
        p_sw = switching.problem(0.1, q, qd)
        n_tau = p_feet.limits.G.shape[0] - 8 * 5
        assert p_sw.limits.G.shape[0] == 8 * 5 + n_tau
    # switched on: the hand's anchor is where it is at the next tick
    switching.set_active(frames)
    all_on = _controller(icub, solver, frames, anchors=anchors)
    model.update(q, qd)
    anchors_now = anchors.copy()
    anchors_now[8] = model.frame_position("l_gripper")
    all_on.contacts.hold(model, anchors_now)
    c = all_on.step(0.2, q, qd)
    d = switching.step(0.2, q, qd)
    np.testing.assert_allclose(switching.contacts.anchors, anchors_now, atol=1e-12)
    np.testing.assert_allclose(d.qdd, c.qdd, atol=1e-7 * max(1.0, np.abs(c.qdd).max()))
    np.testing.assert_allclose(d.solution.info["forces"], c.solution.info["forces"], atol=1e-6)
    assert abs(d.solution.info["forces"][8, 2]) > 1e-3  # the hand now carries a force


def test_set_active_bad_input(icub):
    ctrl = _controller(icub, "qp", (*FEET, "l_gripper"), active=FEET)
    with pytest.raises(UnknownNameError) as exc:
        ctrl.set_active(("nowhere",))
    assert exc.value.param == "frames"
    with pytest.raises(InvalidInputError):
        ctrl.set_active(())
    with pytest.raises(InvalidInputError):
        ctrl.set_active("l_gripper")
    with pytest.raises(UnknownNameError) as exc:
        _controller(icub, "qp", FEET, active=("l_gripper",))
    assert exc.value.param == "active"


def test_polygon_margin_of_a_rectangle():
    """The signed margin against the closed form for the rectangle [0, 2] x [0, 1]: inside
    the distance to the nearest side, outside minus the distance to the rectangle."""
    rect = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [1, 0], [1, 1]], dtype=float)  # + edge pts
    rng = np.random.default_rng(0)
    for p in rng.uniform(-1.0, 3.0, (200, 2)):
        dx = max(-p[0], 0.0, p[0] - 2.0)
        dy = max(-p[1], 0.0, p[1] - 1.0)
        outside = np.hypot(dx, dy)
        expect = -outside if outside > 0 else min(p[0], 2 - p[0], p[1], 1 - p[1])
        assert reproduce.polygon_margin(p, rect) == pytest.approx(expect, abs=1e-12)
    assert len(reproduce.convex_hull(rect)) == 4


@pytest.fixture(scope="module")
def pair():
    """One reproduction with support and one without, at the same target (short settle)."""
    out = {}
    for support in (True, False):
        cfg = reproduce.default_config(support=support, settle=0.2, contact="blue")
        out[support] = reproduce.reproduce(cfg)
    return out


def test_support_holds_and_no_support_falls(pair):
    """With the left hand's support the robot does not fall, the hand is on the table at the
    end carrying a real load (MuJoCo's force close to the commanded one); the same reach
    without support falls, or at least takes the centre of mass out of the feet's polygon."""
    sup, free = pair[True], pair[False]
    assert not sup["fall"] and not sup["failure"], sup["fall_reason"]
    assert sup["contact_at_end"] and sup["switched_at_s"] is not None
    assert sup["support_force_n"] > 10.0
    assert sup["support_force_cmd_n"] == pytest.approx(sup["support_force_n"], rel=0.3)
    assert sup["left_error_cm"] < 6.0
    assert free["fall"] or free["com_margin_feet_min_cm"] < 0.0
    assert free["com_margin_feet_min_cm"] < sup["com_margin_feet_min_cm"]


@dataclass(frozen=True)
class _Run:
    config: dict
    record: dict
    overrides: tuple
    folder: Path
    seconds: float = 0.0
    reused: bool = False


def test_summary_rows_fit_the_schema(pair, tmp_path):
    runs = [
        _Run(
            {"seed": 0},
            json.loads(json.dumps(r, default=lambda a: np.asarray(a).tolist())),
            (),
            tmp_path,
        )
        for r in pair.values()
    ]
    paths = report.report(reproduce.default_config(), runs, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    rows = summary.get("rows") or summary["data"]["rows"]
    assert len(rows) == 2 and {r["support"] for r in rows} == {True, False}
    keys = {
        "contact": str,
        "object": str,
        "method": str,
        "support": bool,
        "fall_rate": float,
        "n_reproductions": int,
        "right_error_cm_mean": float,
    }
    for r in rows:
        for k, t in keys.items():
            assert isinstance(r[k], t), (k, r[k])
        assert 0.0 <= r["fall_rate"] <= 1.0 and r["n_reproductions"] == 1
        if r["support"]:
            assert isinstance(r["left_error_cm_mean"], float)
            assert r["contact_at_end_rate"] == 1.0
        else:
            assert r["left_error_cm_mean"] is None and r["contact"] == "none"
    assert all(Path(p).exists() for p in paths)


def test_cells():
    cfg = reproduce.default_config(n_reproductions=2)
    cells = report.cells(cfg, [])
    assert len(cells) == (len(scene.CONTACTS) + 1) * len(scene.OBJECTS) * 2
    assert len({tuple(c) for c in cells}) == len(cells)
    assert sum("support=false" in c for c in cells) == len(scene.OBJECTS) * 2


def test_damper_bounds_are_consistent_and_keep_a_joint_inside():
    """The velocity-damper bounds: lo <= hi for any state (inside, at, far beyond a limit), and
    a double integrator pushed against a limit at full speed under them stays inside the
    shrunk range and comes to rest at its edge (the closed form: q_max - margin), where the
    one-step form of wbc.solvers.joint_limits asks for a stop of q̇ / dt in the last step."""
    from experiments.v_d.limits import damper_velocity_bounds
    from wbc.solvers import joint_limits

    rng = np.random.default_rng(0)
    q_min, q_max, vmax = np.full(200, -0.4), np.full(200, 0.4), np.full(200, 3.0)
    q = rng.uniform(-2.0, 2.0, 200)
    lo, hi = damper_velocity_bounds(q, 0 * q, q_min, q_max, vmax, horizon=0.1, margin=0.02)
    assert np.all(lo <= hi) and np.all(np.abs(lo) <= vmax) and np.all(np.abs(hi) <= vmax)
    far = q > 0.4 + 0.3 + 0.02  # beyond q_max by more than vmax * horizon
    assert np.allclose(hi[far], -3.0) and np.allclose(lo[far], -3.0)
    dt, x, v, peak = 0.004, np.zeros(1), np.full(1, 2.5), 0.0
    for _ in range(500):
        lo, hi = damper_velocity_bounds(x, v, [-0.4], [0.4], [3.0], horizon=0.1, margin=0.02)
        a = np.clip(1e3, (lo - v) / dt, (hi - v) / dt)  # push up as hard as allowed
        x, v = x + v * dt + 0.5 * a * dt**2, v + a * dt
        peak = max(peak, float(x[0]))
    assert peak <= 0.38 + 1e-12 and x[0] == pytest.approx(0.38, abs=1e-3)
    one = joint_limits([0.396], [2.5], dt, q_min=[-0.4], q_max=[0.4])
    assert one.qdd_max[0] < -2.5 / dt  # the one-step form: stop within a step


def test_limit_form_checked():
    with pytest.raises(InvalidInputError, match=r"limits\.form"):
        reproduce.check(reproduce.default_config(**{"limits.form": "soft"}))


def test_limit_damper_task_targets_the_bound_it_passes():
    """LimitDamper: a joint between its damper bounds has no say (the idle variance, zero
    mean); one past a bound is sent back onto it in one step, (v - q̇) / dt, with ``cov``."""
    from experiments.v_d.limits import LimitDamper, damper_velocity_bounds

    lim = dict(q_min=[-1.0, -1.0, -1.0], q_max=[1.0, 1.0, 1.0], qd_max=[5.0, 5.0, 5.0])
    task = LimitDamper("lim", ["a", "b", "c"], dt=0.004, horizon=0.1, margin=0.02, cov=1e-4, **lim)
    x, xd = np.array([0.0, 0.95, -0.97]), np.array([0.5, 0.5, -0.3])
    g = task.compute_target(0.0, x, xd)
    lo, hi = damper_velocity_bounds(x, xd, *lim.values(), horizon=0.1, margin=0.02)
    assert hi[1] == pytest.approx(0.3) and lo[2] == pytest.approx(-0.1)
    assert g.mean[0] == 0.0 and g.cov[0, 0] == 1e8
    assert g.mean[1] == pytest.approx((0.3 - 0.5) / 0.004) and g.cov[1, 1] == 1e-4
    assert g.mean[2] == pytest.approx((-0.1 + 0.3) / 0.004) and g.cov[2, 2] == 1e-4
    with pytest.raises(InvalidInputError, match="q_max"):
        LimitDamper(
            "lim", ["a"], [0.0], [1.0, 2.0], [1.0], dt=0.004, horizon=0.1, margin=0.0, cov=1.0
        )


def test_nearest_inside_a_rectangle():
    """The nearest point of the shrunk rectangle [0, 2] x [0, 1] (margin 0.1) in closed form:
    the point clipped to [0.1, 1.9] x [0.1, 0.9]."""
    from experiments.v_d.balance import nearest_inside

    rect = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    rng = np.random.default_rng(3)
    for p in rng.uniform(-1.0, 3.0, (200, 2)):
        expect = np.clip(p, [0.1, 0.1], [1.9, 0.9])
        assert nearest_inside(p, rect, 0.1) == pytest.approx(expect, abs=1e-8)
    with pytest.raises(InvalidInputError, match="margin"):
        nearest_inside([0.0, 0.0], rect, 0.6)


def test_balance_task_pulls_only_when_the_capture_point_leaves():
    """SupportBalance on the standing iCub at rest (capture point = centre of mass): no say
    with the feet's polygon around it; given a polygon behind it, a pull of kp (p - xi)
    towards the polygon's nearest shrunk point, with its variance."""
    from experiments.v_d.balance import SupportBalance, nearest_inside

    robot = scene.robot(())
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    feet = lambda m: np.array([m.frame_position(f)[:2] for f in FEET])  # noqa: E731
    task = SupportBalance("balance", feet, kp=10.0, cov=1e-2, margin=0.02)
    term = task.compute_term(model, 0.0)
    assert np.allclose(term.target.mean, 0.0) and np.allclose(np.diag(term.target.cov), 1e8)
    behind = lambda m: feet(m) - [0.3, 0.0]  # noqa: E731
    task = SupportBalance("balance", behind, kp=10.0, cov=1e-2, margin=0.02)
    term = task.compute_term(model, 0.0)
    c = model.com()[:2]
    p = nearest_inside(c, behind(model), 0.02)
    assert term.target.mean == pytest.approx(10.0 * (p - c))
    assert term.target.mean[0] < 0 and np.allclose(np.diag(term.target.cov), 1e-2)
    assert task.n_binding == 1
