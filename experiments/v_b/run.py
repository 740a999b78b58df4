"""One Sec. V-B run (a cell of ``python -m experiments v_b``): the hip primitive and two
expert hand attractors, one solver, MuJoCo.

1. Demonstrations of the hip (the top of the torso): smooth paths (clamped cubic splines,
   at rest at both ends) from x ≈ −0.75 to x ≈ 0.75 m through a random mid-time via-point,
   at a height of 2.5 m up to a centimetre of noise at the knots (seeded); a 2-D ProMP of
   the hip is learned from them.
2. The robot starts at rest in the configuration (multi-frame IK) that puts the hip on the
   primitive's mean start and the hands on their targets.
3. Tasks, in priority order: ``hip`` (FrameProMPTask), ``left_hand``, ``right_hand``
   (Attractor, kp = 400 /s², covariance 1e-3), prior ``DefaultPrior``; MuJoCo under torque
   control. Errors: hip to the primitive's mean and to the demonstrated height, hands to
   their targets, at every tick.
4. ``priorities`` (one of ``wbc.promp.PRIORITY_ABLATIONS``) replaces the hip controller's
   learned time-varying priority (the spread of the demonstrations through ``K_ref``) by its
   time average, by ``c I``, or by the literal ``Σ_u/dt`` (``wbc.promp.ablate_priorities``);
   ``stochastic: true`` samples the hip's commands from their Gaussians (seeded by
   ``seed`` and ``trial``). Along the run, every ``shares_every`` ticks, each task's share of
   the combined command (``wbc.solvers.weight_shares``) is recorded.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from experiments import _vb
from experiments.v_b.ik import solve_ik
from wbc.control import Controller
from wbc.demonstrations import smooth_path
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError
from wbc.promp import ProMP, ProMPController, ablate_priorities
from wbc.robots import get_robot
from wbc.tasks import Attractor, DefaultPrior, FrameProMPTask

ROBOT = "planar_two_arm"
TASKS = ("hip", "left_hand", "right_hand")
SAMPLE_RATE = 100.0  # [Hz] of the demonstrations


def check(cfg: DictConfig) -> None:
    """The domain checks of a ``v_b`` config (:func:`experiments._vb.check` and the hip's
    and hands' own), typed errors naming the key."""
    _vb.check(cfg, ROBOT, ("hands.kp", "hands.cov", "prior.sigma"))
    if cfg.hip.n_demos < 2:
        raise InvalidInputError("hip.n_demos", f"expected at least 2, got {cfg.hip.n_demos}")
    if cfg.hip.n_basis < 3:
        raise InvalidInputError("hip.n_basis", f"expected at least 3, got {cfg.hip.n_basis}")
    for key in ("left_target", "right_target"):
        if len(cfg.hands[key]) != 2:
            raise ShapeError(f"hands.{key}", "expected a planar target [x, y] in metres")


def hip_demonstrations(cfg: DictConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n_demos`` demonstrated hip paths ``(times (T,), positions (T, 2))`` [s], [m]."""
    h = cfg.hip
    rng = np.random.default_rng(cfg.seed)
    T = cfg.duration
    t = np.linspace(0.0, T, int(round(T * SAMPLE_RATE)) + 1)
    knots = [0.0, T / 2, T]
    demos = []
    for _ in range(h.n_demos):
        x = [
            h.x_start + h.sigma_end * rng.standard_normal(),
            0.5 * (h.x_start + h.x_end) + h.sigma_mid * rng.standard_normal(),
            h.x_end + h.sigma_end * rng.standard_normal(),
        ]
        y = h.height + h.sigma_height * rng.standard_normal(3)
        pos, _, _ = smooth_path(knots, np.column_stack([x, y]), t)
        demos.append((t, pos))
    return demos


def learn_hip(cfg: DictConfig) -> ProMP:
    return ProMP.fit(hip_demonstrations(cfg), n_basis=cfg.hip.n_basis, cov_reg=cfg.hip.cov_reg)


def start_configuration(robot, cfg: DictConfig, hip0: np.ndarray) -> np.ndarray:
    """Rest configuration with the hip at ``hip0`` and the hands on their targets."""
    targets = {
        "hip": hip0,
        "left_hand": np.asarray(cfg.hands.left_target, dtype=float),
        "right_hand": np.asarray(cfg.hands.right_target, dtype=float),
    }
    q0 = robot.q_home.copy()
    q0[3:] = 0.0  # arms stretched sideways: each hand solved on its own side of the torso
    return solve_ik(robot.model, targets, q0)


def start_velocity(robot, q0: np.ndarray, hip_velocity: np.ndarray) -> np.ndarray:
    """Joint velocity (n,) that gives the hip the primitive's mean start velocity and the
    hands none (the fitted mean starts with a few mm/s, the demonstrations at rest)."""
    model = robot.model
    model.update(q0, np.zeros(model.nv))
    J = np.vstack([model.frame_jacobian(f)[:2] for f in TASKS])  # (6, n)
    return np.linalg.pinv(J) @ np.concatenate([hip_velocity, np.zeros(4)])


def command_rng(cfg: DictConfig) -> np.random.Generator | None:
    """The generator of the sampled commands (``stochastic: true``), seeded per trial."""
    if not cfg.stochastic:
        return None
    return np.random.default_rng([cfg.seed, cfg.trial])


def hip_controller(hip: ProMP, cfg: DictConfig) -> ProMPController:
    """The hip's ProMP controller with the configured priorities (and command sampling)."""
    ctrl = ProMPController(hip, cfg.dt, rng=command_rng(cfg))
    return ablate_priorities([ctrl], cfg.priorities)[0]


def direction_shares(problem, name: str) -> np.ndarray:
    """Per task direction ``k`` of task ``name`` (d,): the share of its own command in the
    combined acceleration of that direction, ``[P (P + Σ_i)⁻¹]_kk`` with ``P = J_i Λ_{−i}⁻¹
    J_iᵀ`` the covariance of the task's acceleration under the prior and the other tasks
    (``Λ_{−i} = Σ_q⁻¹ + Σ_{j≠i} J_jᵀ Σ_j⁻¹ J_j``): 1 where the task dictates, 0 where it yields."""
    p = problem
    lam = np.linalg.inv(p.Sq)
    Ji = Si = None
    for i, task in enumerate(p.tasks):
        o0, o1 = p.offsets[i], p.offsets[i + 1]
        J, S = p.J[o0:o1], p.S[o0:o1, o0:o1]
        if task.name == name:
            Ji, Si = J, S
        else:
            lam = lam + J.T @ np.linalg.solve(S, J)
    if Ji is None:
        raise UnknownNameError("name", name, [t.name for t in p.tasks])
    P = Ji @ np.linalg.solve(lam, Ji.T)
    return np.diag(P @ np.linalg.inv(P + Si))


def run(cfg: DictConfig) -> dict:
    """The run's result record: error time series and final errors [m], the joint path, the
    weight shares along the run; a failed run's record says why (``failure``)."""
    check(cfg)
    robot = get_robot(cfg.robot.name)
    hip = learn_hip(cfg)
    mu0 = hip.mean(0.0)[:2]  # (2,) [m]
    q0 = start_configuration(robot, cfg, mu0)
    qd0 = start_velocity(robot, q0, hip.mean(0.0)[2:])
    kp, cov = cfg.hands.kp, cfg.hands.cov
    left = np.asarray(cfg.hands.left_target, dtype=float)
    right = np.asarray(cfg.hands.right_target, dtype=float)
    tasks = [
        FrameProMPTask("hip", "hip", hip_controller(hip, cfg), axes=(0, 1)),
        Attractor("left_hand", "left_hand", left, kp=kp, cov=cov, axes=(0, 1)),
        Attractor("right_hand", "right_hand", right, kp=kp, cov=cov, axes=(0, 1)),
    ]
    options = _vb.solver_options(cfg)
    ctrl = Controller(
        robot.model,
        DefaultPrior(kd=cfg.prior.kd, sigma=cfg.prior.sigma),
        tasks,
        cfg.solver.name,
        dt=cfg.dt,
        solver_options=options,
    )
    roll, failure, wall = _vb.simulate_record(robot, ctrl, cfg, q0=q0, qd0=qd0)
    grid = np.linspace(0.0, hip.duration, 61)
    record = {
        "solver": cfg.solver.name,
        "priorities": cfg.priorities,
        "stochastic": cfg.stochastic,
        "trial": cfg.trial,
        "options": options,
        "failure": failure,
        "wall_time_s": wall,
        "q0": q0,
        "hip_mean": hip.mean(grid)[:, :2],
        "hip_std": np.sqrt(np.stack([np.diag(c)[:2] for c in hip.cov(grid)])),
        "targets": {"left_hand": left, "right_hand": right},
    }
    if roll is None:
        return record
    times = roll.times
    hip_x = roll.task_positions["hip"]
    share_t, shares, problems = _vb.shares_along(ctrl, roll, cfg.shares_every)
    errors = {
        "hip": np.linalg.norm(hip_x - hip.mean(times)[:, :2], axis=1),
        "hip_height": np.abs(hip_x[:, 1] - cfg.hip.height),
        "left_hand": np.linalg.norm(roll.task_positions["left_hand"] - left, axis=1),
        "right_hand": np.linalg.norm(roll.task_positions["right_hand"] - right, axis=1),
    }
    record.update(
        {
            "times": times,
            "errors": errors,
            "final_error": {k: float(v[-1]) for k, v in errors.items()},
            "limits": roll.limits_summary(),
            "max_error": {k: float(v.max()) for k, v in errors.items()},
            "rms_error": {k: float(np.sqrt(np.mean(v**2))) for k, v in errors.items()},
            "q": roll.q,
            "hip_path": hip_x,
            "share_times": share_t,
            "shares": shares,
            "hip_direction_share": np.array([direction_shares(p, "hip") for p in problems]),
            "hip_sd": np.sqrt(np.stack([np.diag(c)[:2] for c in hip.cov(share_t)])),
            "mean_solve_time_us": 1e6 * float(np.mean(roll.solve_time)),
        }
    )
    return record
