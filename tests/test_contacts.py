"""wbc.robots.ContactSet: the whole-body rows over x = (q̈, f), against MuJoCo and by
construction (finite differences, the exact friction cone, a second formulation)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math

import numpy as np
import pytest

from wbc.errors import InvalidInputError, ShapeError, UnknownNameError
from wbc.robots import ContactSet, PointContact, WholeBodyRows, friction_pyramid, get_robot

SOLES = ("l_sole", "r_sole")


@pytest.fixture(scope="module")
def icub():
    return get_robot("icub_standing")


def _rest_rows(robot, **options):
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    contacts = ContactSet.from_robot(robot, SOLES, mu=0.8, **options)
    return contacts, contacts.rows(model)


def _holding_forces(rows: WholeBodyRows) -> np.ndarray:
    """x = (q̈ = 0, f) with f the least-norm forces satisfying the equality rows."""
    f, *_ = np.linalg.lstsq(rows.A_eq[:, rows.nv :], rows.b_eq, rcond=None)
    return np.concatenate((np.zeros(rows.nv), f))


def test_shapes(icub):
    contacts, rows = _rest_rows(icub)
    nv, nc, k = icub.model.nv, 8, contacts.n_facets
    assert (rows.nv, rows.nu, rows.na, rows.nf, rows.nx) == (nv, 6, nv - 6, 3 * nc, nv + 3 * nc)
    assert rows.A_dyn.shape == (6, rows.nx) and rows.b_dyn.shape == (6,)
    assert rows.A_contact.shape == (3 * nc, rows.nx) and rows.b_contact.shape == (3 * nc,)
    assert rows.A_eq.shape == (6 + 3 * nc, rows.nx) and rows.b_eq.shape == (6 + 3 * nc,)
    assert rows.G.shape == (nc * (k + 1), rows.nx) and rows.h.shape == (nc * (k + 1),)
    assert rows.tau_A.shape == (nv - 6, rows.nx) and rows.tau_b.shape == (nv - 6,)
    assert rows.J.shape == (3 * nc, nv) and rows.drift.shape == (3 * nc,)
    assert (
        rows.frames
        == contacts.frames
        == icub.contact_frames["l_sole"] + icub.contact_frames["r_sole"]
    )
    np.testing.assert_array_equal(rows.G[:, :nv], 0.0)  # friction rows act on f only


def test_rows_are_the_full_dynamics(icub):
    """At a random state, (q̈, f) satisfying the dynamics rows plus τ from tau_map satisfy the
    whole equation M q̈ + h = Sᵀ τ + J_cᵀ f, and the forward dynamics under Sᵀ τ + J_cᵀ f
    gives back q̈ (a second formulation: Pinocchio's ABA)."""
    rng = np.random.default_rng(0)
    model = icub.model
    contacts = ContactSet.from_robot(icub, SOLES)
    for _ in range(3):
        q, qd = model.random_configuration(rng), rng.normal(size=model.nv)
        model.update(q, qd)
        rows = contacts.rows(model)
        f = rng.normal(size=rows.nf)
        # q̈ with the base rows solved from the dynamics rows, the joints arbitrary
        qdd = rng.normal(size=model.nv)
        M = model.mass_matrix()
        rhs = rows.b_dyn - rows.A_dyn[:, 6 : model.nv] @ qdd[6:] - rows.A_dyn[:, model.nv :] @ f
        qdd[:6] = np.linalg.solve(M[:6, :6], rhs)
        x = np.concatenate((qdd, f))
        np.testing.assert_allclose(rows.A_dyn @ x, rows.b_dyn, atol=1e-9)
        tau = rows.torques(x)
        generalised = model.selection.T @ tau + rows.J.T @ f
        np.testing.assert_allclose(model.forward_dynamics(generalised), qdd, atol=1e-8)
        qdd_s, f_s = rows.split(x)
        np.testing.assert_array_equal(qdd_s, qdd)
        np.testing.assert_array_equal(f_s, f.reshape(-1, 3))


def test_contact_drift_is_a_finite_difference(icub):
    """J̇_c q̇ (the contact rows' drift) against a central difference of J_c(q) q̇ along the
    manifold (pin.integrate)."""
    rng = np.random.default_rng(1)
    model = icub.model
    contacts = ContactSet(
        [PointContact(f) for f in ("l_sole_front_left", "r_sole_back_right", "l_gripper")]
    )
    eps = 1e-5
    for _ in range(3):
        q, qd = model.random_configuration(rng), rng.normal(size=model.nv)
        v = []
        for sign in (+1, -1):
            model.update(model.integrate(q, sign * eps * qd), qd)
            v.append(contacts.rows(model).J @ qd)
        model.update(q, qd)
        rows = contacts.rows(model)
        assert np.abs(rows.drift - (v[0] - v[1]) / (2 * eps)).max() < 1e-6
        np.testing.assert_allclose(rows.b_contact, -rows.drift)  # no gains: the plain rows


def test_stabilisation_gains(icub):
    model = icub.model
    rng = np.random.default_rng(2)
    q, qd = icub.q_home.copy(), rng.normal(size=model.nv)
    model.update(q, qd)
    contacts = ContactSet.from_robot(icub, SOLES, kp=100.0, kd=20.0)
    rows = contacts.rows(model)
    np.testing.assert_allclose(rows.b_contact, -rows.drift - 20.0 * rows.J @ qd)  # no anchors
    anchors = np.array([model.frame_position(f) for f in contacts.frames]) + 0.01
    contacts.hold(model, anchors)
    rows = contacts.rows(model)
    np.testing.assert_allclose(rows.b_contact, -rows.drift - 20.0 * rows.J @ qd + 100.0 * 0.01)
    contacts.hold(model)  # anchors where the points are: the position term vanishes
    np.testing.assert_allclose(contacts.rows(model).b_contact, -rows.drift - 20.0 * rows.J @ qd)
    with pytest.raises(ShapeError):
        contacts.hold(model, np.zeros((3, 3)))


def test_friction_pyramid_against_the_exact_cone():
    """Sampled forces: inside the pyramid ⇒ inside the exact cone ‖f_t‖ ≤ μ f_n; inside the
    cone of μ cos(π/k) ⇒ inside the pyramid; the pyramid's vertices lie on the cone."""
    rng = np.random.default_rng(3)
    for normal in ((0.0, 0.0, 1.0), (0.3, -0.2, 0.9), (1.0, 0.0, 0.0)):
        n = np.array(normal) / np.linalg.norm(normal)
        for mu, k in ((0.5, 4), (0.8, 6), (1.2, 16)):
            C = friction_pyramid(normal, mu, k)
            assert C.shape == (k, 3)
            f = rng.normal(size=(4000, 3)) + 1.5 * n
            fn = f @ n
            ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
            in_pyramid = np.all(f @ C.T <= 0.0, axis=1)
            in_cone = ft <= mu * fn
            in_inner = ft <= mu * math.cos(math.pi / k) * fn
            assert in_pyramid.sum() > 100 and (in_cone & ~in_pyramid).sum() > 0
            assert np.all(in_cone[in_pyramid])
            assert np.all(in_pyramid[in_inner])
            # the middle of facet 0 is at the tangential distance mu cos(pi/k) f_n along d_0
            d = C[0] + mu * math.cos(math.pi / k) * n
            edge = n + mu * math.cos(math.pi / k) * d
            np.testing.assert_allclose(C[0] @ edge, 0.0, atol=1e-12)


def test_contact_set_friction_rows_and_cone_margin(icub):
    contacts = ContactSet(
        [PointContact("l_sole_front_left", mu=0.5), PointContact("l_gripper", 0.9, f_min=2.0)],
        n_facets=6,
    )
    G, h = contacts.friction_rows()
    assert G.shape == (14, 6) and h.shape == (14,)
    f = np.array([[0.1, 0.2, 10.0], [0.0, 0.0, 1.0]])  # the hand's normal force is below 2 N
    violated = G @ f.reshape(-1) > h
    assert not violated[:7].any() and violated[13] and not violated[7:13].any()
    np.testing.assert_allclose(
        contacts.cone_margin(f), [5.0 - math.hypot(0.1, 0.2), 0.9], atol=1e-12
    )
    bounded = ContactSet([PointContact("l_gripper", f_max=30.0)])
    G, h = bounded.friction_rows()
    assert G.shape == (6, 3) and h[-1] == 30.0 and G[-1] @ [0, 0, 31.0] > h[-1]


@pytest.mark.parametrize(
    ("name", "surfaces"),
    [("icub_standing", SOLES), ("g1", ("left_foot", "right_foot"))],
)
def test_static_pose_held_in_mujoco(name, surfaces):
    """The robot at rest on the floor at its home pose: the least-norm forces of the rows
    (q̈ = 0) carry its weight, lie in the friction pyramids, and their torques
    (τ = tau_map x), with a weak joint PD against drift, hold it in MuJoCo for 0.5 s;
    MuJoCo's contact forces carry the same weight. Without the feed-forward torques the same
    PD lets it sag (joints off by > 0.3 rad)."""
    robot = get_robot(name)
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    contacts = ContactSet.from_robot(robot, surfaces, mu=0.8)
    rows = contacts.rows(model)
    x = _holding_forces(rows)
    np.testing.assert_allclose(rows.A_eq @ x, rows.b_eq, atol=1e-9)
    f = rows.split(x)[1]
    weight = model.total_mass * 9.81
    np.testing.assert_allclose(f.sum(axis=0), [0.0, 0.0, weight], atol=1e-8)
    assert np.all(rows.G @ x <= rows.h)
    assert np.all(contacts.cone_margin(f) > 0.0)
    tau_ff = rows.torques(x)
    plant = robot.plant(0.002)
    assert np.all(np.abs(tau_ff) < plant.tau_max)

    q0 = robot.q_home
    M_diag = np.diag(model.mass_matrix())[6:]
    w = 5.0  # [rad/s]: weak; alone it does not hold the robot
    kp, kd = w * w * M_diag, 2.0 * w * M_diag

    def run(feedforward: bool) -> tuple[float, float, np.ndarray]:
        plant.reset(q0)
        for _ in range(250):
            q, qd = plant.q, plant.qd
            tau = kp * (q0[7:] - q[7:]) - kd * qd[6:] + (tau_ff if feedforward else 0.0)
            plant.step(tau)
        total = np.zeros(3)
        for body1, body2, fc in plant.contact_forces():
            assert "world" in (body1, body2)
            total += fc if body1 == "world" else -fc
        q = plant.q
        return float(np.linalg.norm(q[:3] - q0[:3])), float(np.abs(q[7:] - q0[7:]).max()), total

    drift, joints, total = run(True)
    assert drift < 5e-3 and joints < 0.1, (drift, joints)
    np.testing.assert_allclose(total, [0.0, 0.0, weight], atol=0.03 * weight)
    _, joints_pd, _ = run(False)
    assert joints_pd > 0.3, joints_pd


def test_bad_contacts(icub):
    with pytest.raises(InvalidInputError):
        PointContact("l_sole", mu=0.0)
    with pytest.raises(InvalidInputError):
        PointContact("l_sole", normal=(0, 0, 0))
    with pytest.raises(InvalidInputError):
        PointContact("l_sole", f_min=-1.0)
    with pytest.raises(InvalidInputError):
        ContactSet([PointContact("l_sole"), PointContact("l_sole")])
    with pytest.raises(InvalidInputError):
        ContactSet([])
    with pytest.raises(InvalidInputError):
        ContactSet([PointContact("l_sole")], n_facets=2)
    with pytest.raises(UnknownNameError):
        ContactSet.from_robot(icub, ("l_foot_sole",))
    with pytest.raises(UnknownNameError):
        ContactSet([PointContact("nowhere")]).rows(icub.model)
    rows = ContactSet([PointContact("l_sole")]).rows(icub.model)
    with pytest.raises(ShapeError):
        rows.torques(np.zeros(3))
    for bad in ("0.7", True, float("nan")):
        with pytest.raises(InvalidInputError):
            PointContact("l_sole", mu=bad)
    with pytest.raises(InvalidInputError):
        ContactSet([PointContact("l_sole")], kd="1")
    with pytest.raises(InvalidInputError):
        friction_pyramid((0, 0, 1), 0.5, 2)
    with pytest.raises(InvalidInputError):
        rows.torque_limits(-1.0)


def test_torque_limit_rows(icub):
    """G x ≤ h of torque_limits holds exactly where every |τ(x)| ≤ tau_max."""
    _, rows = _rest_rows(icub)
    tau_max = np.abs(icub.model.tau_max[6:])
    G, h = rows.torque_limits(tau_max)
    assert G.shape == (2 * rows.na, rows.nx) and h.shape == (2 * rows.na,)
    rng = np.random.default_rng(5)
    base = _holding_forces(rows)
    outcomes = set()
    for scale in (0.01, 1.0, 100.0, 1e4):
        x = base + scale * rng.normal(size=rows.nx)
        inside = bool(np.all(np.abs(rows.torques(x)) <= tau_max))
        assert inside == bool(np.all(G @ x <= h))
        outcomes.add(inside)
    assert outcomes == {True, False}
    assert rows.nc == 8


def test_fixed_base_rows():
    """A fixed-base robot: no unactuated rows; τ = M q̈ + h − Jᵀ f over all joints."""
    robot = get_robot("panda")
    model = robot.model
    rng = np.random.default_rng(4)
    q, qd = model.random_configuration(rng), rng.normal(size=model.nv)
    model.update(q, qd)
    rows = ContactSet([PointContact("panda_hand_tcp")]).rows(model)
    assert rows.nu == 0 and rows.A_dyn.shape == (0, model.nv + 3) and rows.A_eq.shape[0] == 3
    x = rng.normal(size=rows.nx)
    J = model.frame_jacobian("panda_hand_tcp")
    expected = model.inverse_dynamics(x[: model.nv]) - J.T @ x[model.nv :]
    np.testing.assert_allclose(rows.torques(x), expected, atol=1e-9)


def test_positions_and_the_rows_that_use_them(icub):
    """``ContactSet.positions`` (from the parent joints' placements, one read per body) is
    every frame's own placement (Pinocchio's ``oMf``), at a random configuration, also for
    points on three bodies out of order; the rows carry them only where the anchors' term
    used them, and then ``b_contact`` is ``−drift − kd J q̇ − kp (p − anchor)`` by hand."""
    model = icub.model
    rng = np.random.default_rng(7)
    frames = ("r_sole_back_left", "l_gripper", "l_sole_front_left", "r_sole_front_right")
    contacts = ContactSet([PointContact(f) for f in frames], kp=100.0, kd=20.0)
    q, qd = model.random_configuration(rng), rng.standard_normal(model.nv)
    model.update(q, qd)
    P = contacts.positions(model)
    ref = np.array([model.frame_position(f) for f in frames])
    np.testing.assert_allclose(P, ref, atol=1e-14)
    assert contacts.rows(model).positions is None  # no anchors yet: no position term
    anchors = ref + 0.01
    contacts.hold(model, anchors)
    rows = contacts.rows(model)
    np.testing.assert_allclose(rows.positions, ref, atol=1e-14)
    by_hand = -rows.drift - 20.0 * rows.J @ qd - 100.0 * (ref - anchors).reshape(-1)
    np.testing.assert_allclose(rows.b_contact, by_hand, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(rows.A_eq[6:, : model.nv], rows.J)  # made on demand
    assert not rows.G.flags.writeable  # shared between ticks
