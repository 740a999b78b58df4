"""One iCub Sec. V-B run: two hand attractors with time-varying importance, one solver, MuJoCo.

    python -m experiments.icub_v_b.run solver=qp
    python -m experiments.icub_v_b.run -m solver=bayesian,qp,damped,nullspace

The paper (Sec. V-B, Fig. 4): "We defined a target for each hand of the robot to be reached
with high accuracy at different time points. The hip of the robot should remain fixed for
maintaining balance." Here:

1. The iCub upper body (17 joints), base fixed at the hip (``get_robot("icub")``): the hip
   cannot move, by construction; the torso joints can, and their motion is reported.
2. Each target is checked to be reachable first (``inverse_kinematics_path`` from
   ``q_home``, within the joint limits), else the configuration is refused.
3. Tasks, in priority order: ``left_hand``, ``right_hand`` (``Attractor`` on the palm frames
   ``l_gripper`` / ``r_gripper``, constant targets, ``kp`` = 100 /s²), ``posture``
   (``Posture`` towards ``q_home``); prior ``DefaultPrior``. The attractors' covariances
   follow :func:`importance`: tight (1e-4) on ``[t_i − lead, t_i + hold]`` around the hand's
   own time ``t_i``, loose (1e2) away from it, log-linear ramps of ``ramp`` seconds between.
   The robot starts at rest in ``q_home``; MuJoCo under torque control.
4. Measured at every tick: each hand's distance to its target [m], the commanded torque over
   the joint's limit, the torso joints' excursion from the start and the displacement of
   the ``head`` frame (the top of the torso, where the neck is welded; 23 cm above the hip).
"""

from __future__ import annotations

import time

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._common import hydra_cli
from wbc.control import Controller, simulate
from wbc.demonstrations import inverse_kinematics_path
from wbc.errors import InvalidInputError, ShapeError, SolverError, UnknownNameError, WbcError
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import Attractor, DefaultPrior, Posture

ROBOT = "icub"
HANDS = ("left", "right")
TORSO = slice(0, 3)  # torso_pitch, torso_roll, torso_yaw


def check_config(cfg: DictConfig) -> None:
    """Typed errors for a malformed configuration, naming the key."""
    if cfg.robot.name != ROBOT:
        raise UnknownNameError("robot.name", str(cfg.robot.name), [ROBOT])
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", str(cfg.solver.name), available_solvers())
    positive = (
        "duration",
        "dt",
        "hands.kp",
        "importance.tight",
        "importance.loose",
        "importance.ramp",
        "posture.kp",
        "posture.cov",
        "prior.kd",
        "prior.sigma",
    )
    for key in positive:
        value = OmegaConf.select(cfg, key)
        if not float(value) > 0:
            raise InvalidInputError(key, f"expected a positive number, got {value}")
    for key in ("importance.lead", "importance.hold"):
        value = OmegaConf.select(cfg, key)
        if not float(value) >= 0:
            raise InvalidInputError(key, f"expected a non-negative number, got {value}")
    imp = cfg.importance
    if float(imp.tight) > float(imp.loose):
        raise InvalidInputError(
            "importance.tight", f"{imp.tight} is looser than importance.loose = {imp.loose}"
        )
    steps = float(cfg.duration) / float(cfg.dt)
    if abs(steps - round(steps)) > 1e-6:
        raise InvalidInputError("dt", f"duration {cfg.duration} s is not a multiple of dt")
    for hand in HANDS:
        h = cfg.hands[hand]
        if len(h.target) != 3:
            raise ShapeError(f"hands.{hand}.target", "expected a 3-D target [x, y, z] in metres")
        if not np.all(np.isfinite(np.asarray(h.target, dtype=float))):
            raise InvalidInputError(f"hands.{hand}.target", f"not finite: {list(h.target)}")
        if not 0.0 < float(h.time) < float(cfg.duration) - float(cfg.dt):
            raise InvalidInputError(
                f"hands.{hand}.time", f"{h.time} s is not inside the run (0, {cfg.duration}) s"
            )


def importance(t_i: float, imp) -> callable:
    """The covariance schedule ``t → cov`` [m²/s⁴] of an attractor due at ``t_i`` [s].

    ``tight`` on ``[t_i − lead, t_i + hold]``, ``loose`` farther than ``ramp`` outside it,
    log-linear (``log10 cov`` linear in t) in between: the importance rises before the target
    time so that the attractor (time constant 1/√kp) has converged by ``t_i``, and falls
    after, handing the joints back to the other hand and the posture.
    """
    tight, loose = float(imp.tight), float(imp.loose)
    a, b, ramp = t_i - float(imp.lead), t_i + float(imp.hold), float(imp.ramp)
    lt, ll = np.log10(tight), np.log10(loose)

    def cov(t: float) -> float:
        if a <= t <= b:
            return tight
        s = min(((a - t) if t < a else (t - b)) / ramp, 1.0)
        return float(10.0 ** (lt + (ll - lt) * s))

    return cov


def check_reachable(robot, cfg: DictConfig) -> dict[str, np.ndarray]:
    """Each hand's IK configuration (17,) for its target, from ``q_home``; refuses a target
    the arm cannot reach within the joint limits (``InvalidInputError`` naming the key)."""
    out = {}
    for hand in HANDS:
        h = cfg.hands[hand]
        x = np.asarray(h.target, dtype=float)[None]
        try:
            q = inverse_kinematics_path(robot.model, str(h.frame), x, robot.q_home)
        except SolverError as exc:
            raise InvalidInputError(
                f"hands.{hand}.target", f"{list(h.target)} is not reachable by {h.frame}: {exc}"
            ) from exc
        out[hand] = q[-1]
    return out


def build_controller(robot, cfg: DictConfig) -> Controller:
    kp = float(cfg.hands.kp)
    tasks = [
        Attractor(
            f"{hand}_hand",
            str(cfg.hands[hand].frame),
            np.asarray(cfg.hands[hand].target, dtype=float),
            kp=kp,
            cov=importance(float(cfg.hands[hand].time), cfg.importance),
        )
        for hand in HANDS
    ]
    tasks.append(
        Posture(
            "posture", robot.q_home.copy(), kp=float(cfg.posture.kp), cov=float(cfg.posture.cov)
        )
    )
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    return Controller(
        robot.model,
        DefaultPrior(kd=float(cfg.prior.kd), sigma=float(cfg.prior.sigma)),
        tasks,
        str(cfg.solver.name),
        dt=float(cfg.dt),
        solver_options=options,
    )


def frame_path(model, frame: str, q: np.ndarray) -> np.ndarray:
    """``frame``'s position (N, 3) [m] along the joint path ``q`` (N, 17)."""
    zero = np.zeros(model.nv)
    out = np.empty((q.shape[0], 3))
    for k, qk in enumerate(q):
        model.update(qk, zero)
        out[k] = model.frame_position(frame)
    return out


def run(cfg: DictConfig, *, quiet: bool = False) -> dict:
    """The run's result record: distances over time [m], the metrics, the joint path."""
    check_config(cfg)
    robot = get_robot(cfg.robot.name)
    ik = check_reachable(robot, cfg)
    ctrl = build_controller(robot, cfg)
    dt = float(cfg.dt)
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    targets = {h: np.asarray(cfg.hands[h].target, dtype=float) for h in HANDS}
    due = {h: float(cfg.hands[h].time) for h in HANDS}
    t0 = time.perf_counter()
    failure = ""
    try:
        roll = simulate(
            robot, ctrl, float(cfg.duration), q0=robot.q_home, record=("tasks", "timing")
        )
    except WbcError as exc:  # a failed solve or a blow-up is a result, recorded
        roll, failure = None, f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    record = {
        "solver": str(cfg.solver.name),
        "options": options,
        "failure": failure,
        "wall_time_s": wall,
        "targets": targets,
        "target_times": due,
        "ik_configurations": ik,
    }
    if roll is None:
        if not quiet:
            print(f"[icub_v_b/{cfg.solver.name}] {failure}", flush=True)
        return record
    times = roll.times
    dist = {h: np.linalg.norm(roll.task_positions[f"{h}_hand"] - targets[h], axis=1) for h in HANDS}
    tick = {h: int(round(due[h] / dt)) for h in HANDS}
    other = {"left": "right", "right": "left"}
    ratio = np.abs(roll.tau) / robot.model.tau_max  # (N, 17) commanded torque / limit
    peak = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    head = frame_path(robot.model, "head", roll.q)  # top of the torso, 23 cm above the hip
    torso_dq = np.abs(roll.q[:, TORSO] - roll.q[0, TORSO]).max(axis=0)
    record.update(
        {
            "times": times,
            "distance": dist,
            "cov": {
                h: np.array([importance(due[h], cfg.importance)(t) for t in times]) for h in HANDS
            },
            # each hand at its own target time, and the other hand at that time
            "error_at_time": {h: float(dist[h][tick[h]]) for h in HANDS},
            "other_at_time": {h: float(dist[other[h]][tick[h]]) for h in HANDS},
            "final_distance": {h: float(dist[h][-1]) for h in HANDS},
            "peak_torque_ratio": float(ratio[peak]),
            "peak_torque_joint": robot.joint_names[peak[1]],
            "peak_torque_time": float(times[peak[0]]),
            "peak_torque_ratio_per_joint": dict(
                zip(robot.joint_names, ratio.max(axis=0).tolist(), strict=True)
            ),
            "torso_max_dq_deg": dict(
                zip(robot.joint_names[TORSO], np.degrees(torso_dq).tolist(), strict=True)
            ),
            "head_max_displacement": float(np.linalg.norm(head - head[0], axis=1).max()),
            "q": roll.q,
            "mean_solve_time_us": 1e6 * float(np.mean(roll.solve_time)),
        }
    )
    if not quiet:
        e, o = record["error_at_time"], record["other_at_time"]
        print(
            f"[icub_v_b/{cfg.solver.name}] left hand at t = {due['left']:g} s: "
            f"{100 * e['left']:.2f} cm (right {100 * o['left']:.1f} cm away); right hand at "
            f"t = {due['right']:g} s: {100 * e['right']:.2f} cm (left {100 * o['right']:.1f} cm "
            f"away); peak |tau|/limit {record['peak_torque_ratio']:.2f} "
            f"({record['peak_torque_joint']})  ({wall:.1f} s)",
            flush=True,
        )
    return record


main = hydra_cli("icub_v_b", run)


if __name__ == "__main__":
    main()
