"""Drive a planar arm to, near and past full extension with two conflicting tasks.

Task 1 (priority 1): the end effector follows a ProMP learned from task-space
demonstrations that go radially out to ``reach`` [m] at t = 1 s and back (a 3-link arm of
1 m links is singular at 3 m; its Jacobian loses the radial direction). Task 2: a posture
task that bends joints 2 and 3 (``posture.q_ref``), which conflicts with extension. The
same tasks go to every method; only the combination differs:

* ``nullspace`` (strict hierarchy, undamped pseudo-inverses) with ``Σ_q = I`` (Table I row
  1, the generalised inverse) and ``Σ_q = M⁻¹`` (row 2, weighted by the inverse mass: the
  prior is ``DefaultPrior(weighting="inertia")``);
* ``damped`` (``Σ_q = I``, ``Σ_i = λ I``) for each λ;
* ``bayesian`` (row 3) with the ProMP's own covariance for task 1 and ``posture.cov``.

Per run: peak joint acceleration and torque, the end-effector error to the ProMP mean, the
posture error, the smallest singular value of the end-effector Jacobian met, and whether
the solver or simulation failed (caught and counted, never fatal).
"""

from __future__ import annotations

import time

import numpy as np
from omegaconf import DictConfig, OmegaConf

from wbc.control import Controller, simulate
from wbc.demonstrations import smooth_path
from wbc.errors import InvalidInputError, SimulationError, SolverError, UnknownNameError
from wbc.promp import ProMP, ProMPController
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import DefaultPrior, FrameProMPTask, Posture

WEIGHTINGS = ("identity", "inertia")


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
    for key in ("dt", "duration", "prior.sigma", "posture.cov"):
        if not float(OmegaConf.select(cfg, key)) > 0:
            raise InvalidInputError(
                key, f"expected a positive number, got {OmegaConf.select(cfg, key)}"
            )
    if not list(cfg.reaches) or min(cfg.reaches) <= 0:
        raise InvalidInputError("reaches", "expected positive distances [m]")
    if any(float(lam) <= 0 for lam in cfg.lambdas):
        raise InvalidInputError("lambdas", "expected positive λ")
    if int(cfg.demos.n_demos) < 2:
        raise InvalidInputError("demos.n_demos", "a distribution needs at least 2 demonstrations")
    if len(cfg.posture.q_ref) != 2:
        raise InvalidInputError("posture.q_ref", "expected two angles [rad] (joints 2, 3)")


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
    return ProMP.fit(demos, n_basis=int(cfg.demos.n_basis))


def run_one(cfg, robot, pm: ProMP, solver: str, weighting: str, options: dict) -> dict:
    dt = float(cfg.dt)
    prior = DefaultPrior(kd=float(cfg.prior.kd), sigma=float(cfg.prior.sigma), weighting=weighting)
    tasks = [
        FrameProMPTask("ee", "ee", ProMPController(pm, dt), axes=(0, 1)),
        Posture(
            "posture",
            list(cfg.posture.q_ref),
            float(cfg.posture.kp),
            cov=float(cfg.posture.cov),
            joints=["joint2", "joint3"],
        ),
    ]
    ctrl = Controller(robot.model, prior, tasks, solver, dt=dt, solver_options=options)
    t0 = time.perf_counter()
    rec = {"solver": solver, "weighting": weighting, "options": options, "failure": ""}
    try:
        roll = simulate(robot, ctrl, float(cfg.duration), q0=list(cfg.q_start), record=("tasks",))
    except (SolverError, SimulationError) as exc:
        rec["failure"] = f"{type(exc).__name__}: {str(exc)[:200]}"
        rec["wall_time_s"] = time.perf_counter() - t0
        return rec
    x = roll.task_positions["ee"]
    mu = pm.mean(roll.times)[:, :2]
    e = np.linalg.norm(x - mu, axis=1)
    post = roll.task_positions["posture"] - np.asarray(list(cfg.posture.q_ref))
    smin = np.empty(roll.n_ticks)
    for k, q in enumerate(roll.q):
        robot.model.update(q, np.zeros_like(q))
        smin[k] = np.linalg.svd(robot.model.frame_jacobian("ee")[:2], compute_uv=False)[-1]
    qdd_norm = np.linalg.norm(roll.qdd, axis=1)
    rec.update(
        {
            "peak_qdd": float(np.abs(roll.qdd).max()),
            "peak_tau": float(np.abs(roll.tau).max()),
            "ee_error_rms": float(np.sqrt(np.mean(e**2))),
            "ee_error_max": float(e.max()),
            "ee_error_at_peak": float(e[int(round(0.5 * float(cfg.duration) / dt))]),
            "posture_error_rms": float(np.sqrt(np.mean(post**2))),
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


def run(cfg: DictConfig, *, quiet: bool = False) -> dict:
    check_config(cfg)
    robot = get_robot(cfg.robot.name, **OmegaConf.to_container(cfg.robot.options))
    if len(cfg.q_start) != robot.model.nv:
        raise InvalidInputError("q_start", f"expected {robot.model.nv} angles [rad]")
    robot.model.update(np.asarray(list(cfg.q_start), float), np.zeros(robot.model.nv))
    x_home = robot.model.frame_position("ee")[:2].copy()
    ms = methods(cfg)
    runs = {}
    n, k = len(cfg.reaches) * len(ms), 0
    for reach in cfg.reaches:
        pm = task_promp(cfg, x_home, float(reach))
        for name, (solver, weighting, options) in ms.items():
            k += 1
            rec = run_one(cfg, robot, pm, solver, weighting, options)
            runs[(float(reach), name)] = rec
            if not quiet:
                status = rec["failure"][:90] or (
                    f"peak qdd {rec['peak_qdd']:10.1f} rad/s²  peak tau {rec['peak_tau']:9.1f} "
                    f"N m  ee rms {1e3 * rec['ee_error_rms']:6.1f} mm  "
                    f"min σ(J) {rec['min_sigma_J']:.4f}"
                )
                print(f"[{k:2d}/{n}] reach {float(reach):.2f} m  {name:16s} {status}", flush=True)
    return {"runs": runs, "x_home": x_home, "robot": robot}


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
