"""wbc.control.WholeBodyController: the floating-base Problem over x = (q̈, f), checked against
a second formulation (the KKT system of the equality-constrained objective, the full
dynamics equation, least squares) and in closed loop on the standing iCub in MuJoCo."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from wbc.control import Controller, Rollout, WholeBodyController, simulate
from wbc.errors import InvalidInputError, ShapeError
from wbc.robots import ContactSet, PointContact, get_robot
from wbc.solvers import Limits, TaskTerm, available_solvers
from wbc.tasks import Attractor, ComAttractor, DefaultPrior, Posture

SOLES = ("l_sole", "r_sole")
DT = 0.004  # [s]
#: The solvers that control the floating base (``damped`` is refused), where installed.
WHOLE_BODY_SOLVERS = [s for s in ("qp", "bayesian", "hqp", "nullspace") if s in available_solvers()]


@pytest.fixture(scope="module")
def icub():
    return get_robot("icub_standing")


def _controller(robot, solver="qp", *, mu=0.8, kp_contact=100.0, com_kp=100.0, com=True, **options):
    """The standing controller of the tests: a damping-free prior, the centre of mass held
    where it is at home (cov 1e-2; ``com=False``: none), a weak posture on every actuated
    joint (cov 1)."""
    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    contacts = ContactSet.from_robot(
        robot, SOLES, mu=mu, kp=kp_contact, kd=2.0 * np.sqrt(kp_contact)
    )
    tasks = [
        ComAttractor("com", model.com(), kp=com_kp, cov=1e-2),
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    if not com:
        tasks = tasks[1:]
    prior = DefaultPrior(kd=0.0, sigma=10.0)
    return WholeBodyController(model, prior, tasks, solver, contacts=contacts, dt=DT, **options)


def _moving_state(robot, seed=0, scale=1.0):
    """Home, the joints moved by up to 0.05 scale rad, velocities of 0.1 scale (the feet not
    exactly still)."""
    rng = np.random.default_rng(seed)
    q = robot.q_home.copy()
    q[7:] += scale * rng.uniform(-0.05, 0.05, q.size - 7)
    qd = 0.1 * scale * rng.standard_normal(robot.model.nv)
    return q, qd


def _kkt(problem) -> np.ndarray:
    """The minimiser of the Bayesian objective subject to A x = b, from its KKT system
    (numpy; the inequalities left out)."""
    Si = np.linalg.inv(problem.prior.cov)
    P = Si + problem.J.T @ np.linalg.solve(problem.S, problem.J)
    r = Si @ problem.prior.mean + problem.J.T @ np.linalg.solve(problem.S, problem.b)
    A, b = problem.limits.A, problem.limits.b
    n, k = P.shape[0], A.shape[0]
    K = np.block([[P, A.T], [A, np.zeros((k, k))]])
    return np.linalg.solve(K, np.concatenate((r, b)))[:n]


class _WideTask(Posture):
    """A posture whose compute_term hands a term over x = (q̈, f) instead of q̈."""

    def compute_term(self, model, t):
        term = super().compute_term(model, t)
        J = np.hstack((term.J, np.zeros((term.J.shape[0], 24))))
        return TaskTerm(term.name, J, term.bias, term.target)


def test_a_term_not_over_qdd_is_refused(icub):
    """The controller pads terms over q̈ (nv columns) as the Problem stacks them; a term of
    any other width is refused, not padded or taken as it is."""
    ctrl = _controller(icub)
    ctrl._tasks = (*ctrl._tasks, _WideTask("wide", icub.q_home[7:], kp=1.0))
    with pytest.raises(ShapeError) as exc:
        ctrl.problem(0.0, *_moving_state(icub))
    assert exc.value.param == "tasks"


def test_problem_over_x(icub):
    """The prior is (joint prior, N(f_static, σ_f² I)); each task's J is its term's J with
    zero columns for f; the equalities are the dynamics rows and the contact rows reduced to
    the row space of J_c (8 corners of two rigid soles: rank 12, not 24), every row scaled to
    unit norm; the inequalities are
    the friction rows and the finite torque limits."""
    ctrl = _controller(icub)
    model = icub.model
    nv, nf = model.nv, 24
    q, qd = _moving_state(icub)
    p = ctrl.problem(0.0, q, qd)
    assert ctrl.nx == nv + nf == p.n
    weight = model.total_mass * 9.81
    f_static = p.prior.mean[nv:].reshape(8, 3)
    np.testing.assert_allclose(f_static, np.tile([0.0, 0.0, weight / 8], (8, 1)), rtol=1e-12)
    np.testing.assert_allclose(p.prior.cov[nv:, nv:], (weight / 8) ** 2 * np.eye(nf))
    np.testing.assert_array_equal(p.prior.cov[:nv, nv:], 0.0)
    g = ctrl.prior.compute_prior(model, 0.0)
    np.testing.assert_array_equal(p.prior.mean[:nv], g.mean)
    for task, term in zip(ctrl.tasks, p.tasks):
        ref = task.compute_term(model, 0.0)
        assert term.name == ref.name
        np.testing.assert_array_equal(term.J[:, :nv], ref.J)
        np.testing.assert_array_equal(term.J[:, nv:], 0.0)
        np.testing.assert_array_equal(term.target.mean, ref.target.mean)
    rows = ctrl.contacts.rows(model)
    A, b = p.limits.A, p.limits.b
    assert A.shape == (6 + 12, nv + nf) and np.linalg.matrix_rank(A) == 18
    assert [k for k, _ in ctrl._groups_cache] == ["body", "body"]  # one per sole
    np.testing.assert_allclose(np.linalg.norm(A, axis=1), 1.0, rtol=1e-14)  # unit rows
    norms = np.linalg.norm(rows.A_dyn, axis=1)
    np.testing.assert_allclose(A[:6], rows.A_dyn / norms[:, None], rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(b[:6], rows.b_dyn / norms, rtol=1e-14)
    # the reduced contact rows span the row space of J_c, and nothing more
    Jr = A[6:, :nv]
    np.testing.assert_array_equal(A[6:, nv:], 0.0)
    assert np.linalg.matrix_rank(np.vstack((Jr, rows.J))) == 12
    tau_max = model.tau_max[6:]
    n_tau = 2 * int(np.isfinite(tau_max).sum())
    assert p.limits.G.shape == (rows.G.shape[0] + n_tau, nv + nf)
    np.testing.assert_array_equal(p.limits.G[: rows.G.shape[0]], rows.G)


def test_qp_and_bayesian_equal_the_kkt_solution(icub):
    """At a moving state where no inequality is active, qp (rows as Limits) and bayesian
    (rows as near-exact terms, or equalities) both give the KKT solution of the objective with
    the equality rows."""
    q, qd = _moving_state(icub, seed=1, scale=0.1)
    qp = _controller(icub, "qp")
    p = qp.problem(0.0, q, qd)
    ref = _kkt(p)
    x_qp = qp.solver.solve(p).qdd
    assert np.all(p.limits.G @ x_qp < p.limits.h)  # no inequality active
    np.testing.assert_allclose(x_qp, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())
    bayes = _controller(icub, "bayesian")
    assert bayes.mode == "terms" or bayes.mode == "equalities"
    _, _, sol = bayes.step(0.0, q, qd)
    np.testing.assert_allclose(sol.qdd, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())
    assert sol.info["equality_residual"] < 1e-9


@pytest.mark.parametrize("solver", WHOLE_BODY_SOLVERS)
def test_step_satisfies_the_dynamics(icub, solver):
    """The command (q̈, τ, f) satisfies the whole equation M q̈ + h = Sᵀ τ + J_cᵀ f, evaluated
    by a second formulation (Pinocchio's recursive Newton-Euler, not the M and h the rows are
    made of); at rest, where the contact rows are consistent, all 24 unreduced rows hold."""
    model = icub.model
    ctrl = _controller(icub, solver, kp_contact=0.0)
    for q, qd in (_moving_state(icub, seed=2), (icub.q_home, np.zeros(model.nv))):
        qdd, tau, sol = ctrl.step(0.0, q, qd)
        f = sol.info["forces"].reshape(-1)
        rows = ctrl.last_rows
        gen = model.selection.T @ tau + rows.J.T @ f
        lhs = model.inverse_dynamics(qdd)  # RNEA
        np.testing.assert_allclose(lhs, gen, atol=1e-8 * max(1.0, np.abs(gen).max()))
    np.testing.assert_allclose(rows.J @ qdd, rows.b_contact, atol=1e-9)


MIXED = (
    "l_sole_front_left",
    "l_sole_front_right",
    "l_sole_back_left",
    "l_sole_back_right",
    "r_sole_front_left",
    "r_sole_back_right",
    "r_gripper",
)


def test_fixed_base_contact():
    """A fixed base (the Panda) with its hand held on a surface: no dynamics rows (nu = 0),
    the force prior's mean zero; the base carries the weight, nothing asks for a force, so
    f = 0 and τ = M q̈ + h (RNEA); the hand does not accelerate although a task pulls it
    down."""
    robot = get_robot("panda")
    model = robot.model
    q, qd = robot.q_home, np.zeros(model.nv)
    model.update(q, qd)
    contacts = ContactSet([PointContact("panda_hand_tcp", mu=0.5)])
    down = model.frame_position("panda_hand_tcp") - [0.0, 0.0, 0.05]
    press = Attractor("press", "panda_hand_tcp", down, kp=100.0)
    ctrl = WholeBodyController(model, DefaultPrior(), [press], "qp", contacts=contacts, dt=0.002)
    assert ctrl.nx == model.nv + 3
    np.testing.assert_array_equal(ctrl.f_static, 0.0)
    qdd, tau, sol = ctrl.step(0.0, q, qd)
    rows = ctrl.last_rows
    assert rows.A_dyn.shape[0] == 0
    np.testing.assert_allclose(sol.info["forces"], 0.0, atol=1e-9)
    np.testing.assert_allclose(model.inverse_dynamics(qdd), tau, atol=1e-8)
    np.testing.assert_allclose(rows.J @ qdd, -rows.drift, atol=1e-9)
    free_qdd, _, _ = Controller(model, DefaultPrior(), [press], "qp", dt=0.002).step(0.0, q, qd)
    assert (rows.J @ free_qdd + rows.drift)[2] < -1.0  # without the contact it goes down


@pytest.mark.parametrize("frames", [None, MIXED], ids=["soles", "mixed"])
def test_inconsistent_contact_rows_in_least_squares(icub, frames):
    """With the feet turning (q̇ ≠ 0), the corner rows J_c q̈ = b are inconsistent (the
    centripetal terms of a rotating rigid body); the reduced rows keep their least-squares
    part: the residual J_c q̈ − b is orthogonal to the range of J_c, and as small as numpy's
    lstsq makes it. "mixed": four corners of one sole (reduced as a rigid body), two of the
    other (rank 5) and a hand point (reduced by an SVD)."""
    ctrl = _controller(icub, "qp", kp_contact=0.0)
    if frames is not None:
        contacts = ContactSet([PointContact(f, 0.8) for f in frames])
        ctrl = WholeBodyController(
            icub.model, ctrl.prior, ctrl.tasks, "qp", contacts=contacts, dt=DT
        )
        assert [k for k, _ in ctrl._groups_cache] == ["body", "svd", "svd"]
    q, qd = _moving_state(icub, seed=3)
    qd *= 10.0
    p = ctrl.problem(0.0, q, qd)
    rows = ctrl.last_rows
    A = p.limits.A
    rank = np.linalg.matrix_rank(rows.J)
    assert A.shape[0] == 6 + rank == np.linalg.matrix_rank(A)
    x = _kkt(p)
    qdd = x[: icub.model.nv]
    r = rows.J @ qdd - rows.b_contact
    lstsq, *_ = np.linalg.lstsq(rows.J, rows.b_contact, rcond=None)
    r_min = rows.J @ lstsq - rows.b_contact
    assert np.linalg.norm(r_min) > 1e-3  # inconsistent indeed
    np.testing.assert_allclose(np.linalg.norm(r), np.linalg.norm(r_min), rtol=1e-7)
    np.testing.assert_allclose(rows.J.T @ r, 0.0, atol=1e-8 * np.linalg.norm(rows.b_contact))


def test_cones_qp_keeps_bayesian_counts(icub):
    """A sideways centre-of-mass demand on a slippery floor (μ = 0.05): qp's forces stay in
    the pyramids and above zero; bayesian's (the cones are not expressible in closed form)
    leave the cones, which the tick reports and counts (margins as computed by hand)."""
    model = icub.model
    q, qd = icub.q_home, np.zeros(model.nv)
    model.update(q, qd)
    shifted = ComAttractor("com", model.com() + [0.0, 0.05, 0.0], kp=100.0, cov=1e-4)
    for solver in ("qp", "bayesian"):
        base = _controller(icub, solver, mu=0.05)
        ctrl = WholeBodyController(
            model, base.prior, [shifted, base.tasks[1]], solver, contacts=base.contacts, dt=DT
        )
        _, _, sol = ctrl.step(0.0, q, qd)
        f = sol.info["forces"]
        contacts = ctrl.contacts
        by_hand = np.array([0.05 * fc[2] - np.linalg.norm(fc[:2]) for fc in f])  # normals are +z
        np.testing.assert_allclose(sol.info["cone_margin"], by_hand, atol=1e-9)
        if solver == "qp":
            G, h = contacts.friction_rows()
            assert np.all(G @ f.reshape(-1) <= h + 1e-9 * np.abs(f).max())
            assert not sol.info["cone_violated"] and ctrl.n_cone_violations == 0
        else:
            assert sol.info["cone_violated"] and ctrl.n_cone_violations == 1
            assert by_hand.min() < -1.0


def _touching(roll: Rollout) -> set[str]:
    """Bodies of the robot that touched the world (floor) during the run."""
    out = set()
    for a, b in roll.contact_pairs():
        out |= {a, b} - {"world"}
    return out


def _check_forces(ctrl, roll: Rollout, scale: float) -> None:
    G, h = ctrl.contacts.friction_rows()
    f = roll.forces.reshape(roll.n_ticks, -1)
    assert np.all(f @ G.T <= h + 1e-7 * scale)  # the pyramid, f_n >= 0
    assert roll.forces[:, :, 2].min() >= -1e-7 * scale
    margins = np.array([ctrl.contacts.cone_margin(fk) for fk in roll.forces])
    assert margins.min() >= -1e-6 * scale and roll.n_cone_violations == 0


@pytest.mark.parametrize("solver", WHOLE_BODY_SOLVERS)
def test_stands_five_seconds(icub, solver, tmp_path):
    """The issue's test: a posture task only (no balance task), 5 s in MuJoCo
    (``nullspace``, not named by the issue: 2 s); the base drops < 10 cm (the issue's fall
    criterion; measured 0.43 mm), the joints stay within 0.05 rad of home, only the soles
    touch the floor; qp's forces are in the cones at every tick; the record round-trips."""
    ctrl = _controller(icub, solver, com=False)
    duration = 2.0 if solver == "nullspace" else 5.0
    roll = simulate(icub, ctrl, duration, record=("contacts",))
    q0 = icub.q_home
    assert q0[2] - roll.q[:, 2].min() < 0.10
    assert np.abs(roll.q[:, :3] - q0[:3]).max() < 0.01
    assert np.abs(roll.joint_q - q0[7:]).max() < 0.05
    assert _touching(roll) == {"l_sole", "r_sole"}
    weight = icub.model.total_mass * 9.81
    np.testing.assert_allclose(roll.forces[-1].sum(axis=0), [0, 0, weight], atol=0.02 * weight)
    if ctrl.mode == "limits":
        _check_forces(ctrl, roll, weight)
    assert roll.n_cone_violations == ctrl.n_cone_violations
    if solver == "qp":
        roll.save(tmp_path / "stand.npz")
        back = Rollout.load(tmp_path / "stand.npz")
        np.testing.assert_array_equal(back.forces, roll.forces)
        assert back.force_frames == ctrl.contacts.frames == roll.force_frames
        np.testing.assert_array_equal(back.cone_violated, roll.cone_violated)


@pytest.mark.parametrize(
    "solver", [s for s in ("qp", "bayesian", "hqp") if s in WHOLE_BODY_SOLVERS]
)
def test_g1_stands(solver):
    """The same controller on the Unitree G1 (its two feet, four points each): 3 s, the base
    within 1 cm (measured 0.8 mm), the joints within 0.05 rad, only the feet (the ankle roll
    links) touch the floor, Σ f = weight; qp's forces in the cones at every tick."""
    robot = get_robot("g1")
    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    contacts = ContactSet.from_robot(robot, ("left_foot", "right_foot"), mu=0.8, kp=100.0, kd=20.0)
    tasks = [
        ComAttractor("com", model.com(), kp=100.0, cov=1e-2),
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    ctrl = WholeBodyController(
        model, DefaultPrior(kd=0.0, sigma=10.0), tasks, solver, contacts=contacts, dt=DT
    )
    roll = simulate(robot, ctrl, 3.0, record=("contacts",))
    assert np.abs(roll.q[:, :3] - q0[:3]).max() < 0.01
    assert np.abs(roll.joint_q - q0[7:]).max() < 0.05
    assert _touching(roll) == {"left_ankle_roll_link", "right_ankle_roll_link"}
    weight = model.total_mass * 9.81
    np.testing.assert_allclose(roll.forces[-1].sum(axis=0), [0, 0, weight], atol=0.02 * weight)
    if ctrl.mode == "limits":
        _check_forces(ctrl, roll, weight)


def _push(robot, ctrl, force, duration_after):
    """Stand 0.2 s, push the hip sideways (``force`` [N] along +y on ``root_link`` for 0.15 s
    through MuJoCo's ``xfrc_applied``), then run ``duration_after`` [s]."""
    plant = robot.plant(DT)
    body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "root_link")
    rolls = [simulate(plant, ctrl, 0.2)]
    plant.data.xfrc_applied[body, 1] = force
    rolls.append(simulate(plant, ctrl, 0.15))
    plant.data.xfrc_applied[body] = 0.0
    if duration_after:
        rolls.append(simulate(plant, ctrl, duration_after))
    return rolls


@pytest.mark.parametrize("solver", [s for s in ("qp", "hqp") if s in WHOLE_BODY_SOLVERS])
def test_push_recovery(icub, solver):
    """A 60 N sideways push on the hip for 0.15 s moves the centre of mass by > 1 cm; 2 s
    later it is back within 2 mm, the base never dropped, only the soles touched the floor,
    and the forces stayed in the cones (the solvers with inequalities)."""
    weight = icub.model.total_mass * 9.81
    ctrl = _controller(icub, solver)
    rolls = _push(icub, ctrl, 60.0, 2.0)
    com0 = rolls[0].task_positions["com"][0]
    com = np.concatenate([r.task_positions["com"] for r in rolls])
    assert np.abs(com[:, 1] - com0[1]).max() > 0.01
    assert np.abs(com[-1] - com0).max() < 0.002
    q = np.concatenate([r.q for r in rolls])
    assert icub.q_home[2] - q[:, 2].min() < 0.10
    assert set().union(*map(_touching, rolls)) == {"l_sole", "r_sole"}
    for r in rolls:
        _check_forces(ctrl, r, weight)


@pytest.mark.skipif("bayesian" not in WHOLE_BODY_SOLVERS, reason="no bayesian")
def test_push_bayesian_pulls():
    """bayesian under the same push commands pulling forces (f_n < 0, outside the cones:
    counted), which the floor cannot give (it cannot express unilateral forces)."""
    icub = get_robot("icub_standing")
    bayes = _controller(icub, "bayesian")
    pushed = _push(icub, bayes, 60.0, 0.0)[1]
    assert pushed.n_cone_violations > 0
    assert pushed.forces[:, :, 2].min() < 0.0
    margins = np.array([bayes.contacts.cone_margin(fk) for fk in pushed.forces])
    assert pushed.n_cone_violations == int(np.count_nonzero((margins < -1e-6).any(axis=1)))


def test_joint_limits_bind(icub):
    """A posture reference beyond a joint's limit (l_shoulder_yaw to 2.0 rad, limit 1.745):
    with ``joint_limits`` every commanded q̈ keeps the one-step prediction
    ``q + q̇ dt + ½ q̈ dt²`` within the limit and the joint stops there (MuJoCo's step
    overshoots the prediction by O(dt²)); without, the commands drive it past the limit
    (MuJoCo's own joint limit then stops it, 1.6 cm beyond)."""
    model = icub.model
    j = model.actuated_joint_names.index("l_shoulder_yaw")
    q_max = model.q_max[7 + j]
    for flag in (True, False):
        base = _controller(icub, "qp")
        ref = icub.q_home[7:].copy()
        ref[j] = 2.0
        posture = Posture("posture", ref, kp=100.0, cov=1.0)
        ctrl = WholeBodyController(
            model,
            base.prior,
            [base.tasks[0], posture],
            "qp",
            contacts=base.contacts,
            dt=DT,
            joint_limits=flag,
        )
        roll = simulate(icub, ctrl, 1.0, record=())
        q, qd, qdd = roll.q[:, 7 + j], roll.qd[:, 6 + j], roll.qdd[:, 6 + j]
        predicted = q + qd * DT + 0.5 * qdd * DT**2
        if flag:
            assert predicted.max() <= q_max + 1e-9
            assert q.max() <= q_max + 2e-3
        else:
            assert predicted.max() > q_max + 1e-3


def test_bad_input(icub):
    model = icub.model
    contacts = ContactSet.from_robot(icub, SOLES)
    prior = DefaultPrior()
    with pytest.raises(InvalidInputError) as exc:
        WholeBodyController(model, prior, [], "damped", contacts=contacts, dt=DT)
    assert exc.value.param == "solver"
    with pytest.raises(InvalidInputError) as exc:
        WholeBodyController(model, prior, [], "qp", contacts=[PointContact("l_sole")], dt=DT)
    assert exc.value.param == "contacts"
    with pytest.raises(InvalidInputError) as exc:
        WholeBodyController(
            model,
            prior,
            [],
            "bayesian",
            Limits(G=np.zeros((1, 59)), h=[1.0]),
            contacts=contacts,
            dt=DT,
        )
    assert exc.value.param == "limits"
    with pytest.raises(ShapeError):
        WholeBodyController(model, prior, [], "qp", contacts=contacts, dt=DT, tau_max=np.ones(3))
    with pytest.raises(InvalidInputError):
        WholeBodyController(model, prior, [], "qp", contacts=contacts, dt=DT, force_sigma=0.0)
    for flag in ("torque_limits", "joint_limits"):
        with pytest.raises(InvalidInputError) as exc:
            WholeBodyController(model, prior, [], "qp", contacts=contacts, dt=DT, **{flag: "no"})
        assert exc.value.param == flag
    ctrl = WholeBodyController(
        model, prior, [], "qp", Limits(G=np.zeros((1, 35)), h=[1.0]), contacts=contacts, dt=DT
    )
    with pytest.raises(ShapeError) as exc:
        ctrl.step(0.0, icub.q_home, np.zeros(model.nv))
    assert exc.value.param == "limits"


def test_rows_from_the_joints_equal_the_contact_sets(icub):
    """The controller reads each contact point's rows from the joint that carries it (its
    Jacobian, velocity and acceleration, transported rigidly to the point); they equal
    ``ContactSet.rows``, which asks Pinocchio for every point's frame Jacobian and classical
    acceleration, at moving states (and the reduced equality rows built from them are those
    of the moment map ``T J``)."""
    ctrl = _controller(icub, "bayesian")
    model = icub.model
    for seed in range(3):
        q, qd = _moving_state(icub, seed=seed)
        ctrl.step(0.0, q, qd)  # anchors the contacts where they are at seed 0
        mine, ref = ctrl._rows(model), ctrl.contacts.rows(model)
        for field in ("J", "drift", "b_contact", "tau_A", "tau_b", "A_dyn", "b_dyn"):
            a, b = getattr(mine, field), getattr(ref, field)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(np.abs(b).max(), 1.0))
        np.testing.assert_allclose(mine.positions, ref.positions, atol=1e-14)
        np.testing.assert_array_equal(mine.G, ref.G)
        np.testing.assert_array_equal(mine.h, ref.h)
        A, b = ctrl._equalities(mine)
        T = ctrl._moment_map(ref)
        At = np.vstack((ref.A_dyn[:, : model.nv], T @ ref.J))
        bt = np.concatenate((ref.b_dyn, T @ ref.b_contact))
        norms = np.linalg.norm(
            np.hstack((At, np.vstack((ref.A_dyn[:, model.nv :], 0 * T)))), axis=1
        )
        np.testing.assert_allclose(A[:, : model.nv], At / norms[:, None], atol=1e-12)
        np.testing.assert_allclose(b, bt / norms, atol=1e-12 * np.abs(bt / norms).max())


@pytest.mark.parametrize("n_active", [8, 4])
def test_inequality_rows_are_the_friction_and_torque_rows(icub, n_active):
    """``G x ≤ h`` of the qp Problem: the active contacts' friction rows, then ``τ(x) ≤
    tau_max`` and ``−τ(x) ≤ tau_max`` for the joints with finite limits, against the rows
    stacked by numpy from ``ContactSet.friction_rows`` and ``tau_A``, ``tau_b``."""
    ctrl = _controller(icub)
    frames = ctrl.contacts.frames
    ctrl.set_active(frames[:n_active])
    nv = icub.model.nv
    q, qd = _moving_state(icub, seed=3)
    p = ctrl.problem(0.0, q, qd)
    rows = ctrl.last_rows
    G_f, h_f = ctrl.contacts.friction_rows()
    per = G_f.shape[0] // len(frames)  # rows per contact (the same cone for every corner)
    keep = np.concatenate([np.arange(c * per, (c + 1) * per) for c in range(n_active)])
    G_fx = np.hstack((np.zeros((G_f.shape[0], nv)), G_f))[keep]
    i = np.flatnonzero(np.isfinite(icub.model.tau_max[6:]))
    tm = icub.model.tau_max[6:][i]
    G_ref = np.vstack((G_fx, rows.tau_A[i], -rows.tau_A[i]))
    h_ref = np.concatenate((h_f[keep], tm - rows.tau_b[i], tm + rows.tau_b[i]))
    np.testing.assert_array_equal(p.limits.G, G_ref)
    np.testing.assert_array_equal(p.limits.h, h_ref)
