"""Drive a planar arm to, near and past full extension with two conflicting tasks.

One run per robot case (``cases``; ``case_defs.<case>``), reach and method. Task 1
(priority 1): the end effector follows a ProMP learned from task-space demonstrations that go
radially out to ``reach`` [m] at t = 1 s and back (an arm of n links of 1 m is singular at
n m; its Jacobian loses the radial direction). Task 2 conflicts with extension:

* ``planar3``: a posture task that bends joints 2 and 3 (``task2.kind: posture``). 2 + 2
  task rows on 3 joints: nothing is left to the prior, so its weighting cannot show in the
  strict hierarchy;
* ``planar7``: the 7-link arm, a posture task that keeps its middle joint (joint 4) bent.
  2 + 1 task rows on 7 joints: 4 joints are redundant and move as the prior metric ``Σ_q``
  says (``task2.kind: frame`` instead holds a frame's position, e.g. the tip of link 3).

The same tasks go to every method; only the combination differs:

* ``nullspace`` (strict hierarchy, undamped pseudo-inverses) with ``Σ_q = I`` (Table I row
  1, the generalised inverse) and ``Σ_q = M⁻¹`` (row 2, weighted by the inverse mass: the
  prior is ``DefaultPrior(weighting="inertia")``);
* ``damped`` (``Σ_q = I``, ``Σ_i = λ I``) for each λ;
* ``bayesian`` (row 3) with the ProMP's priority for task 1 (``spread``: its demonstrated
  state spread through ``K_ref``) and ``task2.cov``, both in (units/s²)².

Task 1's controller tracks robustly (``task1.robust``, Sec. III-D): the arm starts at rest,
off the primitive's start distribution (the basis fit of demonstrations that start at rest
has a small non-zero mean velocity and a far smaller spread).

Per run: peak joint acceleration and torque (overall and per joint), rms torque, the
end-effector error to the ProMP mean, the task-2 error, the smallest singular value of the
end-effector Jacobian met, and whether the solver or simulation failed (caught and counted,
never fatal).
"""

from __future__ import annotations

import functools
import json
import time

import numpy as np
from omegaconf import DictConfig, OmegaConf

from wbc.control import Controller, simulate
from wbc.demonstrations import smooth_path
from wbc.errors import InvalidInputError, SimulationError, SolverError, UnknownNameError
from wbc.promp import ProMP, ProMPController
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import Attractor, DefaultPrior, FrameProMPTask, Posture

WEIGHTINGS = ("identity", "inertia")
TASK2_KINDS = ("posture", "frame")
#: unit of the task-2 error per kind
TASK2_UNITS = {"posture": "rad", "frame": "m"}


def methods(cfg: DictConfig) -> dict[str, tuple[str, str, dict]]:
    """name → (solver, prior weighting, solver options)."""
    out = {}
    for name, (solver, weighting) in cfg.methods.items():
        out[str(name)] = (str(solver), str(weighting), {})
    for lam in cfg.lambdas:
        out[f"damped_{float(lam):g}"] = ("damped", "identity", {"lam": float(lam)})
    if cfg.include_config_solver:
        opts = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
        out[f"config_{cfg.solver.name}"] = (str(cfg.solver.name), "identity", opts)
    return out


def check_config(cfg: DictConfig) -> None:
    for name, (solver, weighting, _) in methods(cfg).items():
        if solver not in available_solvers():
            raise UnknownNameError(f"methods.{name}", solver, available_solvers())
        if weighting not in WEIGHTINGS:
            raise UnknownNameError(f"methods.{name}", weighting, WEIGHTINGS)
    for key in ("dt", "duration", "prior.sigma", "demos.cov_reg"):
        if not float(OmegaConf.select(cfg, key)) > 0:
            raise InvalidInputError(
                key, f"expected a positive number, got {OmegaConf.select(cfg, key)}"
            )
    if not list(cfg.cases):
        raise InvalidInputError("cases", "expected at least one case of case_defs")
    for case in cfg.cases:
        if case not in cfg.case_defs:
            raise UnknownNameError("cases", str(case), list(cfg.case_defs))
        c, p = cfg.case_defs[case], f"case_defs.{case}"
        if not list(c.reaches) or min(c.reaches) <= 0:
            raise InvalidInputError(f"{p}.reaches", "expected positive distances [m]")
        t2 = c.task2
        if t2.kind not in TASK2_KINDS:
            raise UnknownNameError(f"{p}.task2.kind", str(t2.kind), TASK2_KINDS)
        if not float(t2.cov) > 0:
            raise InvalidInputError(f"{p}.task2.cov", f"expected a positive number, got {t2.cov}")
        if t2.kind == "posture" and len(t2.q_ref) != len(t2.joints):
            raise InvalidInputError(f"{p}.task2.q_ref", "expected one angle [rad] per joint")
    if any(float(lam) <= 0 for lam in cfg.lambdas):
        raise InvalidInputError("lambdas", "expected positive λ")
    if int(cfg.demos.n_demos) < 2:
        raise InvalidInputError("demos.n_demos", "a distribution needs at least 2 demonstrations")


def task_promp(cfg: DictConfig, x_home: np.ndarray, reach: float) -> ProMP:
    """The end-effector ProMP: demonstrations out to ``reach`` along the home direction."""
    rng = np.random.default_rng([int(cfg.seed), int(round(1e4 * reach))])
    u = x_home / np.linalg.norm(x_home)
    T = float(cfg.duration)
    t = np.linspace(0.0, T, 201)
    sd = np.asarray(list(cfg.demos.stds), dtype=float)
    demos = []
    for _ in range(int(cfg.demos.n_demos)):
        wp = np.array([x_home, reach * u, x_home]) + sd[:, None] * rng.standard_normal((3, 2))
        x, _, _ = smooth_path([0.0, T / 2, T], wp, t)
        demos.append((t, x))
    return ProMP.fit(demos, n_basis=int(cfg.demos.n_basis), cov_reg=float(cfg.demos.cov_reg))


def task2(case: DictConfig, robot, q0: np.ndarray):
    """The conflicting task of a case, and its reference (to measure its error against)."""
    t2 = case.task2
    if t2.kind == "posture":
        ref = np.asarray(list(t2.q_ref), float)
        task = Posture("task2", list(ref), float(t2.kp), cov=float(t2.cov), joints=list(t2.joints))
        return task, ref
    robot.model.update(q0, np.zeros_like(q0))
    ref = robot.model.frame_position(str(t2.frame))[:2].copy()
    axes = tuple(int(a) for a in t2.get("axes", (0, 1)))
    ref = ref[list(axes)]
    task = Attractor("task2", str(t2.frame), ref, float(t2.kp), cov=float(t2.cov), axes=axes)
    return task, ref


def run_one(cfg, case, robot, pm: ProMP, solver: str, weighting: str, options: dict) -> dict:
    dt = float(cfg.dt)
    q0 = np.asarray(list(case.q_start), float)
    prior = DefaultPrior(kd=float(cfg.prior.kd), sigma=float(cfg.prior.sigma), weighting=weighting)
    t2, ref2 = task2(case, robot, q0)
    task1 = ProMPController(pm, dt, robust=cfg.task1.robust)
    tasks = [FrameProMPTask("ee", "ee", task1, axes=(0, 1)), t2]
    ctrl = Controller(robot.model, prior, tasks, solver, dt=dt, solver_options=options)
    t0 = time.perf_counter()
    rec = {"solver": solver, "weighting": weighting, "options": options, "failure": ""}
    try:
        roll = simulate(robot, ctrl, float(cfg.duration), q0=list(q0), record=("tasks",))
    except (SolverError, SimulationError) as exc:
        rec["failure"] = f"{type(exc).__name__}: {str(exc)[:200]}"
        rec["wall_time_s"] = time.perf_counter() - t0
        return rec
    x = roll.task_positions["ee"]
    mu = pm.mean(roll.times)[:, :2]
    e = np.linalg.norm(x - mu, axis=1)
    e2 = roll.task_positions["task2"] - ref2  # (ticks, task-2 rows): rms over all
    smin = np.empty(roll.n_ticks)
    for k, q in enumerate(roll.q):
        robot.model.update(q, np.zeros_like(q))
        smin[k] = np.linalg.svd(robot.model.frame_jacobian("ee")[:2], compute_uv=False)[-1]
    qdd_norm = np.linalg.norm(roll.qdd, axis=1)
    rec.update(
        {
            "peak_qdd": float(np.abs(roll.qdd).max()),
            "peak_tau": float(np.abs(roll.tau).max()),
            "peak_qdd_per_joint": np.abs(roll.qdd).max(axis=0).tolist(),
            "peak_tau_per_joint": np.abs(roll.tau).max(axis=0).tolist(),
            "tau_rms": float(np.sqrt(np.mean(roll.tau**2))),
            "qdd_rms": float(np.sqrt(np.mean(roll.qdd**2))),
            "ee_error_rms": float(np.sqrt(np.mean(e**2))),
            "ee_error_max": float(e.max()),
            "ee_error_at_peak": float(e[int(round(0.5 * float(cfg.duration) / dt))]),
            "task2_error_rms": float(np.sqrt(np.mean(e2**2))),
            "task2_unit": TASK2_UNITS[str(case.task2.kind)],
            "min_sigma_J": float(smin.min()),
            "radius_max": float(np.linalg.norm(x, axis=1).max()),
            "times": roll.times,
            "qdd_norm": qdd_norm,
            "tau_norm": np.linalg.norm(roll.tau, axis=1),
            "sigma_J": smin,
            "wall_time_s": time.perf_counter() - t0,
        }
    )
    return rec


@functools.lru_cache(maxsize=8)
def _robot(name: str, options: str):
    return get_robot(name, **json.loads(options))


def robot_of(name: str, options: dict):
    """``get_robot(name, **options)``, built once per process (the cells of one worker)."""
    return _robot(str(name), json.dumps(dict(options), sort_keys=True))


def run_cell(cfg: DictConfig) -> dict:
    """One cell: the case ``cfg.case``, the reach ``cfg.reach`` [m], the method ``cfg.method``."""
    check_config(cfg)
    if cfg.case not in cfg.case_defs:
        raise UnknownNameError("case", str(cfg.case), list(cfg.case_defs))
    ms = methods(cfg)
    if cfg.method not in ms:
        raise UnknownNameError("method", str(cfg.method), list(ms))
    case = cfg.case_defs[cfg.case]
    robot = robot_of(case.robot.name, OmegaConf.to_container(case.robot.options))
    if len(case.q_start) != robot.model.nv:
        raise InvalidInputError(
            f"case_defs.{cfg.case}.q_start", f"expected {robot.model.nv} angles [rad]"
        )
    robot.model.update(np.asarray(list(case.q_start), float), np.zeros(robot.model.nv))
    x_home = robot.model.frame_position("ee")[:2].copy()
    pm = task_promp(cfg, x_home, float(cfg.reach))
    solver, weighting, options = ms[cfg.method]
    return run_one(cfg, case, robot, pm, solver, weighting, options)


def pseudo_inverse_norms(robot, lam: float, angles: np.ndarray) -> dict[str, np.ndarray]:
    """Table I at configurations ``q = (π/2, θ, θ)``: the norm of each generalised inverse
    of the end-effector Jacobian, and its smallest singular value."""
    out = {"sigma_min": [], "J+": [], "M-1 weighted": [], "Bayesian": []}
    n = robot.model.nv
    for th in angles:
        q = np.r_[np.pi / 2, np.full(n - 1, th)]
        robot.model.update(q, np.zeros(n))
        J = robot.model.frame_jacobian("ee")[:2]
        Minv = np.linalg.inv(robot.model.mass_matrix())
        out["sigma_min"].append(np.linalg.svd(J, compute_uv=False)[-1])
        out["J+"].append(np.linalg.norm(J.T @ np.linalg.inv(J @ J.T), 2))
        out["M-1 weighted"].append(np.linalg.norm(Minv @ J.T @ np.linalg.inv(J @ Minv @ J.T), 2))
        out["Bayesian"].append(np.linalg.norm(J.T @ np.linalg.inv(lam * np.eye(2) + J @ J.T), 2))
    return {k: np.asarray(v) for k, v in out.items()}
