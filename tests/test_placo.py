"""wbc.control.PlacoController: PlaCo's DynamicsSolver as the peer on the standing iCub.

Checked against wbc's own model (the floating-base dynamics rows, the torques, Pinocchio's
RNEA), in closed loop in MuJoCo (standing, pushed, reaching a primitive's mean path), and
its typed errors."""

from __future__ import annotations

import os
from types import SimpleNamespace

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

pytest.importorskip("placo")

from wbc.control import (
    PlacoComTask,
    PlacoController,
    PlacoPositionTask,
    PlacoPostureTask,
    promp_target,
    simulate,
)
from wbc.control._placo import PLACO_FRICTION_SCALE
from wbc.errors import (
    InvalidInputError,
    ShapeError,
    SolverError,
    UnknownNameError,
)
from wbc.promp import ProMP
from wbc.robots import ContactSet, PointContact, get_robot

SOLES = ("l_sole", "r_sole")
DT = 0.004  # [s]


@pytest.fixture(scope="module")
def icub():
    return get_robot("icub_standing")


def _contacts(robot, mu=0.8, extra=()):
    base = ContactSet.from_robot(robot, SOLES, mu=mu)
    return ContactSet([*base.contacts, *extra], kp=100.0, kd=20.0)


def _tasks(robot, com=True):
    """The hand-set weights of the standing tests: the CoM (weight 100) above the posture
    (weight 1), both kp 100 and critically damped: the precisions (1 / cov) of the
    ``WholeBodyController`` tests' task set."""
    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    tasks = [PlacoPostureTask("posture", q0[7:], weight=1.0, kp=100.0)]
    if com:
        tasks.insert(0, PlacoComTask("com", model.com(), weight=100.0, kp=100.0))
    return tasks


def _moving_state(robot, seed=0):
    rng = np.random.default_rng(seed)
    q = robot.q_home.copy()
    q[7:] += rng.uniform(-0.05, 0.05, q.size - 7)
    qd = 0.1 * rng.standard_normal(robot.model.nv)
    return q, qd


def _touching(roll) -> set[str]:
    out = set()
    for a, b in roll.contact_pairs():
        out |= {a, b} - {"world"}
    return out


def test_contacts_mapped(icub):
    """Each sole's four corners become one planar contact of the sole's size (155 × 60 mm)
    on a frame at the corners' centre with the sole's axes (z up at home); a hand point
    becomes a point contact; PlaCo's pyramid is μ/√2 (inscribed in the exact cone)."""
    hand = PointContact("l_gripper", mu=0.6)
    ctrl = PlacoController(icub, _tasks(icub), contacts=_contacts(icub, extra=(hand,)), dt=DT)
    assert ctrl.contact_kinds == ("planar", "planar", "point")
    model = icub.model
    model.update(icub.q_home, np.zeros(model.nv))
    pr = ctrl.robot_wrapper
    for sole, g, (_, c, _, _) in zip(SOLES, ctrl._planar, ctrl._contact_objs, strict=False):
        assert (c.length, c.width) == pytest.approx((0.155, 0.06), abs=1e-12)
        assert c.mu == pytest.approx(0.8 / np.sqrt(2.0), rel=1e-12)
        T = pr.get_T_world_frame(g.frame)
        corners = np.array([model.frame_position(ctrl.contacts.frames[i]) for i in g.points])
        np.testing.assert_allclose(T[:3, 3], corners.mean(axis=0), atol=1e-12)
        R = model.frame_rotation(sole)  # the rectangle's axes are the sole's (x up to sign)
        np.testing.assert_allclose(T[:3, 2], R[:, 2], atol=1e-12)
        assert abs(T[:3, 0] @ R[:, 0]) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-5)
    point = ctrl._contact_objs[2][1]
    assert point.mu == pytest.approx(0.6 * PLACO_FRICTION_SCALE, rel=1e-12)
    np.testing.assert_allclose(np.asarray(point.R_world_surface)[:, 2], [0, 0, 1], atol=1e-15)


def test_placo_and_wbc_agree_on_the_model(icub):
    """On one moving state with both soles and a hand in support, PlaCo's (q̈, wrenches)
    satisfy wbc's floating-base dynamics rows M_u q̈ + h_u = J_{c,u}ᵀ f (the wrenches spread
    onto the ContactSet's points), PlaCo's torques are wbc's τ = M_a q̈ + h_a − J_{c,a}ᵀ f,
    and the whole equation holds by Pinocchio's RNEA; PlaCo's M, h, CoM are wbc's. At rest
    (anchored where they are) the contact rows J_c q̈ = −J̇_c q̇ hold at all nine points."""
    hand = PointContact("l_gripper", mu=0.8)
    contacts = _contacts(icub, extra=(hand,))
    ctrl = PlacoController(icub, _tasks(icub), contacts=contacts, dt=DT)
    model = icub.model
    q, qd = _moving_state(icub)
    qdd, tau, sol = ctrl.step(0.0, q, qd)
    pr = ctrl.robot_wrapper
    model.update(q, qd)
    np.testing.assert_allclose(pr.mass_matrix(), model.mass_matrix(), atol=1e-12)
    np.testing.assert_allclose(pr.non_linear_effects(), model.nonlinear_effects(), atol=1e-10)
    np.testing.assert_allclose(pr.com_world(), model.com(), atol=1e-14)
    rows = contacts.rows(model)
    f = sol.info["forces"].reshape(-1)
    x = np.concatenate((qdd, f))
    scale = np.abs(rows.b_dyn).max()
    assert scale > 100.0  # the weight is in these rows
    np.testing.assert_allclose(rows.A_dyn @ x, rows.b_dyn, atol=1e-10 * scale)
    np.testing.assert_allclose(rows.tau_A @ x + rows.tau_b, tau, atol=1e-10 * scale)
    gen = model.selection.T @ tau + rows.J.T @ f
    np.testing.assert_allclose(model.inverse_dynamics(qdd), gen, atol=1e-10 * scale)
    # the spread keeps each wrench: Σ corner forces = the planar contact's force
    W = sol.info["wrenches"]
    for j, g in enumerate(ctrl._planar):
        np.testing.assert_allclose(sol.info["forces"][g.points].sum(axis=0), W[j, :3], atol=1e-9)
    np.testing.assert_allclose(sol.info["forces"][8], W[2, :3])
    assert W[:2, 2].min() > 50.0 and W[2, 2] >= 0.0
    # at rest
    ctrl.reset()
    qdd, _, _ = ctrl.step(0.0, icub.q_home, np.zeros(model.nv))
    model.update(icub.q_home, np.zeros(model.nv))
    rows = contacts.rows(model)
    np.testing.assert_allclose(rows.J @ qdd, -rows.drift, atol=1e-9)


@pytest.mark.parametrize("com", [False, True], ids=["posture", "posture+com"])
def test_stands_five_seconds(icub, com):
    """A posture task (+ the CoM) under PlaCo, 5 s in MuJoCo: the base drops < 10 cm (the
    issue's fall criterion; measured ≈ 0.1 mm), moves < 1 cm, the joints stay within 0.05
    rad of home, only the soles touch the floor, the commanded forces hold the weight."""
    ctrl = PlacoController(icub, _tasks(icub, com=com), contacts=_contacts(icub), dt=DT)
    roll = simulate(icub, ctrl, 5.0, record=("contacts",))
    q0 = icub.q_home
    assert q0[2] - roll.q[:, 2].min() < 0.10
    assert np.abs(roll.q[:, :3] - q0[:3]).max() < 0.01
    assert np.abs(roll.joint_q - q0[7:]).max() < 0.05
    assert _touching(roll) == {"l_sole", "r_sole"}
    weight = icub.model.total_mass * 9.81
    np.testing.assert_allclose(roll.forces[-1].sum(axis=0), [0, 0, weight], atol=0.02 * weight)
    assert roll.n_cone_violations == 0 == ctrl.n_cone_violations


def test_forces_in_the_cones_when_pushed(icub):
    """A 40 N sideways push on the hip on a floor of μ = 0.3: at every tick each planar
    contact's force pushes (f_n ≥ 0) and lies in the exact cone about the sole's normal
    (PlaCo's contact model), its centre of pressure inside the sole; PlaCo's friction rows
    bind (some contact within 1 % of μ' f_n), and the robot stays up. Against the floor's
    normal (the controller's ``cone_margin``, checked by hand) a force leaves the cone only
    where a sole has tilted (measured: 1 tick of 250, by 7.5 mN, the unloaded right sole
    tilted by up to 1.9°). The right sole unloads
    (f_n = 0) and PlaCo commands a yaw moment on it all the same (it does not bound m_z;
    measured 0.69 N m), which four point contacts in their cones could not give."""
    mu = 0.3
    ctrl = PlacoController(icub, _tasks(icub), contacts=_contacts(icub, mu=mu), dt=DT)
    plant = icub.plant(DT)
    body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "root_link")
    tight = yaw = 0.0
    flagged = 0
    for k in range(250):
        t = k * DT
        plant.data.xfrc_applied[body, 1] = 40.0 if 0.2 <= t < 0.35 else 0.0
        _, tau, sol = ctrl.step(t, plant.q, plant.qd)
        W = sol.info["wrenches"]
        for j, g in enumerate(ctrl._planar):
            F = W[j, :3]
            R = ctrl.robot_wrapper.get_T_world_frame(g.frame)[:3, :3]
            f_loc, m_loc = R.T @ F, R.T @ W[j, 3:]
            tol = 1e-9 * (1.0 + np.abs(W[j]).max())
            # PlaCo's cone is about the sole's normal: exact there
            assert f_loc[2] >= -tol
            assert mu * f_loc[2] - np.linalg.norm(f_loc[:2]) >= -tol
            # against the floor's normal (the ContactSet's, what the controller reports)
            by_hand = mu * F[2] - np.linalg.norm(F[:2])
            np.testing.assert_allclose(sol.info["cone_margin"][j], by_hand, atol=1e-9)
            assert by_hand >= -0.01
            flagged += by_hand < -1e-6
            # the centre of pressure (−m_y, m_x) / f_z inside the sole, as PlaCo's rows say it
            tol = 1e-9 * (1.0 + np.abs(W[j]).max())
            assert abs(m_loc[1]) <= g.length / 2 * f_loc[2] + tol
            assert abs(m_loc[0]) <= g.width / 2 * f_loc[2] + tol
            if f_loc[2] > 1e-6:
                tight = max(tight, np.abs(f_loc[:2]).max() / (PLACO_FRICTION_SCALE * mu * f_loc[2]))
            else:  # an unloaded sole: PlaCo still lets it twist (m_z is not bounded)
                yaw = max(yaw, abs(m_loc[2]))
        plant.step(tau)
    assert tight > 0.99
    assert flagged == ctrl.n_cone_violations <= 5
    assert yaw > 0.1  # [N m] with f_n = 0: what four point contacts could not give
    assert icub.q_home[2] - plant.q[2] < 0.02


def test_tracks_a_primitive_mean_path(icub):
    """The right hand follows the mean path of a ProMP (fitted to three noisy straight
    demonstrations, 5 cm forward and 5 cm up in 1 s) under PlaCo, standing, its weight 1000
    beside the CoM's 100 and the posture's 1: the error to the end point shrinks from 7.1 cm
    to < 2 mm (measured 1.2 mm at 2 s), the hand within 2.5 mm of the mean path all along
    (measured 1.7 mm), the base stays up and the soles alone touch. (With weight 10 the
    posture holds the hand 4.6 cm short: the weights are the user's to tune.)"""
    model = icub.model
    q0 = icub.q_home
    model.update(q0, np.zeros(model.nv))
    p0 = model.frame_position("r_gripper").copy()
    goal = p0 + np.array([0.05, 0.0, 0.05])
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 101)
    s = 3 * t**2 - 2 * t**3
    demos = [(t, p0 + s[:, None] * (goal - p0) + 1e-3 * rng.standard_normal(3)) for _ in range(3)]
    promp = ProMP.fit(demos, n_basis=10)
    target = promp_target(promp)
    tasks = [
        PlacoComTask("com", model.com(), weight=100.0, kp=100.0),
        PlacoPositionTask("reach", "r_gripper", target, weight=1000.0, kp=100.0),
        PlacoPostureTask("posture", q0[7:], weight=1.0, kp=100.0),
    ]
    ctrl = PlacoController(icub, tasks, contacts=_contacts(icub), dt=DT)
    roll = simulate(icub, ctrl, 2.0, record=("tasks", "contacts"))
    err = np.linalg.norm(roll.task_positions["reach"] - goal, axis=1)
    assert err[0] > 0.065
    assert err[125] < err[0] and err[250] < err[125] and err[-1] < 0.002
    path = np.array([target(k * DT)[0] for k in range(roll.n_ticks)])
    assert np.linalg.norm(roll.task_positions["reach"] - path, axis=1).max() < 0.0025
    assert q0[2] - roll.q[:, 2].min() < 0.01
    assert _touching(roll) == {"l_sole", "r_sole"}


def test_promp_target_is_the_mean_path():
    """``promp_target``: the ProMP's mean position, velocity and acceleration at the phase
    time; the velocity is the derivative of the position (central differences); before the
    start and after the end it holds the end points at rest."""
    t = np.linspace(0.0, 2.0, 81)
    demos = [(t, np.column_stack((np.sin(t), t**2))) for _ in range(2)]
    promp = ProMP.fit(demos, n_basis=12)
    target = promp_target(promp, t_start=1.0)
    x, xd, xdd = target(2.0)
    mean, _ = promp.marginal(1.0, (0, 1, 2))
    np.testing.assert_allclose(np.concatenate((x, xd, xdd)), mean, rtol=1e-12)
    np.testing.assert_allclose(x, promp.mean(1.0)[:2], rtol=1e-12)
    h = 1e-5
    fd = (target(2.0 + h)[0] - target(2.0 - h)[0]) / (2 * h)
    np.testing.assert_allclose(xd, fd, rtol=1e-6)
    before, after = target(0.0), target(10.0)
    np.testing.assert_allclose(before[0], promp.mean(0.0)[:2], rtol=1e-12)
    np.testing.assert_allclose(after[0], promp.mean(2.0)[:2], rtol=1e-12)
    for part in (*before[1:], *after[1:]):
        np.testing.assert_array_equal(part, 0.0)


def test_failed_solves_are_solver_errors(icub):
    """A PlaCo answer is checked before it is used: no solution (PlaCo's QPError: status
    "infeasible"), a non-finite answer, or torque left on the unactuated base ("inaccurate")
    raise a SolverError with the time. (PlaCo's QP with free q̈ and soft tasks stays
    feasible on this robot even with 1 N m torque limits, so the failures are staged by
    replacing the solver's answer.)"""
    ctrl = PlacoController(icub, _tasks(icub), contacts=_contacts(icub), dt=DT)
    real = ctrl._solver_obj
    state = (icub.q_home, np.zeros(icub.model.nv))
    good = real.solve(False)
    nv = icub.model.nv

    class Staged:
        def __init__(self, **fields):
            self.res = SimpleNamespace(
                success=True, qdd=np.array(good.qdd), tau=np.array(good.tau), **fields
            )

        def solve(self, integrate):
            return self.res

    cases = {
        "infeasible": Staged(),
        "non-finite": Staged(),
        "inaccurate": Staged(),
    }
    cases["infeasible"].res.success = False
    cases["non-finite"].res.qdd = np.full(nv, np.nan)
    cases["inaccurate"].res.tau[2] = 1.0  # [N] on the base
    for status, staged in cases.items():
        ctrl._solver_obj = staged
        with pytest.raises(SolverError) as exc:
            ctrl.step(0.5, *state)
        assert exc.value.status == status and "t = 0.5 s" in str(exc.value)
    ctrl._solver_obj = real
    ctrl.step(0.5, *state)  # the real one answers


def test_bad_input(icub):
    contacts = _contacts(icub)
    tasks = _tasks(icub)

    def make(robot=icub, tasks=tasks, **kw):
        kw.setdefault("contacts", contacts)
        kw.setdefault("dt", DT)
        return PlacoController(robot, tasks, **kw)

    cases = [
        ("robot", dict(robot=get_robot("panda"))),
        ("contacts", dict(contacts=[PointContact("l_gripper")])),
        ("tasks", dict(tasks=3)),
        ("tasks[0]", dict(tasks=["posture"])),
        ("tasks[1]", dict(tasks=[tasks[0], PlacoComTask("com", [0.0, 0.0, 0.5])])),
        ("dt", dict(dt=0.0)),
        ("tau_max", dict(tau_max=0.0)),
        ("torque_cost", dict(torque_cost=-1.0)),
        ("torque_limits", dict(torque_limits="no")),
        ("urdf", dict(urdf="<robot/>")),
    ]
    for param, kw in cases:
        with pytest.raises(InvalidInputError) as exc:
            make(**kw)
        assert exc.value.param == param, (param, kw)
    with pytest.raises(ShapeError) as exc:
        make(tau_max=np.ones(3))
    assert exc.value.param == "tau_max"
    with pytest.raises(ShapeError) as exc:
        make(tasks=[PlacoPostureTask("posture", np.zeros(5))])
    assert exc.value.param == "posture.target"
    with pytest.raises(ShapeError) as exc:
        PlacoPositionTask("reach", "r_gripper", lambda t: np.zeros(2))
    assert exc.value.param == "reach.target"
    with pytest.raises(UnknownNameError):
        make(tasks=[PlacoPositionTask("reach", "no_such_frame", np.zeros(3))])
    for name, kw in (("weight", dict(weight=0.0)), ("kp", dict(kp=-1.0)), ("kd", dict(kd=np.nan))):
        with pytest.raises(InvalidInputError) as exc:
            PlacoComTask("com", np.zeros(3), **kw)
        assert exc.value.param == name
    # contacts PlaCo cannot take: two corners of a sole, a lifted normal-force bound, the
    # G1's feet (trapezoids, not rectangles)
    two = ContactSet([PointContact(f) for f in contacts.frames[:2]])
    lifted = ContactSet([*contacts.contacts, PointContact("l_gripper", f_min=1.0)])
    for bad in (two, lifted):
        with pytest.raises(InvalidInputError) as exc:
            make(contacts=bad)
        assert exc.value.param == "contacts"
    g1 = get_robot("g1")
    with pytest.raises(InvalidInputError, match="rectangle") as exc:
        PlacoController(
            g1, [], contacts=ContactSet.from_robot(g1, ("left_foot", "right_foot")), dt=DT
        )
    assert exc.value.param == "contacts"
    ctrl = make()
    q = icub.q_home.copy()
    q[3:7] *= 2.0
    with pytest.raises(InvalidInputError) as exc:
        ctrl.step(0.0, q, np.zeros(icub.model.nv))
    assert exc.value.param == "q"
    with pytest.raises(ShapeError):
        ctrl.step(0.0, icub.q_home[:-1], np.zeros(icub.model.nv))
