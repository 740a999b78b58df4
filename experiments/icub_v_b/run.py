"""One iCub Sec. V-B run (a cell of ``python -m experiments icub_v_b``): two hand
primitives whose importance is learned, one solver, MuJoCo.

    python -m experiments icub_v_b cell solver=nullspace order=[right,left]
    python -m experiments icub_v_b cell solver=hqp order=[right,left] limits.kind=damper \
        ++solver.options.tol=1e-5

The paper (Sec. V-B, Fig. 4): "We defined a target for each hand of the robot to be reached
with high accuracy at different time points. The hip of the robot should remain fixed for
maintaining balance." Here the importance over time is learned from demonstrations:

1. The iCub upper body (17 joints), base fixed at the hip (``get_robot("icub")``).
2. Demonstrations, one hand at a time, by the inverse-kinematics expert
   (``wbc.demonstrations.inverse_kinematics_path`` from ``q_home``): a smooth palm path
   (clamped cubic spline, at rest at both ends) from the palm at ``q_home`` (isotropic noise
   of ``start_sd``) through knots ``[time, x, y, z, sd]`` (world [m], isotropic noise of
   ``sd``): at the hand's own time a tight knot on its target (sd 3 mm), at the other times
   loose ones (sd 4 cm) around a hover point. A sampled path the arm cannot follow within
   its joint limits is drawn again (counted, at most ``max_redraws``). The palm positions
   along the IK joint path are the demonstration.
3. A 3-D ProMP per palm (``l_gripper``, ``r_gripper``), a ``FrameProMPTask`` each, with
   robust tracking; their priorities are the learned ones (the spread of the demonstrations
   through ``K_ref``) or an ablation (``priorities``, ``wbc.promp.ablate_priorities``);
   ``stochastic: true`` samples their commands (seeded by ``seed`` and ``trial``).
4. Tasks in the order ``order`` (the hierarchy of ``nullspace`` and ``hqp``), then
   ``posture`` (``Posture`` towards ``q_home``); prior ``DefaultPrior``. The robot starts at
   rest in ``q_home``. ``limits.kind`` (``qp`` and ``hqp`` only): ``none``; ``damper``
   (:class:`DamperLimits`: each joint's acceleration bounded so that it approaches its
   range, less a margin, no faster than a critically damped PD, plus the torque limits); or
   ``one_step`` (:class:`wbc.control.RobotLimits`: stay within the range over the next
   control step, and the torque limits).
5. Measured at every tick: each hand's distance to its target [m]; at each hand's own time
   its error and the other hand's distance; the torque over the joint's limit, the torso
   excursion and the ``head`` displacement; every ``shares_every`` ticks each task's share
   of the command (``wbc.solvers.weight_shares``).
"""

from __future__ import annotations

import json

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments import _vb
from wbc.control import Controller, RobotLimits
from wbc.demonstrations import inverse_kinematics_path, smooth_path
from wbc.errors import InvalidInputError, ShapeError, SolverError, UnknownNameError
from wbc.promp import ProMP, ProMPController, ablate_priorities
from wbc.robots import get_robot
from wbc.solvers import Limits, get_solver, torque_limits
from wbc.tasks import DefaultPrior, FrameProMPTask, Posture

ROBOT = "icub"
HANDS = ("left", "right")
TORSO = slice(0, 3)  # torso_pitch, torso_roll, torso_yaw
SAMPLE_RATE = 50.0  # [Hz] of the demonstrations
LIMIT_KINDS = ("none", "damper", "one_step")


class DamperLimits:
    """Joint-range and torque limits for ``qp`` / ``hqp`` in a velocity-damper form.

    ``kp (q_min + m − q) − kd q̇ ≤ q̈ ≤ kp (q_max − m − q) − kd q̇`` with ``kd = 2 √kp``:
    where a bound is active the joint moves like a critically damped PD towards its range
    less the margin ``m`` and never overshoots it, whatever the control step (the one-step
    form of :func:`wbc.solvers.joint_limits` lets a joint arrive at its limit at speed and
    then asks for a stop within one step, which the torque limits cannot give). The two
    bounds never cross (their gap is ``kp (q_max − q_min − 2 m) > 0`` for any ``q, q̇``).
    With ``torque``, also ``−tau_max ≤ M q̈ + h ≤ tau_max``.

    Parameters
    ----------
    kp : float
        [1/s²] stiffness of the bound (``kd = 2 √kp`` [1/s]).
    margin : float
        [rad] kept from each end of the range (less than half of every range).
    torque : bool
        Also the model's torque limits.
    """

    def __init__(self, kp: float, margin: float, torque: bool = True):
        self.kp, self.kd, self.margin, self.torque = kp, 2.0 * np.sqrt(kp), margin, torque

    def __call__(self, model, t: float, dt: float) -> Limits:
        q, qd = model.q, model.qd
        span = model.q_max - model.q_min
        finite = np.isfinite(span)
        if np.any(finite & (2.0 * self.margin >= span)):
            raise InvalidInputError(
                "limits.margin_deg",
                f"{np.degrees(self.margin):g}° is not less than half of every joint's range "
                f"(the narrowest is {np.degrees(span[finite].min()):g}°)",
            )
        lo = self.kp * (model.q_min + self.margin - q) - self.kd * qd
        hi = self.kp * (model.q_max - self.margin - q) - self.kd * qd
        lo = np.where(np.isfinite(model.q_min), lo, -np.inf)
        hi = np.where(np.isfinite(model.q_max), hi, np.inf)
        lim = Limits(qdd_min=lo, qdd_max=hi)
        if self.torque:
            tmax = model.tau_max
            lim = lim & torque_limits(model.mass_matrix(), model.nonlinear_effects(), -tmax, tmax)
        return lim


def robot_limits(robot, cfg: DictConfig):
    """The ``limits`` callable for the Controller from ``cfg.limits`` (None for ``none``)."""
    kind = cfg.limits.kind
    if kind == "none":
        return None
    if kind == "one_step":
        return RobotLimits(position=True, velocity=True, torque=cfg.limits.torque)
    return DamperLimits(cfg.limits.kp, np.radians(cfg.limits.margin_deg), cfg.limits.torque)


def check(cfg: DictConfig) -> None:
    """The domain checks of an ``icub_v_b`` config (:func:`experiments._vb.check` and the
    limits', order's, demonstrations' and hands' own), typed errors naming the key."""
    _vb.check(cfg, ROBOT, ("posture.kp", "posture.cov", "prior.kd", "prior.sigma"))
    kind = cfg.limits.kind
    if kind not in LIMIT_KINDS:
        raise UnknownNameError("limits.kind", kind, list(LIMIT_KINDS))
    for k in cfg.limited:
        if k not in LIMIT_KINDS:
            raise UnknownNameError("limited", k, list(LIMIT_KINDS))
    if kind != "none" and not get_solver(cfg.solver.name).supports_limits:
        raise InvalidInputError(
            "limits.kind", f"{kind!r}: solver {cfg.solver.name} cannot enforce limits (qp, hqp)"
        )
    for key in ("limits.kp", "limits.margin_deg"):
        if not OmegaConf.select(cfg, key) > 0:
            raise InvalidInputError(
                key, f"expected a positive number, got {OmegaConf.select(cfg, key)}"
            )
    if sorted(cfg.order) != sorted(HANDS):
        raise InvalidInputError(
            "order", f"expected a permutation of {list(HANDS)}, got {list(cfg.order)}"
        )
    if cfg.demos.n_demos < 2 or cfg.demos.n_basis < 3:
        raise InvalidInputError("demos.n_demos", "expected n_demos >= 2 and n_basis >= 3")
    if not cfg.demos.start_sd >= 0:
        raise InvalidInputError("demos.start_sd", f"expected >= 0, got {cfg.demos.start_sd}")
    for hand in HANDS:
        h = cfg.hands[hand]
        if len(h.target) != 3:
            raise ShapeError(f"hands.{hand}.target", "expected a 3-D target [x, y, z] in metres")
        if not np.all(np.isfinite(np.asarray(h.target, dtype=float))):
            raise InvalidInputError(f"hands.{hand}.target", f"not finite: {list(h.target)}")
        if not 0.0 < h.time < cfg.duration - cfg.dt:
            raise InvalidInputError(
                f"hands.{hand}.time", f"{h.time} s is not inside the run (0, {cfg.duration}) s"
            )
        knots = np.asarray(OmegaConf.to_container(h.knots), dtype=float)
        if knots.ndim != 2 or knots.shape[1] != 5 or knots.shape[0] < 1:
            raise ShapeError(f"hands.{hand}.knots", "expected rows [time, x, y, z, sd]")
        kt = knots[:, 0]
        if kt[0] <= 0.0 or abs(kt[-1] - cfg.duration) > 1e-9 or np.any(np.diff(kt) <= 0):
            raise InvalidInputError(
                f"hands.{hand}.knots",
                f"times must rise from above 0 to the duration, got {kt.tolist()}",
            )
        if np.any(knots[:, 4] < 0):
            raise InvalidInputError(f"hands.{hand}.knots", "a knot sd is negative")


def demonstrations(robot, cfg: DictConfig, hand: str) -> tuple[list, int]:
    """``n_demos`` demonstrations ``(times (T,), palm positions (T, 3))`` [s], [m] of one hand
    by the IK expert, and how many sampled paths it refused (out of reach or joint limits)."""
    model, h = robot.model, cfg.hands[hand]
    frame = h.frame
    model.update(robot.q_home, np.zeros(model.nv))
    home = model.frame_position(frame).copy()
    knots = np.asarray(OmegaConf.to_container(h.knots), dtype=float)  # (K, 5)
    kt = np.concatenate([[0.0], knots[:, 0]])
    means = np.vstack([home, knots[:, 1:4]])  # (K + 1, 3) [m]
    sds = np.concatenate([[cfg.demos.start_sd], knots[:, 4]])[:, None]
    rng = np.random.default_rng([cfg.seed, HANDS.index(hand)])
    T = cfg.duration
    t = np.linspace(0.0, T, int(round(T * SAMPLE_RATE)) + 1)
    demos, refused = [], 0
    zero = np.zeros(model.nv)
    while len(demos) < cfg.demos.n_demos:
        wp = means + sds * rng.standard_normal(means.shape)
        x, _, _ = smooth_path(kt, wp, t)
        try:
            q = inverse_kinematics_path(model, frame, x, robot.q_home, max_iter=200)
        except SolverError:
            refused += 1
            if refused > cfg.demos.max_redraws:
                raise InvalidInputError(
                    f"hands.{hand}.knots", f"the expert refused {refused} sampled paths"
                ) from None
            continue
        X = np.empty_like(x)
        for i, qi in enumerate(q):
            model.update(qi, zero)
            X[i] = model.frame_position(frame)
        demos.append((t, X))
    return demos, refused


_LEARNED: dict[str, tuple] = {}  # learn_hands results by the configuration that made them


def learn_hands(robot, cfg: DictConfig) -> tuple[dict[str, ProMP], dict[str, int]]:
    """Each hand's palm ProMP (3-D) and the number of refused sampled paths (computed once
    per demonstration configuration in a process: the rows of one experiment share them)."""
    key = json.dumps(
        OmegaConf.to_container(
            OmegaConf.masked_copy(cfg, ["seed", "duration", "dt", "demos", "hands"]), resolve=True
        ),
        sort_keys=True,
    )
    if key not in _LEARNED:
        _LEARNED[key] = _learn_hands(robot, cfg)
    pms, refused = _LEARNED[key]
    return dict(pms), dict(refused)


def _learn_hands(robot, cfg: DictConfig) -> tuple[dict[str, ProMP], dict[str, int]]:
    pms, refused = {}, {}
    for hand in HANDS:
        demos, refused[hand] = demonstrations(robot, cfg, hand)
        pms[hand] = ProMP.fit(demos, n_basis=cfg.demos.n_basis, cov_reg=cfg.demos.cov_reg)
    return pms, refused


def hand_controllers(pms: dict[str, ProMP], cfg: DictConfig) -> dict[str, ProMPController]:
    """The hands' ProMP controllers (robust tracking), with the configured priorities; with
    ``stochastic`` each samples its commands from its own generator (seed, trial, hand)."""
    ctrls = []
    for i, hand in enumerate(HANDS):
        rng = np.random.default_rng([cfg.seed, cfg.trial, i]) if cfg.stochastic else None
        ctrls.append(ProMPController(pms[hand], cfg.dt, robust=cfg.robust, rng=rng))
    return dict(zip(HANDS, ablate_priorities(ctrls, cfg.priorities), strict=True))


def build_controller(robot, cfg: DictConfig, ctrls: dict[str, ProMPController]) -> Controller:
    tasks = [
        FrameProMPTask(f"{hand}_hand", cfg.hands[hand].frame, ctrls[hand]) for hand in cfg.order
    ]
    tasks.append(Posture("posture", robot.q_home.copy(), kp=cfg.posture.kp, cov=cfg.posture.cov))
    return Controller(
        robot.model,
        DefaultPrior(kd=cfg.prior.kd, sigma=cfg.prior.sigma),
        tasks,
        cfg.solver.name,
        robot_limits(robot, cfg),
        dt=cfg.dt,
        solver_options=_vb.solver_options(cfg),
    )


def frame_path(model, frame: str, q: np.ndarray) -> np.ndarray:
    """``frame``'s position (N, 3) [m] along the joint path ``q`` (N, 17)."""
    zero = np.zeros(model.nv)
    out = np.empty((q.shape[0], 3))
    for k, qk in enumerate(q):
        model.update(qk, zero)
        out[k] = model.frame_position(frame)
    return out


def run(cfg: DictConfig) -> dict:
    """The run's result record: distances over time [m], the metrics, the shares, the path;
    a failed run's record says why (``failure``)."""
    check(cfg)
    robot = get_robot(cfg.robot.name)
    pms, refused = learn_hands(robot, cfg)
    ctrl = build_controller(robot, cfg, hand_controllers(pms, cfg))
    dt = cfg.dt
    targets = {h: np.asarray(cfg.hands[h].target, dtype=float) for h in HANDS}
    due = {h: cfg.hands[h].time for h in HANDS}
    roll, failure, wall = _vb.simulate_record(robot, ctrl, cfg, q0=robot.q_home)
    record = {
        "solver": cfg.solver.name,
        "priorities": cfg.priorities,
        "stochastic": cfg.stochastic,
        "trial": cfg.trial,
        "order": list(cfg.order),
        "limits_kind": cfg.limits.kind,
        "options": _vb.solver_options(cfg),
        "failure": failure,
        "wall_time_s": wall,
        "targets": targets,
        "target_times": due,
        "refused_demos": refused,
        "mean_to_target_at_time": {
            h: float(np.linalg.norm(pms[h].mean(due[h])[:3] - targets[h])) for h in HANDS
        },
    }
    if roll is None:
        return record
    times = roll.times
    dist = {h: np.linalg.norm(roll.task_positions[f"{h}_hand"] - targets[h], axis=1) for h in HANDS}
    tick = {h: int(round(due[h] / dt)) for h in HANDS}
    other = {"left": "right", "right": "left"}
    ratio = np.abs(roll.tau) / robot.model.tau_max  # (N, 17) commanded torque / limit
    peak = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    head = frame_path(robot.model, "head", roll.q)  # top of the torso, 23 cm above the hip
    torso_dq = np.abs(roll.q[:, TORSO] - roll.q[0, TORSO]).max(axis=0)
    m = robot.model
    excess = np.maximum(roll.q - m.q_max, m.q_min - roll.q)  # (N, 17) [rad] > 0: past a limit
    near = excess > -np.radians(1.0)  # within 1° of an end of its range, or past it
    share_t, shares, _ = _vb.shares_along(ctrl, roll, cfg.shares_every)
    record.update(
        {
            "times": times,
            "distance": dist,
            "error_at_time": {h: float(dist[h][tick[h]]) for h in HANDS},
            "other_at_time": {h: float(dist[other[h]][tick[h]]) for h in HANDS},
            "final_distance": {h: float(dist[h][-1]) for h in HANDS},
            "peak_torque_ratio": float(ratio[peak]),
            "limits": roll.limits_summary(),
            "peak_torque_joint": robot.joint_names[peak[1]],
            "peak_torque_time": float(times[peak[0]]),
            "past_limit_deg": float(np.degrees(max(0.0, excess.max()))),
            "at_limit_at_time": {
                h: [robot.joint_names[j] for j in np.flatnonzero(near[tick[h]])] for h in HANDS
            },
            "torso_max_dq_deg": dict(
                zip(robot.joint_names[TORSO], np.degrees(torso_dq).tolist(), strict=True)
            ),
            "head_max_displacement": float(np.linalg.norm(head - head[0], axis=1).max()),
            "share_times": share_t,
            "shares": shares,
            "hand_sd": {
                h: np.sqrt(np.array([np.trace(c[:3, :3]) / 3 for c in pms[h].cov(share_t)]))
                for h in HANDS
            },
            "hand_paths": {h: roll.task_positions[f"{h}_hand"] for h in HANDS},
            "q": roll.q,
            "mean_solve_time_us": 1e6 * float(np.mean(roll.solve_time)),
        }
    )
    return record
