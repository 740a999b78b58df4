"""wbc.robots: the Pinocchio model held against the MuJoCo model of every robot.

Both models of a robot are built independently (the planar robots from one description
written twice, through the Pinocchio API and as MJCF; the Panda from its URDF, read by each
library), so agreement checks the builders, the frame conventions and the joint mapping.

Tolerances (named below, and why):

* ``KIN_TOL`` 1e-9 [m], [m/rad], [-] for positions, rotations, joint axes and Jacobians: both
  libraries evaluate the same rigid-body chain in double precision; observed <= 1e-14.
* ``DYN_RTOL`` 1e-9, relative to the largest entry, for M and h: the same inertias in two
  algorithms (MuJoCo diagonalises the URDF inertias, Pinocchio does not); observed <= 1e-13.
* ``QDD_TOL`` 1e-8 (1 + |qdd|) [rad/s^2]: MuJoCo solves M qdd = tau - h with its own
  factorisation; the error is about cond(M) * eps * |qdd|, cond(M) <= 1e4 here.
* ``FD_TOL`` 1e-6 [m/s^2] for Jdot qd against a central difference with step ``FD_EPS`` 1e-5
  [s] along qd: truncation ~ eps^2 |d^3 x / dt^3| ~ 1e-9, round-off ~ 1e-16 |J qd| / eps
  ~ 1e-10.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported

import mujoco
import numpy as np
import pytest

from wbc.errors import (
    InvalidInputError,
    NonFiniteError,
    ShapeError,
    SimulationError,
    UnknownNameError,
)
from wbc.robots import Plant, RobotModel, available_robots, get_robot

KIN_TOL = 1e-9
DYN_RTOL = 1e-9
QDD_TOL = 1e-8
FD_EPS = 1e-5
FD_TOL = 1e-6
N_STATES = 4  # random states per robot and check

CASES = [
    ("planar", {}),
    ("planar", {"n_links": 3}),
    ("planar_two_arm", {}),
    ("panda", {}),
]
IDS = ["planar7", "planar3", "planar_two_arm", "panda"]


class Case:
    """A robot, a plant with constraints (joint limits, contacts) switched off, and the
    MuJoCo bodies that move."""

    def __init__(self, name: str, options: dict):
        self.robot = get_robot(name, **options)
        self.model: RobotModel = self.robot.model
        self.plant: Plant = self.robot.plant()
        self.m = self.plant.model
        self.d = self.plant.data
        self.m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self.dofs = np.array(
            [self.m.jnt_dofadr[self.m.joint(j).id] for j in self.model.joint_names]
        )
        self.bodies = [
            self.m.body(b).name
            for b in range(1, self.m.nbody)
            if self.m.body(b).name in self.model.frame_names
        ]

    def states(self, seed: int):
        """Random states: q uniform within limits ([-pi, pi] where none), qd ~ N(0, 1)."""
        rng = np.random.default_rng(seed)
        for _ in range(N_STATES):
            yield self.model.random_configuration(rng), rng.normal(size=self.model.nv)

    def set(self, q, qd) -> None:
        self.model.update(q, qd)
        self.plant.reset(q, qd)

    def cols(self, jac: np.ndarray) -> np.ndarray:
        """MuJoCo's (3, nv_mj) Jacobian in the controller's joint order."""
        return jac[:, self.dofs]


@pytest.fixture(scope="module", params=CASES, ids=IDS)
def case(request) -> Case:
    return Case(*request.param)


# ---------------------------------------------------------------------------- registry


def test_available_robots():
    assert {"planar", "planar_two_arm", "panda"} <= set(available_robots())


def test_unknown_robot_lists_known():
    with pytest.raises(UnknownNameError) as info:
        get_robot("nao")
    assert "planar" in info.value.known and isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("planar", {"n_link": 3}),
        ("panda", {"n_links": 3}),
        ("planar", {"n_links": 0}),
        ("planar", {"n_links": 2.5}),
        ("planar", {"n_links": 3.0}),
        ("planar", {"n_links": True}),  # a bool is not an int: not a 1-link arm
        ("planar", {"n_links": False}),
        ("planar", {"n_links": "3"}),
        ("planar", {"n_links": None}),
    ],
)
def test_bad_robot_options(name, options):
    with pytest.raises(InvalidInputError) as err:
        get_robot(name, **options)
    assert err.value.param in ("n_link", "n_links")


def test_integer_and_step_arguments_are_not_booleans_or_strings():
    assert get_robot("planar", n_links=np.int64(2)).model.nv == 2  # numpy ints are ints
    robot = get_robot("planar", n_links=2)
    for kwargs in ({"dt": True}, {"dt": "0.01"}, {"timestep": True}, {"timestep": "0.002"}):
        with pytest.raises(InvalidInputError) as err:
            robot.plant(**kwargs)
        assert err.value.param == next(iter(kwargs))
    with pytest.raises(InvalidInputError):
        robot.mj_model(timestep=True)
    with pytest.raises(InvalidInputError):
        Plant(robot.mj_model(), robot.joint_names, dt=True)
    plant = robot.plant()
    for tau in ([1.0 + 1.0j, 0.0], ["1", "0"], [True, False]):  # not converted silently
        with pytest.raises(InvalidInputError) as err:
            plant.step(np.array(tau))
        assert err.value.param == "tau"
    for kwargs in ({"width": True}, {"height": 48.0}, {"camera": True}, {"camera": 0.0}):
        with pytest.raises(InvalidInputError) as err:
            plant.render(**{"width": 64, "height": 48, **kwargs})
        assert err.value.param == next(iter(kwargs))


# ---------------------------------------------------------------------------- structure


def test_joint_order_and_names(case):
    assert case.plant.joint_names == case.model.joint_names == case.robot.joint_names
    assert case.model.nq == case.model.nv == case.plant.nv
    for j, name in enumerate(case.model.joint_names):
        assert case.m.joint(name).dofadr[0] == case.dofs[j]


def test_task_frames_are_sites(case):
    assert case.robot.ee_frame == case.robot.ee_frames[0]
    assert set(case.robot.ee_frames) <= set(case.robot.task_frames)
    for frame in case.robot.task_frames:
        assert frame in case.model.frame_names
        assert mujoco.mj_name2id(case.m, mujoco.mjtObj.mjOBJ_SITE, frame) >= 0
    assert case.robot.q_home.shape == (case.model.nq,)
    assert not case.robot.q_home.flags.writeable


def test_total_mass(case):
    moving = case.m.body_weldid != 0
    assert case.model.total_mass == pytest.approx(case.m.body_mass[moving].sum(), rel=1e-12)


def test_no_damping_armature_friction(case):
    assert not np.any(case.m.dof_damping) and not np.any(case.m.dof_armature)
    assert not np.any(case.m.dof_frictionloss)


def test_limits(case):
    m = case.model
    assert m.q_min.shape == m.q_max.shape == (m.nq,)
    assert m.qd_max.shape == m.tau_max.shape == (m.nv,)
    assert np.all(m.q_min < m.q_max) and np.all(m.qd_max > 0) and np.all(m.tau_max > 0)
    np.testing.assert_array_equal(case.plant.tau_max, m.tau_max)
    for j, name in enumerate(m.joint_names):
        jnt = case.m.joint(name)
        if np.isfinite(m.q_min[j]):
            assert case.m.jnt_limited[jnt.id]
            np.testing.assert_allclose(jnt.range, [m.q_min[j], m.q_max[j]])


# ---------------------------------------------------------------------------- kinematics


def test_frame_positions_rotations_axes(case):
    m, d = case.m, case.d
    for q, qd in case.states(1):
        case.set(q, qd)
        for frame in case.robot.task_frames:
            err = case.model.frame_position(frame) - case.plant.site_position(frame)
            assert np.abs(err).max() < KIN_TOL, frame
        for body in case.bodies:
            b = m.body(body).id
            assert np.abs(case.model.frame_position(body) - d.xpos[b]).max() < KIN_TOL
            R_mj = d.xmat[b].reshape(3, 3)
            assert np.abs(case.model.frame_rotation(body) - R_mj).max() < KIN_TOL, body
        data = case.model.pin_data
        for j, name in enumerate(case.model.joint_names):
            jid = m.joint(name).id
            # The joint's world axis is the angular part of its Jacobian column.
            axis = data.J[3:, j]
            assert np.abs(axis - d.xaxis[jid]).max() < KIN_TOL, name
            anchor = data.oMi[j + 1].translation
            assert np.abs(anchor - d.xanchor[jid]).max() < KIN_TOL, name


def test_frame_jacobians(case):
    m, d = case.m, case.d
    jac = np.zeros((3, m.nv))
    for q, qd in case.states(2):
        case.set(q, qd)
        for frame in case.robot.task_frames:
            mujoco.mj_jacSite(m, d, jac, None, m.site(frame).id)
            J = case.model.frame_jacobian(frame)
            assert J.shape == (3, case.model.nv)
            assert np.abs(J - case.cols(jac)).max() < KIN_TOL, frame
            np.testing.assert_allclose(case.model.frame_velocity(frame), J @ qd, atol=KIN_TOL)
        for body in case.bodies:
            mujoco.mj_jacBody(m, d, jac, None, m.body(body).id)
            assert np.abs(case.model.frame_jacobian(body) - case.cols(jac)).max() < KIN_TOL


def test_frame_bias_is_jdot_qd(case):
    """Jdot qd against a central difference of J(q) qd along qd, and against MuJoCo."""
    m, d = case.m, case.d
    jdot = np.zeros((3, m.nv))
    model = case.model
    for q, qd in case.states(3):
        frames = case.robot.task_frames
        velocity = {}
        for sign in (+1, -1):
            model.update(q + sign * FD_EPS * qd, qd)
            velocity[sign] = {f: model.frame_jacobian(f) @ qd for f in frames}
        case.set(q, qd)
        for frame in frames:
            fd = (velocity[+1][frame] - velocity[-1][frame]) / (2 * FD_EPS)
            bias = model.frame_bias(frame)
            assert np.abs(bias - fd).max() < FD_TOL, frame
            sid = m.site(frame).id
            mujoco.mj_jacDot(m, d, jdot, None, d.site_xpos[sid], m.site_bodyid[sid])
            assert np.abs(bias - case.cols(jdot) @ qd).max() < KIN_TOL * (1 + np.abs(bias).max())


def test_center_of_mass(case):
    m, d = case.m, case.d
    moving = [b for b in range(1, m.nbody) if m.body_weldid[b] != 0]
    mass = m.body_mass[moving]
    jac = np.zeros((3, m.nv))
    for q, qd in case.states(4):
        case.set(q, qd)
        com = (mass[:, None] * d.xipos[moving]).sum(axis=0) / mass.sum()
        assert np.abs(case.model.com() - com).max() < KIN_TOL
        Jcom = np.zeros((3, m.nv))
        for b, mb in zip(moving, mass):
            mujoco.mj_jacBodyCom(m, d, jac, None, b)
            Jcom += mb * jac
        Jcom /= mass.sum()
        assert np.abs(case.model.com_jacobian() - case.cols(Jcom)).max() < KIN_TOL
        # com drift: d/dt (Jcom qd) along qd.
        v = []
        for sign in (+1, -1):
            case.model.update(q + sign * FD_EPS * qd, qd)
            v.append(case.model.com_jacobian() @ qd)
        case.model.update(q, qd)
        assert np.abs(case.model.com_bias() - (v[0] - v[1]) / (2 * FD_EPS)).max() < FD_TOL


# ---------------------------------------------------------------------------- dynamics


def test_mass_matrix_and_nonlinear_effects(case):
    m, d = case.m, case.d
    full = np.zeros((m.nv, m.nv))
    for q, qd in case.states(5):
        case.set(q, qd)
        mujoco.mj_fullM(m, d, full)
        M_mj = full[np.ix_(case.dofs, case.dofs)]
        M = case.model.mass_matrix()
        assert M.shape == (case.model.nv, case.model.nv)
        np.testing.assert_array_equal(M, M.T)
        assert np.abs(M - M_mj).max() < DYN_RTOL * np.abs(M_mj).max()
        h_mj = d.qfrc_bias[case.dofs]
        h = case.model.nonlinear_effects()
        assert np.abs(h - h_mj).max() < DYN_RTOL * max(1.0, np.abs(h_mj).max())


def test_inverse_dynamics_reproduces_acceleration_in_mujoco(case):
    rng = np.random.default_rng(6)
    for q, qd in case.states(6):
        case.set(q, qd)
        qdd = rng.normal(size=case.model.nv)
        tau = case.model.inverse_dynamics(qdd)
        M, h = case.model.mass_matrix(), case.model.nonlinear_effects()
        np.testing.assert_allclose(tau, M @ qdd + h, atol=1e-9 * (1 + np.abs(tau).max()))
        np.testing.assert_allclose(case.model.forward_dynamics(tau), qdd, atol=QDD_TOL * 10)
        assert np.all(np.abs(tau) <= case.plant.tau_max)  # no clipping by ctrlrange
        case.plant.step(tau)
        assert np.abs(case.plant.qdd - qdd).max() < QDD_TOL * (1 + np.abs(qdd).max())


def test_queries_do_not_disturb_the_tick(case):
    q, qd = next(case.states(7))
    case.model.update(q, qd)
    frame = case.robot.ee_frame
    before = (case.model.frame_bias(frame), case.model.frame_position(frame))
    case.model.inverse_dynamics(np.ones(case.model.nv))
    case.model.forward_dynamics(np.ones(case.model.nv))
    np.testing.assert_array_equal(case.model.frame_bias(frame), before[0])
    np.testing.assert_array_equal(case.model.frame_position(frame), before[1])
    np.testing.assert_array_equal(case.model.q, q)


def test_gravity_compensation_holds_the_robot_still():
    """With limits and contacts on, tau = h(q, qd) computed each step keeps the robot at rest."""
    for name in ("planar_two_arm", "panda"):
        robot = get_robot(name)
        plant = robot.plant(dt=0.01)
        assert plant.contacts() == []
        for _ in range(20):
            robot.model.update(plant.q, plant.qd)
            plant.step(robot.model.nonlinear_effects())
        assert plant.time == pytest.approx(0.2)
        assert np.abs(plant.q - robot.q_home).max() < 1e-8, name


# ---------------------------------------------------------------------------- robot facts


def test_planar_geometry_and_gravity():
    robot = get_robot("planar", n_links=4)
    m = robot.model
    m.update(np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(m.frame_position("ee"), [4.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.gravity, [0.0, -9.81, 0.0])
    assert m.total_mass == 4.0
    # Holding the horizontal arm: joint i carries the links beyond it, 1 kg each at mid-link.
    expected = [9.81 * sum(k + 0.5 - i for k in range(i, 4)) for i in range(4)]
    np.testing.assert_allclose(m.nonlinear_effects(), expected, rtol=1e-12)
    assert np.all(np.isinf(m.q_max)) and np.all(np.isinf(m.tau_max))


def test_two_arm_layout():
    robot = get_robot("planar_two_arm")
    m = robot.model
    assert m.nv == 13 and robot.ee_frames == ("left_hand", "right_hand")
    assert "hip" in robot.task_frames
    m.update(np.zeros(13), np.zeros(13))
    np.testing.assert_allclose(m.frame_position("hip"), [0.0, 3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.frame_position("left_hand"), [-5.0, 3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.frame_position("right_hand"), [5.0, 3.0, 0.0], atol=1e-12)
    # The hip moves with the torso only.
    J = m.frame_jacobian("hip")
    assert not np.any(J[:, 3:]) and np.any(J[:, :3])
    assert not np.any(m.frame_jacobian("left_hand")[:, 8:])


def test_panda_fingers_locked_and_hand_mass_in_both():
    robot = get_robot("panda")
    assert robot.model.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    mj = robot.mj_model()
    assert mj.njnt == 7 and mj.neq == 0 and mj.nu == 7
    for name in ("panda_finger_joint1", "panda_finger_joint2"):
        assert mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name) == -1
    # Link 7 carries link 8, the hand and both fingers in both models.
    hand = mj.body_subtreemass[mj.body("panda_link7").id]
    assert hand == pytest.approx(0.735522 + 0.73 + 2 * 0.015)
    assert robot.model.pin_model.inertias[7].mass == pytest.approx(hand)
    np.testing.assert_allclose(robot.model.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(robot.model.qd_max, [2.175] * 4 + [2.61] * 3)


def test_panda_touches_the_table():
    robot = get_robot("panda")
    model = robot.model
    rng = np.random.default_rng(0)
    for _ in range(2000):  # a configuration with the fingertips 2 cm into the table top
        q = model.random_configuration(rng)
        model.update(q, np.zeros(7))
        x = model.frame_position("panda_hand_tcp")
        if -0.03 < x[2] < -0.01 and 0.3 < x[0] < 0.8 and abs(x[1]) < 0.5:
            break
    else:
        pytest.fail("no configuration found")
    plant = robot.plant()
    plant.reset(q)
    contacts = plant.contacts()
    pairs = [{c.geom1, c.geom2} for c in contacts]
    assert any("table" in p and c.distance < 0 for p, c in zip(pairs, contacts)), pairs
    # Self-collisions are off: every contact involves the environment.
    assert all(p & {"table", "floor"} for p in pairs), pairs


# ---------------------------------------------------------------------------- plant


def test_plant_control_step_and_reset():
    robot = get_robot("planar", n_links=3)
    plant = robot.plant(dt=0.01)
    assert plant.n_substeps == 10 and plant.dt == pytest.approx(0.01)
    np.testing.assert_array_equal(plant.q, robot.q_home)
    plant.step(np.zeros(3))
    assert plant.time == pytest.approx(0.01)
    assert not np.allclose(plant.q, robot.q_home)  # falls under gravity
    plant.reset([0.1, 0.2, 0.3], [1.0, 0.0, 0.0])
    assert plant.time == 0.0
    np.testing.assert_array_equal(plant.q, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(plant.qd, [1.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError):
        robot.plant(dt=0.0105)
    with pytest.raises(InvalidInputError):
        robot.plant(dt=-0.01)
    assert robot.plant(dt=0.01, timestep=0.005).n_substeps == 2


def test_plant_bad_commands(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to ./MUJOCO_LOG.TXT
    robot = get_robot("planar", n_links=3)
    plant = robot.plant()
    with pytest.raises(SimulationError):
        plant.step([0.0, np.nan, 0.0])
    with pytest.raises(SimulationError):
        plant.step([np.inf, 0.0, 0.0])
    with pytest.raises(ShapeError):
        plant.step(np.zeros(4))
    with pytest.raises(SimulationError):  # MuJoCo flags the huge acceleration and resets
        plant.step(np.full(3, 1e12))
    with pytest.raises(ShapeError):
        plant.reset(np.zeros(2))


def test_plant_checks_its_model():
    robot = get_robot("planar", n_links=2)
    with pytest.raises(UnknownNameError):
        Plant(robot.mj_model(), ["joint1", "elbow"])
    spec = robot.mj_spec()
    for act in list(spec.actuators):
        spec.delete(act)
    with pytest.raises(InvalidInputError):
        Plant(spec.compile(), robot.joint_names)


def test_plant_applies_the_clipped_torque():
    """Each kind of MuJoCo torque bound (ctrlrange, forcerange, the joint's actuatorfrcrange)
    is in tau_max, and tau_applied is the command clipped to it (numpy's clip, independent)."""
    robot = get_robot("planar", n_links=3)
    spec = robot.mj_spec()
    acts = {a.name: a for a in spec.actuators}
    acts["joint1"].ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    acts["joint1"].ctrlrange = [-30.0, 50.0]  # the smaller side bounds both ways
    acts["joint2"].forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    acts["joint2"].forcerange = [-20.0, 20.0]
    spec.joint("joint3").actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
    spec.joint("joint3").actfrcrange = [-5.0, 5.0]
    plant = Plant(spec.compile(), robot.joint_names, dt=0.01)
    np.testing.assert_array_equal(plant.tau_max, [30.0, 20.0, 5.0])
    plant.reset(robot.q_home)
    np.testing.assert_array_equal(plant.tau_applied, np.zeros(3))  # nothing applied yet
    for tau in ([10.0, -3.0, 1.0], [-45.0, 25.0, -9.0], [45.0, -25.0, 9.0]):
        plant.step(tau)
        expect = np.clip(tau, [-30.0, -20.0, -5.0], [50.0, 20.0, 5.0])
        np.testing.assert_array_equal(plant.tau_applied, expect)
    free = robot.plant(dt=0.01)
    assert np.all(np.isinf(free.tau_max))
    free.step([1e3, -1e3, 5e2])
    np.testing.assert_array_equal(free.tau_applied, [1e3, -1e3, 5e2])


def test_plant_refuses_gravity_compensation():
    robot = get_robot("planar", n_links=2)
    spec = robot.mj_spec()
    spec.joint("joint2").actgravcomp = True
    with pytest.raises(InvalidInputError, match="gravity compensation") as err:
        Plant(spec.compile(), robot.joint_names)
    assert err.value.param == "model"


def test_render():
    plant = get_robot("planar", n_links=3).plant()
    img = plant.render(width=64, height=48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert img.std() > 0  # not a blank image
    with pytest.raises(UnknownNameError):
        plant.render(camera="nope", width=64, height=48)
    with pytest.raises(InvalidInputError):
        plant.render(width=10_000, height=48)
    plant.close()


# ---------------------------------------------------------------------------- bad input


def test_model_bad_input():
    model = get_robot("planar", n_links=3).model
    with pytest.raises(UnknownNameError) as info:
        model.frame_position("hand")
    assert "ee" in info.value.known
    with pytest.raises(UnknownNameError):
        model.frame_jacobian("hand")
    with pytest.raises(ShapeError):
        model.update(np.zeros(4), np.zeros(3))
    with pytest.raises(ShapeError):
        model.update(np.zeros((3, 1)), np.zeros(3))
    with pytest.raises(NonFiniteError):
        model.update([0.0, np.nan, 0.0], np.zeros(3))
    with pytest.raises(ShapeError):
        model.inverse_dynamics(np.zeros(2))
    with pytest.raises(InvalidInputError):
        RobotModel("not a model")
