"""Floating-base robots: the Pinocchio free flyer held against MuJoCo's free joint.

The two models use different velocity coordinates for the base (Pinocchio: the base's linear
velocity in the base frame; MuJoCo: in the world frame; both: the angular velocity in the base
frame), so every MuJoCo quantity is mapped with ``qvel = T qd``, ``T = blockdiag(R, I)``
(``wbc.robots._floating``): ``J_pin = J_mj T``, ``M_pin = Tᵀ M_mj T``,
``h_pin = Tᵀ (h_mj + M_mj c)``, ``qacc = T qdd + c`` with ``c = (R (ω × v), 0)``. The
tolerances are those of ``tests/test_robots.py`` (the same rigid-body chain evaluated by two
libraries in double precision).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported

import re

import mujoco
import numpy as np
import pytest

from wbc.errors import InvalidInputError, ShapeError
from wbc.robots import FloatingBaseModel, FloatingPlant, _icub, get_robot
from wbc.robots._pin import pin

KIN_TOL = 1e-9
DYN_RTOL = 1e-9
QDD_TOL = 1e-8
FD_EPS = 1e-5
FD_TOL = 1e-6
N_STATES = 3

ROBOTS = ["icub_standing", "g1"]


class Case:
    """A floating-base robot, its plant with constraints off, and the MuJoCo dof map."""

    def __init__(self, name: str):
        self.robot = get_robot(name)
        self.model: FloatingBaseModel = self.robot.model
        self.plant: FloatingPlant = self.robot.plant()
        self.m, self.d = self.plant.model, self.plant.data
        self.m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        root = self.m.joint("root_joint")
        base = list(range(int(root.dofadr[0]), int(root.dofadr[0]) + 6))
        joints = [int(self.m.joint(j).dofadr[0]) for j in self.model.actuated_joint_names]
        self.dofs = np.array(base + joints)
        self.bodies = [
            self.m.body(b).name
            for b in range(1, self.m.nbody)
            if self.m.body(b).name in self.model.frame_names
        ]

    def states(self, seed: int):
        rng = np.random.default_rng(seed)
        for _ in range(N_STATES):
            yield self.model.random_configuration(rng), rng.normal(size=self.model.nv)

    def set(self, q, qd) -> None:
        self.plant.reset(q, qd)
        self.model.update(q, qd)

    def T(self) -> np.ndarray:
        return self.plant.velocity_map()

    def cols(self, jac: np.ndarray) -> np.ndarray:
        """A MuJoCo Jacobian (.., nv_mj) in the controller's velocity coordinates."""
        return jac[:, self.dofs] @ self.T()

    def c(self, qd) -> np.ndarray:
        """The drift of T along the motion: qacc = T qdd + c."""
        c = np.zeros(self.model.nv)
        c[:3] = self.T()[:3, :3] @ np.cross(qd[3:6], qd[:3])
        return c


@pytest.fixture(scope="module", params=ROBOTS)
def case(request) -> Case:
    return Case(request.param)


def test_sizes_names_and_selection(case):
    model, plant = case.model, case.plant
    assert model.is_floating and plant.is_floating
    assert (model.nq, model.nv) == (7 + model.na, 6 + model.na)
    assert (plant.nq, plant.nv, plant.na) == (model.nq, model.nv, model.na)
    assert model.joint_names[0] == "root_joint"
    assert model.actuated_joint_names == model.joint_names[1:] == plant.joint_names
    S = model.selection
    assert S.shape == (model.na, model.nv)
    np.testing.assert_array_equal(S[:, :6], 0.0)
    np.testing.assert_array_equal(S[:, 6:], np.eye(model.na))
    np.testing.assert_array_equal(model.actuated_dofs, np.arange(6, model.nv))
    assert plant.tau_max.shape == (model.na,)
    np.testing.assert_array_equal(plant.tau_max, model.tau_max[6:])


def test_total_mass(case):
    mass = case.m.body_mass[1:].sum()
    assert abs(case.model.total_mass - mass) < 1e-12 * mass


def test_state_round_trip_and_integration(case):
    """plant.reset(q, qd) then plant.q, plant.qd give them back; MuJoCo's integration of
    the free joint over one step agrees with pin.integrate of the same velocity."""
    for q, qd in case.states(0):
        case.plant.reset(q, qd)
        np.testing.assert_allclose(case.plant.q, q, atol=1e-15)
        np.testing.assert_allclose(case.plant.qd, qd, atol=1e-12)
        dq = case.model.difference(q, case.model.integrate(q, 0.01 * qd))
        np.testing.assert_allclose(dq, 0.01 * qd, atol=1e-12)
        # MuJoCo integrates the free joint on R³ × SO(3): p + dt R v, R exp(dt ω) (Pinocchio's
        # integrate uses the SE(3) exponential, which differs at O(dt²)).
        dt = 0.01
        qpos = case.d.qpos.copy()
        mujoco.mj_integratePos(case.m, qpos, case.d.qvel, dt)
        case.d.qpos[:] = qpos
        mujoco.mj_kinematics(case.m, case.d)
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        expected = q + dt * np.concatenate((np.zeros(7), qd[6:]))
        expected[:3] = q[:3] + dt * R @ qd[:3]
        expected[3:7] = pin.Quaternion(R @ pin.exp3(dt * qd[3:6])).coeffs()
        got = case.plant.q
        if got[3:7] @ expected[3:7] < 0:  # q and -q are the same rotation
            expected[3:7] *= -1
        np.testing.assert_allclose(got, expected, atol=1e-12)
        se3 = case.model.integrate(q, dt * qd)
        assert 0 < np.abs(se3[:3] - expected[:3]).max() < dt**2 * np.abs(qd).max() ** 2


def test_frames_and_jacobians(case):
    m, d, model = case.m, case.d, case.model
    jac = np.zeros((3, m.nv))
    for q, qd in case.states(1):
        case.set(q, qd)
        for frame in case.robot.task_frames + sum(case.robot.contact_frames.values(), ()):
            err = model.frame_position(frame) - case.plant.site_position(frame)
            assert np.abs(err).max() < KIN_TOL, frame
            mujoco.mj_jacSite(m, d, jac, None, m.site(frame).id)
            J = model.frame_jacobian(frame)
            assert J.shape == (3, model.nv)
            assert np.abs(J - case.cols(jac)).max() < KIN_TOL, frame
        for body in case.bodies:
            b = m.body(body).id
            assert np.abs(model.frame_position(body) - d.xpos[b]).max() < KIN_TOL, body
            R = d.xmat[b].reshape(3, 3)
            assert np.abs(model.frame_rotation(body) - R).max() < KIN_TOL, body
            mujoco.mj_jacBody(m, d, jac, None, b)
            assert np.abs(model.frame_jacobian(body) - case.cols(jac)).max() < KIN_TOL, body
        np.testing.assert_allclose(model.base_position(), case.plant.base_position(), atol=1e-15)


def test_frame_bias_is_jdot_qd(case):
    """Jdot qd against a central difference of J(q) qd along the manifold, and MuJoCo."""
    m, d, model = case.m, case.d, case.model
    jdot = np.zeros((3, m.nv))
    frames = case.robot.task_frames
    for q, qd in case.states(2):
        velocity = {}
        for sign in (+1, -1):
            model.update(model.integrate(q, sign * FD_EPS * qd), qd)
            velocity[sign] = {f: model.frame_jacobian(f) @ qd for f in frames}
        case.set(q, qd)
        for frame in frames:
            fd = (velocity[+1][frame] - velocity[-1][frame]) / (2 * FD_EPS)
            bias = model.frame_bias(frame)
            assert np.abs(bias - fd).max() < FD_TOL, frame
            # MuJoCo: the point's acceleration at qdd = 0 is Jdot_mj qvel + J_mj c.
            sid = m.site(frame).id
            mujoco.mj_jacDot(m, d, jdot, None, d.site_xpos[sid], m.site_bodyid[sid])
            mujoco.mj_jacSite(m, d, jac := np.zeros((3, m.nv)), None, sid)
            mj = jdot[:, case.dofs] @ (case.T() @ qd) + jac[:, case.dofs] @ case.c(qd)
            assert np.abs(bias - mj).max() < KIN_TOL * (1 + np.abs(bias).max()), frame


def test_center_of_mass(case):
    m, d, model = case.m, case.d, case.model
    moving = list(range(1, m.nbody))
    mass = m.body_mass[moving]
    jac = np.zeros((3, m.nv))
    for q, qd in case.states(3):
        case.set(q, qd)
        com = (mass[:, None] * d.xipos[moving]).sum(axis=0) / mass.sum()
        assert np.abs(model.com() - com).max() < KIN_TOL
        Jcom = np.zeros((3, m.nv))
        for b, mb in zip(moving, mass, strict=True):
            mujoco.mj_jacBodyCom(m, d, jac, None, b)
            Jcom += mb * jac
        assert np.abs(model.com_jacobian() - case.cols(Jcom / mass.sum())).max() < KIN_TOL
        v = []
        for sign in (+1, -1):
            model.update(model.integrate(q, sign * FD_EPS * qd), qd)
            v.append(model.com_jacobian() @ qd)
        model.update(q, qd)
        assert np.abs(model.com_bias() - (v[0] - v[1]) / (2 * FD_EPS)).max() < FD_TOL


def test_mass_matrix_and_nonlinear_effects(case):
    m, d, model = case.m, case.d, case.model
    full = np.zeros((m.nv, m.nv))
    for q, qd in case.states(4):
        case.set(q, qd)
        mujoco.mj_fullM(m, d, full)
        M_mj = full[np.ix_(case.dofs, case.dofs)]
        T = case.T()
        M = model.mass_matrix()
        np.testing.assert_array_equal(M, M.T)
        assert np.abs(M - T.T @ M_mj @ T).max() < DYN_RTOL * np.abs(M_mj).max()
        h_mj = T.T @ (d.qfrc_bias[case.dofs] + M_mj @ case.c(qd))
        h = model.nonlinear_effects()
        assert np.abs(h - h_mj).max() < DYN_RTOL * max(1.0, np.abs(h_mj).max())


def test_dynamics_reproduce_mujoco_acceleration(case):
    """Generalised forces (base wrench via qfrc_applied, joint torques via the motors):
    MuJoCo's acceleration, mapped to the controller's coordinates, is Pinocchio's ABA."""
    rng = np.random.default_rng(5)
    m, d, model = case.m, case.d, case.model
    for q, qd in case.states(5):
        case.set(q, qd)
        qdd = rng.normal(size=model.nv)
        tau = model.inverse_dynamics(qdd)  # (nv,) in Pinocchio's coordinates
        np.testing.assert_allclose(model.forward_dynamics(tau), qdd, atol=QDD_TOL * 10)
        # tau_pin = Tᵀ tau_mj: the base's MuJoCo generalised force is T⁻ᵀ tau[:6].
        T = case.T()
        tau_mj = np.linalg.solve(T.T, tau)
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[case.dofs[:6]] = tau_mj[:6]
        d.ctrl[:] = 0.0
        for k, name in enumerate(model.actuated_joint_names):
            d.ctrl[m.actuator(name).id] = tau_mj[6 + k]
        m.actuator_ctrllimited[:] = 0
        mujoco.mj_forward(m, d)
        assert np.abs(case.plant.qdd - qdd).max() < QDD_TOL * (1 + np.abs(qdd).max())
        d.qfrc_applied[:] = 0.0


def test_plant_steps_actuated_torques_only(case):
    plant = case.plant
    with pytest.raises(ShapeError):
        plant.step(np.zeros(case.model.nv))
    with pytest.raises(InvalidInputError, match="unit norm"):
        q = case.robot.q_home.copy()
        q[3:7] *= 2.0
        plant.reset(q)
    with pytest.raises(ShapeError):
        plant.reset(np.zeros(case.model.nv))


@pytest.mark.parametrize("name", ROBOTS)
def test_dropped_with_zero_torque_stays_finite(name):
    """The robot from its home pose, no torque, contacts on: it falls on the floor; the
    simulation stays finite and the robot does not go through the floor."""
    robot = get_robot(name)
    plant = robot.plant(0.01)
    z0 = plant.base_position()[2]
    lowest = np.inf
    for _ in range(60):
        plant.step(np.zeros(robot.model.na))
        assert np.all(np.isfinite(plant.q)) and np.all(np.isfinite(plant.qd))
        lowest = min(lowest, plant.base_position()[2])
    assert lowest > 0.0 and lowest < z0  # it fell (or sank), but not through the floor
    assert any(c.geom1 == "floor" or c.geom2 == "floor" for c in plant.contacts())


def test_home_pose_stands_on_the_soles():
    robot = get_robot("icub_standing")
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    for f in robot.contact_frames["l_sole"] + robot.contact_frames["r_sole"]:
        assert abs(model.frame_position(f)[2]) < 1e-6, f  # the URDF rounds pi (3.14159)
    for sole in ("l_sole", "r_sole"):
        np.testing.assert_allclose(model.frame_rotation(sole), np.eye(3), atol=1e-5)
    # facing +x: the grippers are in front of the hip
    assert model.frame_position("l_gripper")[0] > model.frame_position("hip")[0] + 0.1
    assert robot.contact_frames["l_hand"] == ("l_gripper",)
    # the centre of mass is above the support polygon of the feet
    soles = robot.contact_frames["l_sole"] + robot.contact_frames["r_sole"]
    corners = np.array([model.frame_position(f) for f in soles])
    com = model.com()
    assert corners[:, 0].min() < com[0] < corners[:, 0].max()
    assert corners[:, 1].min() < com[1] < corners[:, 1].max()
    assert model.na == 29 and model.nv == 35 and model.nq == 36
    # every link of the URDF moves with the free base: the total mass is the URDF's sum
    text = _icub._urdf_floating()[0]
    urdf_mass = sum(float(m) for m in re.findall(r'<mass value="([^"]+)"', text))
    assert abs(urdf_mass - model.total_mass) < 1e-9 * model.total_mass
    # the repaired inertias are those of the fixed-hip iCub (one rewritten text for both)
    assert _icub.urdf_text().count("<inertia ") == text.count("<inertia ")
    assert set(_icub.repaired_links()) <= set(re.findall(r'<link name="([^"]+)"', text))


# ------------------------------------------------------------------ priors, tasks, control


def test_default_prior_on_the_floating_base():
    """Scalar gains act on the actuated joints (the base's rows: mean 0); the spring's error
    is the manifold difference (q_ref = integrate(q, δ) gives back δ); (nv,) gains reach the
    base; an (na,) reference is the actuated joints'."""
    from wbc.tasks import DefaultPrior

    robot = get_robot("icub_standing")
    model = robot.model
    rng = np.random.default_rng(7)
    q, qd = robot.q_home.copy(), rng.normal(size=model.nv)
    model.update(q, qd)
    delta = 0.1 * rng.normal(size=model.nv)
    q_ref = model.integrate(q, delta)
    prior = DefaultPrior(kd=2.0, sigma=0.5, kp=10.0, q_ref=q_ref)
    g = prior.compute_prior(model, 0.0)
    assert g.mean.shape == (model.nv,) and g.cov.shape == (model.nv, model.nv)
    np.testing.assert_array_equal(g.mean[:6], 0.0)
    np.testing.assert_allclose(g.mean[6:], 10.0 * delta[6:] - 2.0 * qd[6:], atol=1e-12)
    np.testing.assert_allclose(g.cov, 0.25 * np.eye(model.nv))
    full = DefaultPrior(kd=np.full(model.nv, 2.0), kp=np.full(model.nv, 10.0), q_ref=q_ref)
    np.testing.assert_allclose(full.compute_prior(model, 0.0).mean, 10.0 * delta - 2.0 * qd)
    joints = DefaultPrior(kd=0.0, kp=3.0, q_ref=q[7:] + 0.2)
    np.testing.assert_allclose(joints.compute_prior(model, 0.0).mean[6:], 0.6)
    inertia = DefaultPrior(weighting="inertia").compute_prior(model, 0.0)
    np.testing.assert_allclose(inertia.cov @ model.mass_matrix(), np.eye(model.nv), atol=1e-8)
    with pytest.raises(ShapeError):
        DefaultPrior(kp=1.0, q_ref=np.zeros(model.nv)).compute_prior(model, 0.0)
    with pytest.raises(ShapeError):
        DefaultPrior(kd=np.ones(5)).compute_prior(model, 0.0)


def test_joint_prior_and_joint_task_on_the_floating_base():
    from wbc.solvers import Gaussian
    from wbc.tasks import JointPrior, JointTask

    robot = get_robot("icub_standing")
    model = robot.model
    na = model.na
    seen = {}

    class Promp:  # a joint-space primitive over the actuated joints: mean -y_q, cov 2 I
        n_dims = na
        dt = 0.01

        def acceleration(self, t, y):
            seen["y"] = y
            return Gaussian(-y[:na], 2.0 * np.eye(na))

    rng = np.random.default_rng(8)
    q, qd = model.random_configuration(rng), rng.normal(size=model.nv)
    model.update(q, qd)
    g = JointPrior(Promp(), base_sigma=3.0).compute_prior(model, 0.0)
    np.testing.assert_array_equal(seen["y"], np.concatenate((q[7:], qd[6:])))
    np.testing.assert_array_equal(g.mean, np.concatenate((np.zeros(6), -q[7:])))
    np.testing.assert_array_equal(np.diag(g.cov), np.r_[np.full(6, 9.0), np.full(na, 2.0)])
    assert np.count_nonzero(g.cov - np.diag(np.diag(g.cov))) == 0

    class Wrong(Promp):
        n_dims = model.nv

    with pytest.raises(ShapeError):
        JointPrior(Wrong()).bind(model)

    task = JointTask("knees", ["l_knee", "r_knee"])
    task.bind(model)
    k = [model.actuated_joint_names.index(j) for j in ("l_knee", "r_knee")]
    np.testing.assert_array_equal(task.compute_position(model), q[7 + np.array(k)])
    J = task.compute_jacobian(model)
    assert J.shape == (2, model.nv)
    np.testing.assert_array_equal(J @ qd, qd[6 + np.array(k)])
    with pytest.raises(Exception, match="root_joint"):
        JointTask("base", ["root_joint"]).bind(model)


def test_controller_refuses_the_floating_base_and_simulate_records_it(tmp_path):
    """The task controller's M q̈ + h would command the base: refused. A controller that
    holds the robot with the contact rows (a subclass of Controller overriding step) runs in
    simulate, which records q (N, nq), qd (N, nv) and tau (N, na)."""
    from wbc.control import Command, Controller, Rollout, simulate
    from wbc.robots import ContactSet
    from wbc.tasks import DefaultPrior

    robot = get_robot("icub_standing")
    model = robot.model
    with pytest.raises(InvalidInputError, match="floating base"):
        Controller(model, DefaultPrior(), dt=0.01)

    contacts = ContactSet.from_robot(robot, ("l_sole", "r_sole"))
    q_ref = robot.q_home
    model.update(q_ref, np.zeros(model.nv))
    M_diag = np.diag(model.mass_matrix())[6:]

    class Hold(Controller):
        def step(self, t, q, qd, *, check=True):
            self.model.update(q, qd)
            rows = contacts.rows(self.model)
            f, *_ = np.linalg.lstsq(rows.A_eq[:, rows.nv :], rows.b_eq, rcond=None)
            x = np.concatenate((np.zeros(rows.nv), f))
            tau = rows.torques(x) + 25.0 * M_diag * (q_ref[7:] - q[7:]) - 10.0 * M_diag * qd[6:]
            return Command(x[: rows.nv], tau, None)

    rollout = simulate(robot, Hold(model, DefaultPrior(), dt=0.002), 0.3, record=())
    N = 150
    assert rollout.floating
    assert rollout.q.shape == (N, model.nq) and rollout.qd.shape == (N, model.nv)
    assert rollout.qdd.shape == (N, model.nv) and rollout.tau.shape == (N, model.na)
    assert rollout.tau_applied.shape == (N, model.na) and rollout.qd_max.shape == (model.na,)
    assert rollout.joint_names == model.actuated_joint_names
    assert rollout.joint_q.shape == (N, model.na) and rollout.joint_qd.shape == (N, model.na)
    assert np.abs(rollout.q[-1, :3] - q_ref[:3]).max() < 5e-3  # it stood
    np.testing.assert_allclose(np.linalg.norm(rollout.q[:, 3:7], axis=1), 1.0, atol=1e-9)
    rollout.limits_summary()
    path = tmp_path / "floating.npz"
    rollout.save(path)
    back = Rollout.load(path)
    assert back.floating and back.q.shape == rollout.q.shape
    np.testing.assert_array_equal(back.qd, rollout.qd)
    with pytest.raises(ShapeError):
        Rollout(
            times=rollout.times,
            q=rollout.q[:, 7:],
            qd=rollout.qd,
            qdd=rollout.qdd,
            tau=rollout.tau,
            joint_names=rollout.joint_names,
            dt=0.002,
            floating=True,
        )


def test_sole_boxes_touch_the_floor_at_the_corner_frames():
    """At rest on the floor, MuJoCo's box-plane contacts of each sole are at its four corner
    frames (the box's bottom vertices), the only contacts there are."""
    robot = get_robot("icub_standing")
    plant = robot.plant(0.01)
    plant.step(np.zeros(robot.model.na))  # one step: the contacts of the settled soles
    contacts = plant.contacts()
    assert {frozenset((c.geom1, c.geom2)) for c in contacts} == {
        frozenset(("floor", "l_sole_box")),
        frozenset(("floor", "r_sole_box")),
    }
    corners = np.array(
        [plant.site_position(f) for s in ("l_sole", "r_sole") for f in robot.contact_frames[s]]
    )
    assert len(contacts) == 8
    for c in contacts:
        gap = np.linalg.norm(corners[:, :2] - c.position[:2], axis=1).min()
        assert gap < 1e-3, c  # the corner's horizontal position, within the settling
        assert -2e-3 < c.distance <= 0.0


def test_floating_builder_bad_input():
    from wbc.errors import FileFormatError
    from wbc.robots import example_robot_data_dir, floating_robot_from_urdf

    urdf = example_robot_data_dir() / "g1_description/urdf/g1_29dof_rev_1_0.urdf"
    with pytest.raises(InvalidInputError, match="no link"):
        floating_robot_from_urdf(urdf, contact_points={"foot": [("p", "nowhere", (0, 0, 0))]})
    with pytest.raises(FileFormatError):
        floating_robot_from_urdf(urdf.with_name("missing.urdf"))
    with pytest.raises(InvalidInputError):
        FloatingBaseModel(get_robot("panda").model.pin_model)
