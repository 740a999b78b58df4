"""wbc.control: the closed loop in MuJoCo, torques, limits, failures, the Rollout file."""

from __future__ import annotations

import os

import numpy as np
import pytest

from wbc.control import (
    ROLLOUT_TIMING,
    TIMING_FIELDS,
    Controller,
    RobotLimits,
    Rollout,
    simulate,
)
from wbc.errors import (
    FileFormatError,
    InfeasibleError,
    InvalidInputError,
    NonFiniteError,
    SimulationError,
    SolverError,
    UnknownNameError,
)
from wbc.robots import get_robot
from wbc.solvers import Gaussian, Problem, get_solver
from wbc.tasks import Attractor, DefaultPrior, FrameProMPTask, FrameTask, Posture, Prior

SOLVERS = ["bayesian", "qp", "damped", "nullspace"]

#: Planar arm reaching: target [m], gains, control step [s] and run time [s]. With kp = 50
#: critically damped (time constant 1/√50 ≈ 0.14 s) the error after 3 s is ~1e-5 m.
TARGET = np.array([2.0, 4.0])
KP = 50.0
DT = 0.01
DURATION = 3.0
#: End effector to target after the run [m] (observed ≤ 5e-6 with every solver).
CONVERGED_TOL = 1e-3
#: tau against an independent RNEA of the recorded qdd (same model, round-off only).
TAU_RTOL = 1e-9


@pytest.fixture(scope="module")
def planar():
    return get_robot("planar", n_links=7)


@pytest.fixture(scope="module")
def planar3():
    return get_robot("planar", n_links=3)


@pytest.fixture(scope="module")
def panda():
    return get_robot("panda")


def _reach(robot, solver="bayesian", **kwargs):
    reach = Attractor("reach", "ee", TARGET, kp=KP, cov=1e-3, axes=(0, 1))
    return Controller(robot.model, DefaultPrior(kd=2.0), [reach], solver, dt=DT, **kwargs)


# ---------------------------------------------------------------------------------- the loop


@pytest.mark.parametrize("solver", SOLVERS)
def test_attractor_converges_in_mujoco(planar, solver):
    ctrl = _reach(planar, solver)
    prior_cov = ctrl.prior.compute_prior(planar.model, 0.0).cov.copy()
    plant = planar.plant(dt=DT)
    roll = simulate(plant, ctrl, DURATION)
    # MuJoCo's own end-effector site, after the last step.
    np.testing.assert_allclose(plant.site_position("ee")[:2], TARGET, atol=CONVERGED_TOL)
    np.testing.assert_allclose(roll.task_positions["reach"][-1], TARGET, atol=CONVERGED_TOL)
    start = np.linalg.norm(roll.task_positions["reach"][0] - TARGET)
    assert start > 1.0  # it did move there
    assert np.abs(roll.qd[-1]).max() < 0.05  # and came to rest (the prior damps)
    # The solvers did not write into the prior's (cached) covariance.
    np.testing.assert_array_equal(ctrl.prior.compute_prior(planar.model, 0.0).cov, prior_cov)


def test_torques_are_inverse_dynamics(planar):
    ctrl = _reach(planar)
    roll = simulate(planar, ctrl, 0.5)
    model = planar.model
    for k in range(0, roll.n_ticks, 7):
        model.update(roll.q[k], roll.qd[k])
        rnea = model.inverse_dynamics(roll.qdd[k])
        np.testing.assert_allclose(roll.tau[k], rnea, rtol=TAU_RTOL, atol=TAU_RTOL)
        M, h = model.mass_matrix(), model.nonlinear_effects()
        np.testing.assert_allclose(roll.tau[k], M @ roll.qdd[k] + h, rtol=TAU_RTOL, atol=TAU_RTOL)


def test_step_returns_the_solution(planar):
    ctrl = _reach(planar)
    q, qd = planar.q_home, np.full(7, 0.1)
    qdd, _, sol = ctrl.step(0.0, q, qd)
    ref = get_solver("bayesian").solve(ctrl.problem(0.0, q, qd))
    np.testing.assert_allclose(qdd, ref.qdd, rtol=1e-12)
    np.testing.assert_array_equal(sol.qdd, qdd)
    assert sol.cov.shape == (7, 7)
    assert set(ctrl.timing) == set(TIMING_FIELDS)
    assert all(v >= 0.0 for v in ctrl.timing.values())


def test_recorded_shapes(planar):
    post = Posture("posture", planar.q_home, kp=1.0, active=(0.2, 10.0))
    reach = Attractor("reach", "ee", TARGET, kp=KP, axes=(0, 1))
    ctrl = Controller(planar.model, DefaultPrior(), [reach, post], "bayesian", dt=DT)
    roll = simulate(planar, ctrl, 0.5)
    N, n = 50, 7
    assert roll.n_ticks == N
    np.testing.assert_allclose(roll.times, np.arange(N) * DT)
    for name in ("q", "qd", "qdd", "tau"):
        assert getattr(roll, name).shape == (N, n), name
    assert roll.joint_names == planar.joint_names
    assert roll.task_names == ("reach", "posture")
    assert roll.task_positions["reach"].shape == (N, 2)
    assert roll.task_positions["posture"].shape == (N, n)
    np.testing.assert_allclose(roll.task_positions["posture"], roll.q)
    assert roll.task_active.shape == (N, 2)
    assert roll.task_active[:, 0].all()
    np.testing.assert_array_equal(roll.task_active[:, 1], roll.times >= 0.2 - 1e-12)
    assert roll.timing.shape == (N, len(ROLLOUT_TIMING))
    assert np.all(roll.timing >= 0.0)
    assert roll.solve_time.shape == (N,)
    assert roll.control_time.shape == (N,)
    assert roll.contact_tick.shape == (0,)  # the planar scenes have no collisions
    assert roll.contact_bodies.shape == (0, 2)
    assert roll.contact_position.shape == (0, 3)
    assert roll.recorded == ("tasks", "contacts", "timing")
    assert roll.meta["solver"] == "bayesian"
    assert roll.meta["robot"] == "planar"
    # The first recorded state is the plant's initial state.
    np.testing.assert_allclose(roll.q[0], planar.q_home)

    bare = simulate(planar, ctrl, 0.1, record=())
    assert bare.recorded == ()
    assert bare.task_positions == {}
    assert bare.timing.shape == (0, len(ROLLOUT_TIMING))
    with pytest.raises(ValueError):
        bare.solve_time  # noqa: B018


def test_initial_state_and_plant_checks(planar, capsys):
    ctrl = _reach(planar)
    q0 = planar.q_home + 0.1
    roll = simulate(planar, ctrl, 0.05, q0=q0, qd0=np.full(7, 0.2), progress=True)
    np.testing.assert_allclose(roll.q[0], q0)
    np.testing.assert_allclose(roll.qd[0], 0.2)
    assert "simulate: 5/5 ticks" in capsys.readouterr().err
    with pytest.raises(InvalidInputError) as err:
        simulate(planar.plant(dt=0.02), ctrl, 0.1)
    assert err.value.param == "robot_or_plant"
    with pytest.raises(InvalidInputError):
        simulate(planar, object(), 0.1)
    with pytest.raises(InvalidInputError):
        simulate(planar, ctrl, -1.0)
    with pytest.raises(InvalidInputError):
        simulate(planar, ctrl, 0.1, record=("tasks", "video"))


def test_contacts_are_recorded(panda):
    """The Panda's hand pulled below the table top (z = 0) touches the table."""
    model = panda.model
    model.update(panda.q_home, np.zeros(7))
    x0 = model.frame_position(panda.ee_frame)
    reach = Attractor("down", panda.ee_frame, [x0[0], x0[1], -0.05], kp=50.0)
    ctrl = Controller(model, DefaultPrior(kd=2.0), [reach], "bayesian", dt=DT)
    roll = simulate(panda, ctrl, 1.0)
    assert roll.contact_tick.size > 0
    assert all(b1 == "world" or b2 == "world" for b1, b2 in roll.contact_pairs())
    k = int(roll.contact_tick[0])
    assert roll.contacts_at(k)
    assert roll.contacts_at(0) == []
    assert roll.contact_position.shape == (roll.contact_tick.size, 3)
    assert np.all(roll.contact_distance < 0.05)


def test_time_varying_importance(planar):
    """Two attractors that conflict (paper Sec. V-B's time-varying importance): the one with
    the small covariance wins, and the winner changes when the covariances swap at 1.5 s."""
    a, b = np.array([2.0, 4.0]), np.array([-2.0, 4.0])

    def cov(first):
        return lambda t: 1e-4 if (t < 1.5) == first else 1e2

    tasks = [
        Attractor("a", "ee", a, kp=KP, cov=cov(True), axes=(0, 1)),
        Attractor("b", "ee", b, kp=KP, cov=cov(False), axes=(0, 1)),
    ]
    ctrl = Controller(planar.model, DefaultPrior(kd=2.0), tasks, "bayesian", dt=DT)
    roll = simulate(planar, ctrl, 3.0)
    x = roll.task_positions["a"]
    k = round(1.49 / DT)
    assert np.linalg.norm(x[k] - a) < 0.01
    assert np.linalg.norm(x[-1] - b) < 0.01


# ---------------------------------------------------------------------------------- limits

#: Torque bounds [N m] for the 3-link arm: above gravity at rest (≈ 7.1, 7.1, 2.8 N m at
#: q_home), well below what the unconstrained reach commands (≈ 1000, 260, 80 N m).
TAU_MAX = np.array([40.0, 20.0, 8.0])
#: Constraint satisfaction of the QP backend (daqp) relative to the bound.
LIMIT_RTOL = 1e-6


def test_qp_torque_limits_hold(planar3):
    reach = Attractor("reach", "ee", [2.0, -1.0], kp=100.0, axes=(0, 1))
    free = Controller(planar3.model, DefaultPrior(kd=2.0), [reach], "bayesian", dt=DT)
    roll_free = simulate(planar3, free, 3.0)
    assert np.any(np.abs(roll_free.tau) > TAU_MAX)  # the limits bind

    lim = RobotLimits(tau_max=TAU_MAX)
    ctrl = Controller(planar3.model, DefaultPrior(kd=2.0), [reach], "qp", limits=lim, dt=DT)
    roll = simulate(planar3, ctrl, 3.0)
    assert np.all(np.abs(roll.tau) <= TAU_MAX * (1.0 + LIMIT_RTOL))
    assert np.any(np.abs(roll.tau) >= TAU_MAX * (1.0 - 1e-3))  # and were active
    np.testing.assert_allclose(roll.task_positions["reach"][-1], [2.0, -1.0], atol=1e-2)


def test_robot_limits_on_the_panda(panda):
    """The model's own torque and velocity limits, with the qp solver, on the Panda."""
    model = panda.model
    model.update(panda.q_home, np.zeros(7))
    x0 = model.frame_position(panda.ee_frame)
    reach = Attractor("reach", panda.ee_frame, x0 + [0.2, 0.3, -0.2], kp=400.0)
    ctrl = Controller(model, DefaultPrior(kd=2.0), [reach], "qp", limits=RobotLimits(), dt=DT)
    roll = simulate(panda, ctrl, 0.6)
    tau_max = model.tau_max
    assert np.all(np.abs(roll.tau) <= tau_max * (1.0 + LIMIT_RTOL))
    assert np.any(np.abs(roll.tau) >= tau_max * (1.0 - 1e-3))
    # The velocity bound is on the one-step prediction qd + qdd dt (what joint_limits
    # imposes); MuJoCo's velocity after the step differs from it by O(dt²) terms (≈ 4 %
    # here, with accelerations at the torque limits).
    pred = roll.qd + roll.qdd * DT
    assert np.all(np.abs(pred) <= model.qd_max * (1.0 + LIMIT_RTOL))
    assert np.all(np.abs(roll.qd) <= model.qd_max * 1.1)
    assert np.any(np.abs(pred) >= model.qd_max * (1.0 - 1e-3))
    # A fixed Limits works too.
    lim = RobotLimits(position=False, velocity=False, tau_max=50.0)(model, 0.0, DT)
    Controller(model, DefaultPrior(), [reach], "qp", limits=lim, dt=DT).step(
        0.0, panda.q_home, np.zeros(7)
    )


def test_infeasible_limits_raise_infeasible_error(planar3):
    """|qdd| <= 0.1 rad/s² and torques far below gravity cannot both hold (torque bounds alone
    always can: qdd = M⁻¹ (tau − h)); the QP's InfeasibleError comes through, typed."""
    ctrl = _reach(planar3, "qp", limits=RobotLimits(tau_max=0.1, qdd_max=0.1))
    with pytest.raises(InfeasibleError) as err:
        simulate(planar3, ctrl, 0.1)
    assert "tick 0" in str(err.value)
    assert "t = 0 s" in str(err.value)
    assert isinstance(err.value.problem, Problem)


# ---------------------------------------------------------------------------------- failures


class NaNTarget(FrameTask):
    """A task whose law returns a NaN target (refused by the Gaussian's constructor)."""

    def compute_target(self, t, x, xd):
        mean = np.full(self.dim, np.nan) if t >= 0.05 else np.zeros(self.dim)
        return Gaussian(mean, 1e-3 * np.eye(self.dim))


class NaNBias(FrameTask):
    def compute_bias(self, model):
        return np.full(self.dim, np.nan)

    def compute_target(self, t, x, xd):
        return Gaussian(np.zeros(self.dim), 1e-3 * np.eye(self.dim))


@pytest.mark.parametrize("solver", SOLVERS)
def test_nan_target_raises_a_typed_error(planar, solver):
    tasks = [Attractor("reach", "ee", TARGET, kp=KP, axes=(0, 1)), NaNTarget("bad", "ee", (0, 1))]
    ctrl = Controller(planar.model, DefaultPrior(), tasks, solver, dt=DT)
    q, qd = planar.q_home, np.zeros(7)
    ctrl.step(0.0, q, qd)  # finite before 0.05 s
    with pytest.raises(NonFiniteError) as err:
        ctrl.step(0.1, q, qd)
    assert err.value.param == "bad.target.mean"
    assert "t = 0.1 s" in str(err.value)
    with pytest.raises(NonFiniteError) as err:
        simulate(planar, ctrl, 0.5)
    assert err.value.param == "bad.target.mean"
    assert any("tick 5" in note for note in err.value.__notes__)

    ctrl = Controller(planar.model, DefaultPrior(), [NaNBias("bias", "ee")], solver, dt=DT)
    with pytest.raises(NonFiniteError) as err:
        ctrl.step(0.0, q, qd)
    assert err.value.param == "bias.bias"


def test_nan_from_a_user_callable(planar):
    reach = Attractor(
        "reach", "ee", lambda t: TARGET if t < 0.2 else [np.nan, 0.0], kp=KP, axes=(0, 1)
    )
    ctrl = Controller(planar.model, DefaultPrior(), [reach], dt=DT)
    with pytest.raises(NonFiniteError) as err:
        simulate(planar, ctrl, 1.0)
    assert err.value.param == "reach.target(0.2)"


def test_blow_up_raises_simulation_error(planar3):
    class Huge(FrameTask):
        def compute_target(self, t, x, xd):
            return Gaussian(np.full(2, 1e30), 1e-3 * np.eye(2))

    ctrl = Controller(planar3.model, DefaultPrior(), [Huge("huge", "ee", (0, 1))], dt=DT)
    with pytest.raises(SimulationError) as err:
        simulate(planar3, ctrl, 1.0)
    assert "tick 0" in str(err.value)
    assert "t = 0 s" in str(err.value)


def test_solver_failure_propagates_with_context(planar):
    class Rigid(Prior):
        def compute_prior(self, model, t):
            return Gaussian(np.zeros(model.nv), np.zeros((model.nv, model.nv)))

    reach = Attractor("reach", "ee", TARGET, kp=KP, cov=0.0, axes=(0, 1))
    ctrl = Controller(planar.model, Rigid(), [reach], "bayesian", dt=DT)
    with pytest.raises(SolverError) as err:
        ctrl.step(0.25, planar.q_home, np.zeros(7))
    assert str(err.value).startswith("at t = 0.25 s: bayesian")
    assert err.value.status == "singular"
    assert isinstance(err.value.problem, Problem)
    assert isinstance(err.value.__cause__, SolverError)
    with pytest.raises(SolverError) as err:
        simulate(planar, ctrl, 0.1)
    assert str(err.value).startswith("simulate: tick 0: at t = 0 s: bayesian")


# ---------------------------------------------------------------------------------- inputs


def test_controller_input_errors(planar):
    model = planar.model
    reach = Attractor("reach", "ee", TARGET, kp=KP, axes=(0, 1))
    prior = DefaultPrior()
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach], "bayesian", limits=RobotLimits(), dt=DT)
    assert err.value.param == "limits"
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach, reach], dt=DT)
    assert err.value.param == "tasks[1]"
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach])
    assert err.value.param == "dt"
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach], dt=0.0)
    assert err.value.param == "dt"
    with pytest.raises(UnknownNameError):
        Controller(model, prior, [reach], "simplex", dt=DT)
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach], get_solver("qp"), dt=DT, solver_options={"x": 1})
    assert err.value.param == "solver_options"
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach], 3, dt=DT)
    assert err.value.param == "solver"
    with pytest.raises(InvalidInputError) as err:
        Controller(model, "prior", [reach], dt=DT)
    assert err.value.param == "prior"
    with pytest.raises(InvalidInputError) as err:
        Controller(model, prior, [reach, "posture"], dt=DT)
    assert err.value.param == "tasks[1]"
    with pytest.raises(UnknownNameError):
        Controller(model, prior, [Attractor("a", "hand", TARGET, kp=1.0, axes=(0, 1))], dt=DT)
    # Solver options by name.
    c = Controller(model, prior, [reach], "damped", dt=DT, solver_options={"lam": 0.5})
    assert c.solver.lam == 0.5


class _DtController:
    n_dims = 2

    def __init__(self, dt):
        self.dt = dt

    def acceleration(self, t, y):
        return Gaussian(np.zeros(2), np.eye(2))


def test_dt_from_the_promp_controllers(planar):
    model = planar.model
    t1 = FrameProMPTask("a", "ee", _DtController(0.02), axes=(0, 1))
    t2 = FrameProMPTask("b", "ee", _DtController(0.02), axes=(0, 1))
    assert Controller(model, DefaultPrior(), [t1, t2]).dt == 0.02
    t3 = FrameProMPTask("c", "ee", _DtController(0.01), axes=(0, 1))
    with pytest.raises(InvalidInputError) as err:
        Controller(model, DefaultPrior(), [t1, t3])
    assert err.value.param == "dt"
    with pytest.warns(UserWarning, match="differs"):
        Controller(model, DefaultPrior(), [t1], dt=0.01)


def test_booleans_and_steps_are_not_misread(planar3):
    """``"no"`` is not False and ``True`` is not a 1 s step: typed errors naming them."""
    for name in ("position", "velocity", "torque"):
        with pytest.raises(InvalidInputError) as err:
            RobotLimits(**{name: "no"})
        assert err.value.param == name
    with pytest.raises(InvalidInputError) as err:
        RobotLimits(torque=1)
    reach = Attractor("reach", "ee", [2.0, 1.0], kp=KP, axes=(0, 1))
    for dt in (True, "0.01"):
        with pytest.raises(InvalidInputError) as err:
            Controller(planar3.model, DefaultPrior(), [reach], dt=dt)
        assert err.value.param == "dt"
    ctrl = Controller(planar3.model, DefaultPrior(), [reach], dt=DT)
    for kwargs in ({"duration": True}, {"duration": "1"}, {"progress": "no"}):
        with pytest.raises(InvalidInputError) as err:
            simulate(planar3, ctrl, **{"duration": 0.1, **kwargs})
        assert err.value.param == next(iter(kwargs))


# ---------------------------------------------------------------------- torques as applied


def _panda_reach(panda, offset, kp):
    model = panda.model
    model.update(panda.q_home, np.zeros(7))
    x0 = model.frame_position(panda.ee_frame)
    reach = Attractor("reach", panda.ee_frame, x0 + np.asarray(offset), kp=kp)
    ctrl = Controller(model, DefaultPrior(kd=2.0), [reach], "bayesian", dt=DT)
    return simulate(panda, ctrl, 0.5, record=())


def test_unreachable_target_records_saturation(panda):
    """A target 3 m away (the Panda reaches ~0.85 m) at kp = 400: the commanded torques are
    far over the limits and MuJoCo clips them; the rollout says so, tick by tick."""
    roll = _panda_reach(panda, [3.0, 0.0, 0.0], 400.0)
    tau_max = panda.model.tau_max  # the URDF's limits, [87]*4 + [12]*3 N m
    np.testing.assert_array_equal(roll.tau_max, tau_max)
    np.testing.assert_array_equal(roll.qd_max, panda.model.qd_max)
    # Independently of the rollout's own test: MuJoCo clipped the command to ±tau_max.
    np.testing.assert_array_equal(roll.tau_applied, np.clip(roll.tau, -tau_max, tau_max))
    over = np.any(np.abs(roll.tau) > tau_max, axis=1)
    np.testing.assert_array_equal(roll.saturated, over)
    assert roll.n_saturated == int(over.sum()) > 0.9 * roll.n_ticks
    fast = np.any(np.abs(roll.qd) > panda.model.qd_max, axis=1)
    np.testing.assert_array_equal(roll.velocity_exceeded, fast)
    assert roll.n_velocity_exceeded == int(fast.sum()) > 0
    s = roll.limits_summary()
    assert s["saturated_ticks"] == roll.n_saturated
    assert s["saturated_fraction"] == roll.n_saturated / roll.n_ticks
    assert s["velocity_exceeded_ticks"] == roll.n_velocity_exceeded
    assert s["peak_torque_ratio"] == np.max(np.abs(roll.tau) / tau_max) > 10.0
    assert s["peak_velocity_ratio"] > 1.0


def test_reachable_target_records_no_saturation(panda):
    """2 cm at kp = 10: within every limit; MuJoCo applies the command exactly."""
    roll = _panda_reach(panda, [0.02, 0.0, 0.0], 10.0)
    np.testing.assert_array_equal(roll.tau_applied, roll.tau)
    assert np.all(np.abs(roll.tau) < panda.model.tau_max)
    assert roll.n_saturated == 0 and not roll.saturated.any()
    assert roll.n_velocity_exceeded == 0
    s = roll.limits_summary()
    assert s["saturated_ticks"] == s["velocity_exceeded_ticks"] == 0
    assert 0.0 < s["peak_torque_ratio"] < 1.0


def test_limits_unknown_for_a_hand_made_rollout():
    roll = Rollout(
        times=np.zeros(2),
        q=np.zeros((2, 1)),
        qd=np.zeros((2, 1)),
        qdd=np.zeros((2, 1)),
        tau=np.zeros((2, 1)),
        joint_names=("a",),
        dt=0.1,
    )
    with pytest.raises(ValueError, match="not recorded"):
        _ = roll.saturated
    with pytest.raises(ValueError, match="unknown"):
        _ = roll.velocity_exceeded
    with pytest.raises(ValueError):
        roll.limits_summary()
    with pytest.raises(InvalidInputError):
        Rollout(**{**roll.to_dict(), "qd_max": [-1.0]})  # a limit is >= 0 (inf: none)
    for name, bad in (("tau", roll.tau + 1j), ("q", roll.q.astype(str)), ("tau_max", [True])):
        with pytest.raises(InvalidInputError) as err:  # not converted silently
            Rollout(**{**roll.to_dict(), name: bad})
        assert err.value.param == name


# ---------------------------------------------------------------------------------- files


@pytest.fixture(scope="module")
def contact_rollout(panda):
    model = panda.model
    model.update(panda.q_home, np.zeros(7))
    x0 = model.frame_position(panda.ee_frame)
    reach = Attractor("down", panda.ee_frame, [x0[0], x0[1], -0.05], kp=50.0)
    post = Posture("posture", panda.q_home[[0, 6]], kp=1.0, joints=["panda_joint1", "panda_joint7"])
    ctrl = Controller(model, DefaultPrior(kd=2.0), [reach, post], "bayesian", dt=DT)
    roll = simulate(panda, ctrl, 0.8)
    assert roll.contact_tick.size > 0
    return roll


def _assert_same(a: Rollout, b: Rollout) -> None:
    da, db = a.to_dict(), b.to_dict()
    assert set(da) == set(db)
    for key, va in da.items():
        vb = db[key]
        if isinstance(va, dict) and key == "task_positions":
            assert set(va) == set(vb)
            for name in va:
                np.testing.assert_array_equal(va[name], vb[name])
        elif isinstance(va, np.ndarray):
            assert va.dtype.kind == vb.dtype.kind, key
            np.testing.assert_array_equal(va, vb, err_msg=key)
        else:
            assert va == vb, key


def test_rollout_roundtrip(contact_rollout, tmp_path):
    path = tmp_path / "run.npz"
    contact_rollout.save(path)
    assert sorted(os.listdir(tmp_path)) == ["run.npz"]  # no temporary file left
    loaded = Rollout.load(path)
    _assert_same(contact_rollout, loaded)
    assert loaded.contacts_at(int(loaded.contact_tick[0]))
    # A path without the .npz suffix is used as given.
    other = tmp_path / "run.data"
    contact_rollout.save(other)
    _assert_same(contact_rollout, Rollout.load(other))
    # A bare rollout (nothing optional recorded) too.
    bare = Rollout(
        times=np.arange(3) * 0.1,
        q=np.zeros((3, 2)),
        qd=np.zeros((3, 2)),
        qdd=np.zeros((3, 2)),
        tau=np.zeros((3, 2)),
        joint_names=("a", "b"),
        dt=0.1,
    )
    bare.save(tmp_path / "bare.npz")
    _assert_same(bare, Rollout.load(tmp_path / "bare.npz"))


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as data:
        fields = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            fields.pop(key)
        else:
            fields[key] = value
    with open(dst, "wb") as fh:
        np.savez(fh, **fields)


def test_rollout_load_errors(contact_rollout, tmp_path):
    good = tmp_path / "good.npz"
    contact_rollout.save(good)
    cases = {
        "missing.npz": None,
        "garbage.npz": b"this is not an archive",
        "truncated.npz": good.read_bytes()[:200],
    }
    for name, content in cases.items():
        if content is not None:
            (tmp_path / name).write_bytes(content)
        with pytest.raises(FileFormatError) as err:
            Rollout.load(tmp_path / name)
        assert err.value.path.name == name
    bad = {  # name: (changed fields, part of the message)
        "version": ({"version": np.array(3)}, "version 3 is not supported"),
        "version_1": ({"version": np.array(1)}, "version 1 is not supported"),
        "no_version": ({"version": None}, "no integer version"),
        "format": ({"format": np.array("wbc.promp.ProMP")}, "holds a 'wbc.promp.ProMP'"),
        "no_q": ({"q": None}, "missing fields"),
        "shape": ({"q": np.zeros((3, 3))}, "inconsistent data"),
        "meta": ({"meta": np.array("{not json")}, "inconsistent data"),
        "pickled": ({"meta": np.array([{"a": 1}], dtype=object)}, "dtype object is refused"),
    }
    for name, (change, message) in bad.items():
        path = tmp_path / f"{name}.npz"
        _rewrite(good, path, **change)
        with pytest.raises(FileFormatError, match=message):
            Rollout.load(path)


def test_rollout_meta_must_be_json(tmp_path):
    roll = Rollout(
        times=np.zeros(1),
        q=np.zeros((1, 1)),
        qd=np.zeros((1, 1)),
        qdd=np.zeros((1, 1)),
        tau=np.zeros((1, 1)),
        joint_names=("a",),
        dt=0.1,
        meta={"f": object()},
    )
    with pytest.raises(InvalidInputError) as err:
        roll.save(tmp_path / "x.npz")
    assert err.value.param == "meta"
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------------- ProMP

#: Task-space ProMP tracking on the 7-link arm: duration [s], control step [s].
PROMP_T = 2.0
PROMP_DT = 0.005
#: End effector to the ProMP mean at every tick [m]. Observed ≤ 7.2 mm at dt = 5 ms (and
#: ≈ 17 mm at 10 ms): the ProMP controller's own discretisation error, ∝ dt (a pure double
#: integrator under the same controller drifts by 8.9 mm at 5 ms); the demonstrations
#: spread by up to 2.2 cm (one standard deviation).
PROMP_TOL = 0.012
#: At the end of the primitive [m] (observed 1.3 mm).
PROMP_FINAL_TOL = 0.006


def _ee_promp(robot, rng):
    from wbc.promp import ProMP

    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    x0 = model.frame_position("ee")[:2]
    ts = np.linspace(0.0, PROMP_T, 201)
    s = ts / PROMP_T
    min_jerk = 10 * s**3 - 15 * s**4 + 6 * s**5  # starts and ends at rest
    goal = x0 + np.array([-1.5, -1.0])
    demos = []
    for _ in range(6):
        path = (
            x0
            + np.outer(min_jerk, goal - x0)
            + np.outer(np.sin(np.pi * s) ** 2, [0.0, 0.5])  # a bump, at rest at both ends
            + 0.02 * np.outer(np.sin(np.pi * s), rng.standard_normal(2))
        )
        demos.append((ts, path))
    return ProMP.fit(demos, n_basis=15)


@pytest.mark.parametrize("solver", ["bayesian", "qp"])
def test_frame_promp_task_follows_the_promp_mean(planar, solver):
    from wbc.promp import ProMPController

    pm = _ee_promp(planar, np.random.default_rng(0))
    # The task's priority is its demonstrated spread through K_ref (about (4 m/s²)² for the
    # 1–2 cm of these demonstrations), so the prior must be weaker than that for the task to
    # be followed: σ = 30 rad/s². Robust tracking (Sec. III-D) keeps the loop on the mean
    # (observed: 5.8 mm at worst, 1.2 mm at the end; without it 31 mm and 3.6 mm).
    task = FrameProMPTask("ee", "ee", ProMPController(pm, PROMP_DT, robust=True), axes=(0, 1))
    ctrl = Controller(planar.model, DefaultPrior(kd=2.0, sigma=30.0), [task], solver)
    assert ctrl.dt == PROMP_DT
    plant = planar.plant(dt=PROMP_DT)
    roll = simulate(plant, ctrl, PROMP_T)
    mean = pm.mean(roll.times)[:, :2]
    err = np.linalg.norm(roll.task_positions["ee"] - mean, axis=1)
    assert err.max() < PROMP_TOL
    end = plant.site_position("ee")[:2]  # MuJoCo's end effector after the last step
    assert np.linalg.norm(end - pm.mean(PROMP_T)[:2]) < PROMP_FINAL_TOL
    # The path is not trivial: it moves by more than a metre.
    assert np.linalg.norm(mean[-1] - mean[0]) > 1.0
