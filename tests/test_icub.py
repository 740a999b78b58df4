"""The iCub: its Pinocchio model held against its MuJoCo model.

Both are read from the same rewritten URDF (``wbc.robots._icub.urdf_text``: meshes removed,
inertias repaired, a ``ground`` root added) by two parsers, and the legs and neck are locked
by two different mechanisms (Pinocchio's ``buildReducedModel``; deleted MuJoCo joints), so
agreement checks the rewriting, the locking, the frame conventions and the joint mapping.

Tolerances (and why):

* ``KIN_TOL`` 1e-9 [m], [m/rad], [-] for positions, rotations, joint axes and Jacobians: the
  same rigid-body chain in double precision; observed <= 1e-15.
* ``DYN_RTOL`` 1e-9, relative to the largest entry, for M and h: the same inertias in two
  algorithms (MuJoCo diagonalises the URDF inertias and sums the locked bodies itself);
  observed <= 1e-14.
* ``QDD_TOL`` 1e-8 (1 + |qdd|) [rad/s^2]: MuJoCo solves M qdd = tau - h with its own
  factorisation; the error is about cond(M) eps |qdd|, cond(M) <= 1e4 here; observed 1e-11.
* ``FD_TOL`` 1e-6 [m/s^2] for Jdot qd against a central difference with step ``FD_EPS``
  1e-5 [s] along qd (truncation ~ 1e-9, round-off ~ 1e-10).
* total mass: 1e-12 relative.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported

import mujoco
import numpy as np
import pytest

from wbc.errors import InvalidInputError, UnknownNameError
from wbc.robots import _icub, get_robot

KIN_TOL = 1e-9
DYN_RTOL = 1e-9
QDD_TOL = 1e-8
FD_EPS = 1e-5
FD_TOL = 1e-6
N_STATES = 4


class Case:
    """The iCub, and a plant with MuJoCo's constraints (limits, contacts) switched off."""

    def __init__(self):
        self.robot = get_robot("icub")
        self.model = self.robot.model
        self.plant = self.robot.plant()
        self.m = self.plant.model
        self.d = self.plant.data
        self.m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self.dofs = np.array([self.m.joint(j).dofadr[0] for j in self.model.joint_names])
        self.bodies = [
            self.m.body(b).name
            for b in range(1, self.m.nbody)
            if self.m.body(b).name in self.model.frame_names
        ]

    def states(self, seed: int):
        """Random states: q uniform within the joint limits, qd ~ N(0, 1)."""
        rng = np.random.default_rng(seed)
        for _ in range(N_STATES):
            yield self.model.random_configuration(rng), rng.normal(size=self.model.nv)

    def set(self, q, qd) -> None:
        self.model.update(q, qd)
        self.plant.reset(q, qd)

    def cols(self, jac: np.ndarray) -> np.ndarray:
        return jac[:, self.dofs]


@pytest.fixture(scope="module")
def case() -> Case:
    return Case()


# ---------------------------------------------------------------------------- structure


def test_joints_frames_and_sites(case):
    model, m = case.model, case.m
    assert model.nq == model.nv == 17 == case.plant.nv == m.nv == m.nu
    assert model.joint_names == _icub.TORSO_JOINTS + _icub.LEFT_ARM + _icub.RIGHT_ARM
    assert case.plant.joint_names == model.joint_names
    for name in _icub.LOCKED_JOINTS:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name) == -1
        assert not model.pin_model.existJointName(name)
    assert case.robot.ee_frames == ("l_gripper", "r_gripper")
    for frame in case.robot.task_frames:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, frame) >= 0
    assert {"l_hand", "r_hand", "hip", "chest", "root_link"} <= set(model.frame_names)
    assert len(case.bodies) > 30  # every URDF link is a body in both models


def test_total_mass(case):
    """The moving mass: torso links, chest (with the locked head and neck), both arms."""
    moving = case.m.body_weldid != 0
    mj = case.m.body_mass[moving].sum()
    assert case.model.total_mass == pytest.approx(mj, rel=1e-12)
    assert case.model.total_mass == pytest.approx(10.97487, abs=1e-9)


def test_inertias_repaired_and_positive_definite(case):
    """Every moving body's inertia is positive definite, in both models, and equal."""
    assert {"l_ankle_2", "head", "root_link", "l_wrist_1"} <= set(_icub.repaired_links())
    for i in range(1, case.model.pin_model.njoints):
        inertia = case.model.pin_model.inertias[i]
        assert np.linalg.eigvalsh(inertia.inertia).min() > 0
    massive = (case.m.body_weldid != 0) & (case.m.body_mass > 0)  # not the frame links
    assert np.all(case.m.body_inertia[massive] > 0)
    # A repaired point mass becomes a 1 cm solid sphere; a valid inertia is unchanged.
    np.testing.assert_array_equal(_icub.repair_inertia(2.0, np.zeros((3, 3))), np.eye(3) * 8e-5)
    good = np.diag([1e-3, 2e-3, 2.5e-3])
    np.testing.assert_array_equal(_icub.repair_inertia(1.0, good), good)
    bad = np.diag([-1e-20, 0.0, 1e-3])
    e = np.linalg.eigvalsh(_icub.repair_inertia(1.0, bad))
    assert e.min() >= 4e-5 and e[0] + e[1] >= e[2]


def test_no_damping_armature_friction(case):
    assert not np.any(case.m.dof_damping) and not np.any(case.m.dof_armature)
    assert not np.any(case.m.dof_frictionloss) and not np.any(case.m.jnt_actfrclimited)


def test_limits(case):
    m = case.model
    assert np.all(m.q_min < m.q_max) and np.all(np.isfinite(m.q_min))
    np.testing.assert_array_equal(case.plant.tau_max, m.tau_max)
    assert m.tau_max[0] == 36.0 and m.tau_max[7] == 0.45  # torso_pitch, l_wrist_prosup
    for j, name in enumerate(m.joint_names):
        jnt = case.m.joint(name)
        assert case.m.jnt_limited[jnt.id]
        np.testing.assert_allclose(jnt.range, [m.q_min[j], m.q_max[j]])
    assert np.all(case.robot.q_home >= m.q_min) and np.all(case.robot.q_home <= m.q_max)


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
            assert np.abs(case.model.frame_position(body) - d.xpos[b]).max() < KIN_TOL, body
            R_mj = d.xmat[b].reshape(3, 3)
            assert np.abs(case.model.frame_rotation(body) - R_mj).max() < KIN_TOL, body
        data = case.model.pin_data
        for j, name in enumerate(case.model.joint_names):
            jid = m.joint(name).id
            assert np.abs(data.J[3:, j] - d.xaxis[jid]).max() < KIN_TOL, name
            assert np.abs(data.oMi[j + 1].translation - d.xanchor[jid]).max() < KIN_TOL, name


def test_frame_jacobians(case):
    m, d = case.m, case.d
    jac = np.zeros((3, m.nv))
    for q, qd in case.states(2):
        case.set(q, qd)
        for frame in case.robot.task_frames:
            mujoco.mj_jacSite(m, d, jac, None, m.site(frame).id)
            J = case.model.frame_jacobian(frame)
            assert np.abs(J - case.cols(jac)).max() < KIN_TOL, frame
        for body in case.bodies:
            mujoco.mj_jacBody(m, d, jac, None, m.body(body).id)
            assert np.abs(case.model.frame_jacobian(body) - case.cols(jac)).max() < KIN_TOL
        # The hip is fixed (the base); the left hand does not move with the right arm.
        assert not np.any(case.model.frame_jacobian("hip"))
        assert not np.any(case.model.frame_jacobian("l_gripper")[:, 10:])


def test_frame_bias_is_jdot_qd(case):
    m, d = case.m, case.d
    jdot = np.zeros((3, m.nv))
    model = case.model
    frames = case.robot.task_frames
    for q, qd in case.states(3):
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


# ---------------------------------------------------------------------------- dynamics


def test_mass_matrix_and_nonlinear_effects(case):
    m, d = case.m, case.d
    full = np.zeros((m.nv, m.nv))
    for q, qd in case.states(5):
        case.set(q, qd)
        mujoco.mj_fullM(m, d, full)
        M_mj = full[np.ix_(case.dofs, case.dofs)]
        M = case.model.mass_matrix()
        assert np.abs(M - M_mj).max() < DYN_RTOL * np.abs(M_mj).max()
        h_mj = d.qfrc_bias[case.dofs]
        h = case.model.nonlinear_effects()
        assert np.abs(h - h_mj).max() < DYN_RTOL * max(1.0, np.abs(h_mj).max())


def test_inverse_dynamics_reproduces_acceleration_in_mujoco(case):
    rng = np.random.default_rng(6)
    for q, qd in case.states(6):
        qd = 0.3 * qd  # keep the wrist torques inside their 0.45-0.65 N m limits
        case.set(q, qd)
        qdd = 0.3 * rng.normal(size=case.model.nv)
        tau = case.model.inverse_dynamics(qdd)
        assert np.all(np.abs(tau) <= case.plant.tau_max)  # no clipping by ctrlrange
        case.plant.step(tau)
        assert np.abs(case.plant.qdd - qdd).max() < QDD_TOL * (1 + np.abs(qdd).max())


# ---------------------------------------------------------------------------- the scene


def test_home_pose_scene():
    """At home the hip is 0.5975 m up, the soles on the floor, the hands in front, above
    the table; gravity compensation (limits and contacts on) holds the robot still."""
    robot = get_robot("icub")
    model = robot.model
    model.update(robot.q_home, np.zeros(17))
    np.testing.assert_allclose(model.frame_position("hip"), [0, 0, _icub.HIP_HEIGHT], atol=1e-12)
    left, right = model.frame_position("l_gripper"), model.frame_position("r_gripper")
    assert left[0] > 0.2 and right[0] > 0.2 and left[1] > 0.1 > -0.1 > right[1]
    assert left[2] > _icub.TABLE_HEIGHT + 0.1
    mj = robot.mj_model()
    data = mujoco.MjData(mj)
    mujoco.mj_forward(mj, data)
    for sole in ("l_sole", "r_sole"):
        assert abs(data.body(sole).xpos[2]) < 0.005
    plant = robot.plant(dt=0.01)
    assert plant.contacts() == []
    for _ in range(20):
        model.update(plant.q, plant.qd)
        plant.step(model.nonlinear_effects())
    assert np.abs(plant.q - robot.q_home).max() < 1e-8


def test_palm_touches_the_table():
    """A palm pushed into the table top makes a contact between the hand and the table."""
    robot = get_robot("icub")
    model = robot.model
    rng = np.random.default_rng(0)
    for _ in range(5000):
        q = model.random_configuration(rng)
        model.update(q, np.zeros(17))
        x = model.frame_position("l_gripper")
        if -0.015 < x[2] - _icub.TABLE_HEIGHT < -0.005 and 0.25 < x[0] < 0.55:
            break
    else:
        pytest.fail("no configuration found")
    plant = robot.plant()
    plant.reset(q)
    hits = [c for c in plant.contacts() if {c.geom1, c.geom2} == {"l_hand_palm", "table"}]
    assert hits and min(c.distance for c in hits) < 0
    assert all({c.geom1, c.geom2} & {"table", "floor"} for c in plant.contacts())


# ---------------------------------------------------------------------------- bad input


def test_unknown_names():
    robot = get_robot("icub")
    with pytest.raises(UnknownNameError) as info:
        robot.model.frame_position("left_hand")
    assert "l_gripper" in info.value.known
    with pytest.raises(UnknownNameError):
        robot.plant().site_position("left_hand")
    with pytest.raises(InvalidInputError):
        get_robot("icub", n_links=3)
    with pytest.raises(UnknownNameError):
        get_robot("icub2")
