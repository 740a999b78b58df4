"""wbc.tasks orientation and pose tasks: SE(3) geometry against finite differences, the log
maps against their inverses (exp) and scipy, the laws, and a closed loop in MuJoCo.

Tolerances as in tests/test_tasks.py (central differences: truncation ~h², round-off
~1e-16/h).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, NonFiniteError, UnknownNameError
from wbc.robots import example_robot_data_dir, get_robot, robot_from_urdf
from wbc.robots._pin import pin
from wbc.solvers import Gaussian, Problem, TaskTerm, get_solver
from wbc.tasks import (
    DefaultPrior,
    FrameProMPTask,
    OrientationAttractor,
    OrientationTask,
    PoseAttractor,
    PoseTask,
    orientation_error,
    pose_error,
)

FD_STEP = 1e-6
FD_JAC_TOL = 1e-7
FD_TIME_STEP = 1e-5
FD_BIAS_TOL = 1e-6
FD2_TIME_STEP = 1e-5
FD2_TOL = 1e-5


@pytest.fixture(scope="module")
def ur5():
    return robot_from_urdf(
        example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf",
        ee_frames="tool0",
        q_home=[0.0, -1.2, 1.6, -1.9, -1.5708, 0.0],
        dt=0.01,
    )


@pytest.fixture(scope="module")
def panda():
    return get_robot("panda")


def _state(model, seed):
    rng = np.random.default_rng(seed)
    return (
        model.random_configuration(rng),
        rng.standard_normal(model.nv),
        rng.standard_normal(model.nv),
    )


def _velocity(task, model, q, qd):
    """[v; ω] rows of the task at (q, qd): the frame's twist in world axes from Pinocchio's
    spatial velocity, computed here without the task's Jacobian."""
    model.update(q, qd)
    T = task.placement(model)
    fid = model.frame_id(task.frame)
    v = pin.getFrameVelocity(model.pin_model, model.pin_data, fid, pin.ReferenceFrame.LOCAL)
    R = T[:3, :3]
    full = np.concatenate((R @ v.linear, R @ v.angular))
    return full[task._rows]


def _increment(task, Tp, Tm, h):
    """Finite-difference twist rows between two placements 2h apart: (p⁺ − p⁻)/2h and
    log3(R⁺ R⁻ᵀ)/2h (world axes)."""
    lin = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
    ang = np.asarray(pin.log3(Tp[:3, :3] @ Tm[:3, :3].T)) / (2 * h)
    return np.concatenate((lin, ang))[task._rows]


def _tasks(robot):
    ee = robot.ee_frame
    return [
        OrientationTask("rot", ee),
        PoseTask("pose", ee),
        PoseTask("mid", robot.task_frames[-1]),
    ]


@pytest.mark.parametrize("robot_name", ["ur5", "panda"])
@pytest.mark.parametrize("seed", [0, 1])
def test_jacobian_is_the_twist_of_the_frame(robot_name, seed, request):
    """Column j of J against the finite-difference twist of q ± h e_j."""
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    q, qd, _ = _state(model, seed)
    for task in _tasks(robot):
        task.bind(model)
        model.update(q, qd)
        J = task.compute_jacobian(model)
        assert J.shape == (task.dim, model.nv)
        np.testing.assert_allclose(J @ qd, _velocity(task, model, q, qd), atol=1e-12)
        J_fd = np.empty_like(J)
        for j in range(model.nv):
            dq = np.zeros(model.nv)
            dq[j] = FD_STEP
            model.update(q + dq, qd)
            Tp = task.placement(model)
            model.update(q - dq, qd)
            Tm = task.placement(model)
            J_fd[:, j] = _increment(task, Tp, Tm, FD_STEP)
        np.testing.assert_allclose(J, J_fd, atol=FD_JAC_TOL, err_msg=task.name)


@pytest.mark.parametrize("robot_name", ["ur5", "panda"])
def test_bias_is_jdot_qd_and_the_term_predicts_the_acceleration(robot_name, request):
    """bias = d/dt (J(q + t q̇) q̇), and J q̈ + bias = d/dt [v; ω] along
    q(t) = q + t q̇ + ½ t² q̈ (central differences of the twist)."""
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    q, qd, qdd = _state(model, 2)
    for task in _tasks(robot):
        task.bind(model)
        model.update(q, qd)
        b = task.compute_bias(model)
        h = FD_TIME_STEP
        model.update(q + h * qd, qd)
        Jp = task.compute_jacobian(model)
        model.update(q - h * qd, qd)
        Jm = task.compute_jacobian(model)
        b_fd = (Jp - Jm) @ qd / (2 * h)
        np.testing.assert_allclose(b, b_fd, atol=FD_BIAS_TOL * (1 + np.abs(b_fd).max()))

        model.update(q, qd)
        J = task.compute_jacobian(model)
        pred = J @ qdd + b
        h = FD2_TIME_STEP
        tw = [_velocity(task, model, q + s * qd + 0.5 * s**2 * qdd, qd + s * qdd) for s in (-h, h)]
        acc_fd = (tw[1] - tw[0]) / (2 * h)
        np.testing.assert_allclose(pred, acc_fd, atol=FD2_TOL * (1 + np.abs(acc_fd).max()))


def test_position_carries_the_rotation(ur5):
    model = ur5.model
    q, qd, _ = _state(model, 3)
    model.update(q, qd)
    task = PoseTask("pose", "tool0").bind(model)
    x = task.compute_position(model)
    T = task.placement(model)
    np.testing.assert_allclose(x[:3], model.frame_position("tool0"), atol=1e-15)
    np.testing.assert_allclose(pin.exp3(x[3:]), T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], model.frame_rotation("tool0"), atol=1e-15)


# ------------------------------------------------------------------------------ the errors


def _random_pose(rng, scale=1.0):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = scale * rng.standard_normal(3)
    return T


def test_orientation_error_is_the_rotation_vector():
    rng = np.random.default_rng(4)
    for _ in range(20):
        R, R_t = (Rotation.random(random_state=rng).as_matrix() for _ in range(2))
        e = orientation_error(R_t, R)
        np.testing.assert_allclose(Rotation.from_rotvec(e).as_matrix() @ R, R_t, atol=1e-12)
        np.testing.assert_allclose(e, Rotation.from_matrix(R_t @ R.T).as_rotvec(), atol=1e-10)
        assert np.linalg.norm(e) <= np.pi + 1e-12
    np.testing.assert_array_equal(orientation_error(np.eye(3), np.eye(3)), np.zeros(3))


def test_pose_errors_are_the_inverses_of_their_exponentials():
    rng = np.random.default_rng(5)
    for _ in range(20):
        T, T_t = _random_pose(rng), _random_pose(rng)
        e = pose_error(T_t, T, "decoupled")
        np.testing.assert_allclose(T[:3, 3] + e[:3], T_t[:3, 3], atol=1e-12)
        np.testing.assert_allclose(pin.exp3(e[3:]) @ T[:3, :3], T_t[:3, :3], atol=1e-12)
        xi = pose_error(T_t, T, "se3")
        R = T[:3, :3]
        local = pin.Motion(R.T @ xi[:3], R.T @ xi[3:])  # back into the frame's axes
        np.testing.assert_allclose(T @ pin.exp6(local).homogeneous, T_t, atol=1e-10)
        # the same rotation part either way
        np.testing.assert_allclose(xi[3:], e[3:], atol=1e-10)


def test_pose_errors_agree_to_first_order():
    rng = np.random.default_rng(6)
    T = _random_pose(rng)
    for delta in (1e-2, 1e-3):
        d = pin.Motion(delta * rng.standard_normal(3), delta * rng.standard_normal(3))
        T_t = T @ pin.exp6(d).homogeneous
        gap = np.abs(pose_error(T_t, T, "se3") - pose_error(T_t, T, "decoupled")).max()
        assert gap < 10 * delta**2


# ------------------------------------------------------------------------------ the laws


def test_orientation_attractor_law(ur5):
    model = ur5.model
    q, qd, _ = _state(model, 7)
    model.update(q, qd)
    R_t = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    att = OrientationAttractor("rot", "tool0", R_t, kp=[10.0, 20.0, 30.0], cov=2e-3)
    term = att.compute_term(model, 0.0)
    R = model.frame_rotation("tool0")
    omega = _velocity(att, model, q, qd)
    e = Rotation.from_matrix(R_t @ R.T).as_rotvec()
    kp = np.array([10.0, 20.0, 30.0])
    np.testing.assert_allclose(term.target.mean, kp * e - 2 * np.sqrt(kp) * omega, atol=1e-9)
    np.testing.assert_allclose(term.target.cov, 2e-3 * np.eye(3))
    assert term.J.shape == (3, model.nv)


@pytest.mark.parametrize("error", ["decoupled", "se3"])
def test_pose_attractor_law(ur5, error):
    model = ur5.model
    q, qd, _ = _state(model, 8)
    model.update(q, qd)
    T_t = _random_pose(np.random.default_rng(9), 0.3)
    att = PoseAttractor("pose", "tool0", pin.SE3(T_t), kp=25.0, kd=3.0, error=error)
    term = att.compute_term(model, 0.0)
    T = att.placement(model)
    twist = _velocity(att, model, q, qd)
    np.testing.assert_allclose(
        term.target.mean, 25.0 * pose_error(T_t, T, error) - 3.0 * twist, atol=1e-9
    )
    # (p, R) and (4, 4) targets are the same target
    same = PoseAttractor("p2", "tool0", (T_t[:3, 3], T_t[:3, :3]), kp=25.0, kd=3.0, error=error)
    np.testing.assert_allclose(same.compute_term(model, 0.0).target.mean, term.target.mean)


def test_promp_position_with_attractor_orientation_is_one_pose_term(ur5):
    """A position task (here a ProMP-style law) and an orientation attractor on one frame:
    the Bayesian combination of the two terms equals that of the stacked 6-D term with the
    block-diagonal covariance."""
    model = ur5.model
    q, qd, _ = _state(model, 10)
    model.update(q, qd)

    class Law:
        n_dims = 3

        def acceleration(self, t, y):
            return Gaussian(-4.0 * y[:3] - y[3:], 0.02 * np.eye(3))

    pos = FrameProMPTask("pos", "tool0", Law())
    rot = OrientationAttractor("rot", "tool0", np.eye(3), kp=9.0, cov=5e-3)
    a, b = pos.compute_term(model, 0.1), rot.compute_term(model, 0.1)
    cov = np.zeros((6, 6))
    cov[:3, :3], cov[3:, 3:] = a.target.cov, b.target.cov
    stacked = TaskTerm(
        "pose",
        np.vstack((a.J, b.J)),
        np.concatenate((a.bias, b.bias)),
        Gaussian(np.concatenate((a.target.mean, b.target.mean)), cov),
    )
    prior = Gaussian(np.zeros(model.nv), 30.0**2 * np.eye(model.nv))
    solver = get_solver("bayesian")
    two = solver.solve(Problem(prior, [a, b])).qdd
    one = solver.solve(Problem(prior, [stacked])).qdd
    np.testing.assert_allclose(two, one, rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("error", ["decoupled", "se3"])
def test_pose_attractor_reaches_the_pose_in_mujoco(ur5, error):
    """Closed loop on the simulated UR5: from home to a pose 10 cm and 0.5 rad away."""
    model = ur5.model
    model.update(ur5.q_home, np.zeros(model.nv))
    T0 = np.eye(4)
    T0[:3, :3] = model.frame_rotation("tool0")
    T0[:3, 3] = model.frame_position("tool0")
    T_t = T0.copy()
    T_t[:3, 3] += [0.05, -0.05, 0.07]
    T_t[:3, :3] = Rotation.from_rotvec([0.0, 0.3, 0.4]).as_matrix() @ T0[:3, :3]
    att = PoseAttractor("pose", "tool0", T_t, kp=60.0, error=error)
    ctrl = Controller(model, DefaultPrior(kd=2.0, sigma=30.0), [att], "bayesian", dt=0.01)
    roll = simulate(ur5, ctrl, duration=1.5, record=("tasks",))
    x = roll.task_positions["pose"][-1]
    assert np.linalg.norm(x[:3] - T_t[:3, 3]) < 2e-3
    assert np.linalg.norm(orientation_error(T_t[:3, :3], pin.exp3(x[3:]))) < 5e-3


# ------------------------------------------------------------------------------ input


def test_input_errors(ur5):
    with pytest.raises(InvalidInputError, match="rotation"):
        OrientationAttractor("r", "tool0", 2 * np.eye(3), kp=1.0)
    with pytest.raises(InvalidInputError, match="rotation"):
        OrientationAttractor("r", "tool0", np.diag([1.0, 1.0, -1.0]), kp=1.0)
    with pytest.raises(InvalidInputError) as info:
        PoseAttractor("p", "tool0", np.ones((3, 3)), kp=1.0)
    assert info.value.param == "target"
    bad_row = np.eye(4)
    bad_row[3, 0] = 1.0
    with pytest.raises(InvalidInputError, match="homogeneous"):
        PoseAttractor("p", "tool0", bad_row, kp=1.0)
    with pytest.raises(UnknownNameError):
        PoseAttractor("p", "tool0", np.eye(4), kp=1.0, error="euler")
    with pytest.raises(InvalidInputError) as info:
        OrientationAttractor("r", "tool0", np.eye(3), kp=-1.0)
    assert info.value.param == "kp"
    with pytest.raises(UnknownNameError):
        OrientationTask("r", "no_such_frame").bind(ur5.model)
    model = ur5.model
    model.update(ur5.q_home, np.zeros(model.nv))
    att = OrientationAttractor("r", "tool0", lambda t: np.full((3, 3), np.nan), kp=1.0)
    with pytest.raises(NonFiniteError) as info:
        att.compute_term(model, 0.5)
    assert info.value.param == "r.target(0.5)"
