"""wbc.tasks: geometry against finite differences, control laws, priors, input checks."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.errors import (
    InvalidInputError,
    NonFiniteError,
    NotPSDError,
    ShapeError,
    UnknownNameError,
)
from wbc.robots import get_robot
from wbc.solvers import Gaussian, TaskTerm
from wbc.tasks import (
    Attractor,
    ComAttractor,
    ComProMPTask,
    DefaultPrior,
    FrameProMPTask,
    FrameTask,
    JointPrior,
    JointProMPTask,
    Posture,
    Task,
)

#: Central-difference step [rad] for Jacobians: truncation ~h² ≈ 1e-12, round-off ~1e-16/h.
FD_STEP = 1e-6
#: Tolerance of a central-difference Jacobian (observed ~1e-10).
FD_JAC_TOL = 1e-7
#: Step [s] along q(t) = q + t qd (+ ½ t² qdd) for the drift; tolerance relative to 1 + |b|.
FD_TIME_STEP = 1e-5
FD_BIAS_TOL = 1e-6
#: Second difference of x(t) needs a larger step (round-off ~1e-16 / h²).
FD2_TIME_STEP = 1e-4
FD2_TOL = 1e-5


class StandIn:
    """A controller with the ProMPController interface: records its calls, returns a fixed
    mean (K y + k with a known K) and covariance."""

    def __init__(self, d: int, dt: float = 0.01, gain: float = 3.0):
        self.n_dims = d
        self.dt = dt
        self.gain = gain
        self.calls: list[tuple[float, np.ndarray]] = []

    def acceleration(self, t, y):
        y = np.asarray(y, dtype=float)
        self.calls.append((float(t), y.copy()))
        d = self.n_dims
        return Gaussian(-self.gain * y[:d] - y[d:] + t, 0.5 * np.eye(d))


@pytest.fixture(scope="module")
def planar():
    return get_robot("planar", n_links=7)


@pytest.fixture(scope="module")
def panda():
    return get_robot("panda")


@pytest.fixture(scope="module")
def two_arm():
    return get_robot("planar_two_arm")


def _tasks(robot):
    """One task of every kind on ``robot`` (geometry varies by axes and joint subsets)."""
    n = robot.model.nv
    ee = robot.ee_frame
    some = list(robot.joint_names[1 : min(4, n)])
    return [
        Attractor("att_xyz", ee, np.zeros(3), kp=10.0),
        Attractor("att_zx", ee, np.zeros(2), kp=10.0, axes=(2, 0)),
        FrameProMPTask("pm_xy", ee, StandIn(2), axes=(0, 1)),
        FrameProMPTask("pm_y", robot.task_frames[-1], StandIn(1), axes=(1,)),
        ComAttractor("com", np.zeros(3), kp=4.0),
        ComProMPTask("com_pm", StandIn(2), axes=(0, 2)),
        Posture("posture", np.zeros(n), kp=1.0),
        JointProMPTask("joints", StandIn(len(some)), joints=some),
        Posture("posture_idx", np.zeros(2), kp=1.0, joints=[n - 1, 0]),
    ]


def _state(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.model.random_configuration(rng)
    qd = rng.standard_normal(robot.model.nv)
    qdd = rng.standard_normal(robot.model.nv)
    return q, qd, qdd


ROBOTS = ["planar", "panda", "two_arm"]


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("seed", [0, 1])
def test_jacobian_matches_finite_differences(robot_name, seed, request):
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    q, qd, _ = _state(robot, seed)
    for task in _tasks(robot):
        task.bind(model)
        model.update(q, qd)
        J = task.compute_jacobian(model).copy()
        assert J.shape == (task.dim, model.nv), task.name
        J_fd = np.empty_like(J)
        for j in range(model.nv):
            dq = np.zeros(model.nv)
            dq[j] = FD_STEP
            model.update(q + dq, qd)
            xp = task.compute_position(model).copy()
            model.update(q - dq, qd)
            xm = task.compute_position(model).copy()
            J_fd[:, j] = (xp - xm) / (2 * FD_STEP)
        np.testing.assert_allclose(J, J_fd, atol=FD_JAC_TOL, err_msg=task.name)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("seed", [0, 1])
def test_bias_is_jdot_qd_along_a_trajectory(robot_name, seed, request):
    """``bias = J̇ q̇``: (J(q + h q̇) − J(q − h q̇)) q̇ / 2h, i.e. d/dt of J along q(t) = q + t q̇."""
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    q, qd, _ = _state(robot, seed)
    h = FD_TIME_STEP
    for task in _tasks(robot):
        task.bind(model)
        model.update(q, qd)
        b = task.compute_bias(model).copy()
        model.update(q + h * qd, qd)
        Jp = task.compute_jacobian(model).copy()
        model.update(q - h * qd, qd)
        Jm = task.compute_jacobian(model).copy()
        b_fd = (Jp - Jm) @ qd / (2 * h)
        tol = FD_BIAS_TOL * (1.0 + np.abs(b_fd).max())
        np.testing.assert_allclose(b, b_fd, atol=tol, err_msg=task.name)


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_term_predicts_the_task_acceleration(robot_name, request):
    """``J q̈ + bias`` = the second time derivative of x(q(t)), q(t) = q + t q̇ + ½ t² q̈."""
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    q, qd, qdd = _state(robot, 3)
    h = FD2_TIME_STEP
    for task in _tasks(robot):
        model.update(q, qd)
        term = task.compute_term(model, 0.1)
        assert isinstance(term, TaskTerm)
        assert term.name == task.name
        pred = term.J @ qdd + term.bias
        xs = []
        for s in (-h, 0.0, h):
            model.update(q + s * qd + 0.5 * s**2 * qdd, qd + s * qdd)
            xs.append(task.compute_position(model).copy())
        xdd_fd = (xs[0] - 2 * xs[1] + xs[2]) / h**2
        tol = FD2_TOL * (1.0 + np.abs(xdd_fd).max())
        np.testing.assert_allclose(pred, xdd_fd, atol=tol, err_msg=task.name)


def test_frame_task_rows_are_the_model_rows(panda):
    model = panda.model
    q, qd, _ = _state(panda, 5)
    model.update(q, qd)
    f = panda.ee_frame
    task = Attractor("a", f, np.zeros(2), kp=1.0, axes=(2, 0)).bind(model)
    np.testing.assert_array_equal(task.compute_position(model), model.frame_position(f)[[2, 0]])
    np.testing.assert_array_equal(task.compute_jacobian(model), model.frame_jacobian(f)[[2, 0]])
    np.testing.assert_array_equal(task.compute_bias(model), model.frame_bias(f)[[2, 0]])
    com = ComAttractor("c", np.zeros(3), kp=1.0).bind(model)
    np.testing.assert_array_equal(com.compute_position(model), model.com())
    np.testing.assert_array_equal(com.compute_jacobian(model), model.com_jacobian())


# ---------------------------------------------------------------------------------- laws


def test_attractor_law(planar):
    model = planar.model
    q, qd, _ = _state(planar, 7)
    model.update(q, qd)
    target = np.array([1.0, 2.0])
    task = Attractor("reach", "ee", target, kp=25.0, cov=2e-3, axes=(0, 1))
    term = task.compute_term(model, 0.0)
    x = model.frame_position("ee")[:2]
    xd = model.frame_jacobian("ee")[:2] @ qd
    assert task.kd == pytest.approx(10.0)  # 2 sqrt(kp)
    np.testing.assert_allclose(term.target.mean, 25.0 * (target - x) - 10.0 * xd, rtol=1e-12)
    np.testing.assert_allclose(term.target.cov, 2e-3 * np.eye(2))
    # Per-axis gains, explicit kd, a callable target and a time-varying covariance.
    task = Attractor(
        "reach",
        "ee",
        lambda t: target * t,
        kp=[4.0, 9.0],
        kd=[1.0, 0.0],
        cov=lambda t: 1e-3 + t,
        axes=(0, 1),
    )
    term = task.compute_term(model, 0.5)
    np.testing.assert_allclose(
        term.target.mean, [4.0, 9.0] * (0.5 * target - x) - [1.0, 0.0] * xd, rtol=1e-12
    )
    np.testing.assert_allclose(term.target.cov, 0.501 * np.eye(2))
    np.testing.assert_allclose(task.cov(0.25), 0.251 * np.eye(2))
    np.testing.assert_allclose(task.target(0.25), 0.25 * target)


def test_posture_law_on_a_joint_subset(planar):
    model = planar.model
    q, qd, _ = _state(planar, 8)
    model.update(q, qd)
    task = Posture("p", [0.1, 0.2], kp=4.0, cov=[1.0, 2.0], joints=["joint3", "joint1"])
    term = task.compute_term(model, 0.0)
    idx = [2, 0]
    np.testing.assert_array_equal(term.J, np.eye(7)[idx])
    np.testing.assert_array_equal(term.bias, np.zeros(2))
    np.testing.assert_allclose(
        term.target.mean, 4.0 * (np.array([0.1, 0.2]) - q[idx]) - 4.0 * qd[idx]
    )
    np.testing.assert_allclose(term.target.cov, np.diag([1.0, 2.0]))


def test_promp_tasks_pass_the_task_state_to_their_controller(planar):
    model = planar.model
    q, qd, _ = _state(planar, 9)
    model.update(q, qd)
    ctrl = StandIn(2)
    task = FrameProMPTask("ee", "ee", ctrl, axes=(1, 0), t_start=0.2)
    term = task.compute_term(model, 0.5)
    x = model.frame_position("ee")[[1, 0]]
    xd = model.frame_jacobian("ee")[[1, 0]] @ qd
    (t, y) = ctrl.calls[-1]
    assert t == pytest.approx(0.3)  # t − t_start
    np.testing.assert_allclose(y, np.concatenate([x, xd]), rtol=1e-12)
    np.testing.assert_allclose(term.target.mean, -3.0 * x - xd + 0.3, rtol=1e-12)
    task.compute_term(model, 0.1)  # before the start: the primitive's time 0
    assert ctrl.calls[-1][0] == 0.0

    jc = StandIn(3)
    jt = JointProMPTask("j", jc, joints=[4, 5, 6])
    jt.compute_term(model, 0.0)
    np.testing.assert_allclose(jc.calls[-1][1], np.concatenate([q[4:], qd[4:]]))


def test_promp_task_with_a_real_promp(planar):
    from wbc.promp import ProMP, ProMPController

    ts = np.linspace(0.0, 1.0, 51)
    demos = [(ts, np.stack([np.sin(ts) + 0.01 * i, ts**2 - 0.01 * i], axis=1)) for i in range(5)]
    pm = ProMP.fit(demos, n_basis=8)
    ctrl = ProMPController(pm, 0.01)
    model = planar.model
    q, qd, _ = _state(planar, 10)
    model.update(q, qd)
    task = FrameProMPTask("ee", "ee", ctrl, axes=(0, 1))
    term = task.compute_term(model, 0.3)
    y = np.concatenate([model.frame_position("ee")[:2], model.frame_jacobian("ee")[:2] @ qd])
    ref = ctrl.acceleration(0.3, y)
    np.testing.assert_allclose(term.target.mean, ref.mean, rtol=1e-12)
    np.testing.assert_allclose(term.target.cov, ref.cov, rtol=1e-12)


def test_joint_prior(planar):
    model = planar.model
    q, qd, _ = _state(planar, 11)
    model.update(q, qd)
    ctrl = StandIn(7)
    prior = JointPrior(ctrl, t_start=1.0)
    g = prior.compute_prior(model, 1.5)
    assert ctrl.calls[-1][0] == pytest.approx(0.5)
    np.testing.assert_allclose(ctrl.calls[-1][1], np.concatenate([q, qd]))
    np.testing.assert_allclose(g.mean, -3.0 * q - qd + 0.5)
    with pytest.raises(ShapeError) as err:
        JointPrior(StandIn(6)).bind(model)
    assert err.value.param == "controller"


def test_default_prior(planar):
    model = planar.model
    q, qd, _ = _state(planar, 12)
    model.update(q, qd)
    g = DefaultPrior(kd=2.0, sigma=0.5).compute_prior(model, 0.0)
    np.testing.assert_allclose(g.mean, -2.0 * qd)
    np.testing.assert_allclose(g.cov, 0.25 * np.eye(7))
    g = DefaultPrior(kd=2.0, sigma=0.5, weighting="inertia").compute_prior(model, 0.0)
    np.testing.assert_allclose(g.cov, 0.25 * np.linalg.inv(model.mass_matrix()), rtol=1e-10)
    np.testing.assert_array_equal(g.cov, g.cov.T)
    ref = np.linspace(0, 1, 7)
    g = DefaultPrior(kd=1.0, kp=3.0, q_ref=ref).compute_prior(model, 0.0)
    np.testing.assert_allclose(g.mean, 3.0 * (ref - q) - qd)
    # the fixed σ² I is checked once and read only; a mean that overflows is still refused
    assert not g.cov.flags.writeable
    model.update(q, np.full(7, 1e10))
    with np.errstate(over="ignore"), pytest.raises(NonFiniteError) as err:
        DefaultPrior(kd=1e300, sigma=0.5).compute_prior(model, 0.0)
    assert err.value.param == "prior.mean"


def test_active_windows(planar):
    a = Attractor("a", "ee", [0.0, 0.0], kp=1.0, axes=(0, 1), active=(0.5, 1.0))
    assert not a.is_active(0.4)
    assert a.is_active(0.5)
    assert a.is_active(0.99)
    assert not a.is_active(1.0)
    b = Attractor("b", "ee", [0.0, 0.0], kp=1.0, axes=(0, 1), active=lambda t: t > 2)
    assert not b.is_active(1.0)
    assert b.is_active(3.0)
    assert Attractor("c", "ee", [0.0, 0.0], kp=1.0, axes=(0, 1)).is_active(1e9)


def test_a_custom_task_from_the_base_classes(planar):
    class Hold(FrameTask):
        def compute_target(self, t, x, xd):
            return Gaussian(-xd, np.eye(self.dim))

    class Elbow(Task):
        dim = 1

        def compute_position(self, model):
            return model.q[2:3]

        def compute_jacobian(self, model):
            return np.eye(model.nv)[2:3]

        def compute_bias(self, model):
            return np.zeros(1)

        def compute_target(self, t, x, xd):
            return Gaussian([0.0], [[1.0]])

    model = planar.model
    q, qd, _ = _state(planar, 13)
    model.update(q, qd)
    term = Hold("hold", "ee", axes=(0, 1)).compute_term(model, 0.0)
    np.testing.assert_allclose(term.target.mean, -(model.frame_jacobian("ee")[:2] @ qd))
    assert Elbow("elbow").compute_term(model, 0.0).J.shape == (1, 7)


def test_every_geometry_is_checked(planar):
    class BadJ(Task):
        def compute_position(self, model):
            return np.zeros(2)

        def compute_jacobian(self, model):
            return np.full((2, model.nv), np.nan)

        def compute_bias(self, model):
            return np.zeros(2)

        def compute_target(self, t, x, xd):
            return Gaussian(np.zeros(2), np.eye(2))

    class WrongSize(FrameTask):
        def compute_target(self, t, x, xd):
            return Gaussian(np.zeros(3), np.eye(3))

    class NotGaussian(FrameTask):
        def compute_target(self, t, x, xd):
            return np.zeros(self.dim), np.eye(self.dim)

    model = planar.model
    model.update(planar.q_home, np.zeros(7))
    Attractor("lib", "ee", [0.0, 0.0], kp=1.0, axes=(0, 1)).compute_term(model, 0.0)
    Posture("post", np.zeros(7), kp=1.0).compute_term(model, 0.0)
    with pytest.raises(NonFiniteError) as err:
        BadJ("user").compute_term(model, 0.0)
    assert err.value.param == "user.J"
    with pytest.raises(ShapeError) as err:
        WrongSize("w", "ee", axes=(0, 1)).compute_term(model, 0.0)
    assert err.value.param == "w.target"
    with pytest.raises(InvalidInputError) as err:
        NotGaussian("g", "ee", axes=(0, 1)).compute_term(model, 0.0)
    assert err.value.param == "g.target"


# ---------------------------------------------------------------------------------- inputs


def test_unknown_frame_and_joint(planar):
    model = planar.model
    with pytest.raises(UnknownNameError) as err:
        Attractor("a", "nose", [0.0, 0.0], kp=1.0, axes=(0, 1)).bind(model)
    assert err.value.param == "frame"
    assert "ee" in err.value.known
    with pytest.raises(UnknownNameError):
        FrameProMPTask("a", "nose", StandIn(3)).bind(model)
    with pytest.raises(UnknownNameError) as err:
        Posture("p", [0.0], kp=1.0, joints=["knee"]).bind(model)
    assert err.value.param == "p.joints"
    with pytest.raises(InvalidInputError):
        Posture("p", [0.0, 0.0], kp=1.0, joints=[1, 1]).bind(model)
    with pytest.raises(InvalidInputError):
        Posture("p", [0.0], kp=1.0, joints=[7]).bind(model)


@pytest.mark.parametrize(
    ("kwargs", "error", "param"),
    [
        ({"target": [0.0, 0.0, 0.0]}, ShapeError, "target"),
        ({"target": [0.0, np.nan]}, NonFiniteError, "target"),
        ({"kp": -1.0}, InvalidInputError, "kp"),
        ({"kp": [1.0, -1.0]}, InvalidInputError, "kp"),
        ({"kp": [1.0, 1.0, 1.0]}, ShapeError, "kp"),
        ({"kd": -0.1}, InvalidInputError, "kd"),
        ({"kp": np.inf}, NonFiniteError, "kp"),
        ({"cov": -1e-3}, NotPSDError, "cov"),
        ({"cov": [1.0, -1.0]}, NotPSDError, "cov"),
        ({"cov": [[1.0, 2.0], [2.0, 1.0]]}, NotPSDError, "cov"),
        ({"cov": [[1.0, 0.5], [0.0, 1.0]]}, NotPSDError, "cov"),
        ({"cov": np.eye(3)}, ShapeError, "cov"),
        ({"cov": [[np.nan, 0.0], [0.0, 1.0]]}, NonFiniteError, "cov"),
        ({"axes": (0, 0)}, InvalidInputError, "axes"),
        ({"axes": (0, 3)}, InvalidInputError, "axes"),
        ({"axes": ()}, InvalidInputError, "axes"),
        ({"active": (1.0, 0.5)}, InvalidInputError, "a.active"),
        ({"active": "always"}, InvalidInputError, "a.active"),
    ],
)
def test_attractor_input_errors(kwargs, error, param):
    args = {"target": [0.0, 0.0], "kp": 1.0, "axes": (0, 1)} | kwargs
    with pytest.raises(error) as err:
        Attractor("a", "ee", **args)
    assert err.value.param == param


def test_other_input_errors(planar):
    model = planar.model
    with pytest.raises(InvalidInputError) as err:
        Attractor("", "ee", [0.0], kp=1.0, axes=(0,))
    assert err.value.param == "name"
    with pytest.raises(InvalidInputError) as err:
        FrameProMPTask("a", "ee", object())
    assert err.value.param == "controller"
    with pytest.raises(ShapeError) as err:
        FrameProMPTask("a", "ee", StandIn(3), axes=(0, 1)).bind(model)
    assert err.value.param == "controller"
    with pytest.raises(ShapeError):
        Posture("p", np.zeros(6), kp=1.0).bind(model)
    with pytest.raises(ShapeError):
        Posture("p", np.zeros(7), kp=np.ones(6)).bind(model)
    with pytest.raises(InvalidInputError) as err:
        DefaultPrior(weighting="mass")
    assert err.value.param == "weighting"
    with pytest.raises(InvalidInputError) as err:
        DefaultPrior(sigma=0.0)
    assert err.value.param == "sigma"
    with pytest.raises(InvalidInputError) as err:
        DefaultPrior(kd=-1.0)
    assert err.value.param == "kd"
    with pytest.raises(InvalidInputError) as err:
        DefaultPrior(kp=1.0)
    assert err.value.param == "q_ref"
    with pytest.raises(ShapeError):
        DefaultPrior(kp=1.0, q_ref=np.zeros(3)).bind(model)
    with pytest.raises(InvalidInputError) as err:
        JointPrior(StandIn(7), t_start=-1.0)
    assert err.value.param == "t_start"


def test_callables_are_checked_every_tick(planar):
    model = planar.model
    model.update(planar.q_home, np.zeros(7))
    bad_target = Attractor("reach", "ee", lambda t: [np.nan, 0.0], kp=1.0, axes=(0, 1))
    with pytest.raises(NonFiniteError) as err:
        bad_target.compute_term(model, 0.5)
    assert err.value.param == "reach.target(0.5)"
    wrong_size = Attractor("reach", "ee", lambda t: [0.0, 0.0, 0.0], kp=1.0, axes=(0, 1))
    with pytest.raises(ShapeError):
        wrong_size.compute_term(model, 0.5)
    for cov, error in [
        (lambda t: -1.0, NotPSDError),
        (lambda t: np.nan, NonFiniteError),
        (lambda t: [[1.0, 0.0], [0.0, -1.0]], NotPSDError),
        (lambda t: np.eye(3), ShapeError),
    ]:
        task = Attractor("reach", "ee", [0.0, 0.0], kp=1.0, cov=cov, axes=(0, 1))
        with pytest.raises(error) as err:
            task.compute_term(model, 0.25)
        assert err.value.param == "reach.cov(0.25)"
    posture = Posture("post", lambda t: np.full(7, np.inf), kp=1.0)
    with pytest.raises(NonFiniteError) as err:
        posture.compute_term(model, 0.0)
    assert err.value.param == "post.q_ref(0)"
