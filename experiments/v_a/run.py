"""One Sec. V-A run: demonstrations, the two ProMPs, and the reproduction cases.

Cases (each ``n_reproductions`` MuJoCo runs of the 7-link arm under torque control):

* ``reproduction``: joint ProMP as the prior (``JointPrior``) and the end-effector ProMP as
  a task (``FrameProMPTask``, axes x, y), combined by the configured solver; the start
  state drawn from the joint ProMP at t = 0; compared with the task ProMP's marginals
  (the demonstrated distribution) at every tick;
* ``condition_j``: the task ProMP conditioned at ``condition.time`` on via-point j (mean +
  offset j); the joint prior unchanged; compared with the conditioned task ProMP, and the
  distance of the mean reproduction to the via-point at that time;
* ``original`` and ``robust``: from a perturbed start (``robust.perturbation`` added to the
  drawn start configuration), with ``ProMPController(robust=False)`` and ``robust=True``
  for both primitives; compared with the demonstrated distribution;
* for each mode of ``ablations`` (``literal``, ``time_average``; ``wbc.promp.ablate_priorities``
  on both primitives, joint prior × 1): the reproduction and the two conditionings again.

Priorities: both primitives hand the solver their ``priority`` (default ``spread``, the
demonstrated state spread through ``K_ref``); ``condition.prior_scales`` multiplies the joint
prior's by ``c`` (``K_ref`` × √c). With ``noise`` each controller samples its own command,
``N(K_t y + k_t, Σ_u / dt)`` (``ProMPController(rng=...)``, seeded per reproduction), and
the solver combines the samples with the priorities as weights.

Nothing in the controller solves inverse kinematics: the joint motion for a conditioned
task comes from the prioritisation alone.
"""

from __future__ import annotations

import time

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.v_a.expert import demonstrations
from wbc.control import Controller, simulate
from wbc.errors import (
    InvalidInputError,
    ShapeError,
    SimulationError,
    SolverError,
    UnknownNameError,
)
from wbc.promp import (
    DEFAULT_PRIORITY_GAINS,
    PRIORITIES,
    PRIORITY_ABLATIONS,
    ProMP,
    ProMPController,
    ablate_priorities,
)
from wbc.robots import get_robot
from wbc.solvers import available_solvers, get_solver
from wbc.tasks import FrameProMPTask, JointPrior

#: ticks between the evaluations of the task's share of the weight (``task_share``)
SHARE_STRIDE = 10


def check_config(cfg: DictConfig) -> None:
    """Typed errors (``wbc.errors``) for a malformed configuration, naming the key."""
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", str(cfg.solver.name), available_solvers())
    for key in ("n_reproductions", "demos.n_demos", "demos.n_steps", "promp.n_basis"):
        v = OmegaConf.select(cfg, key)
        if int(v) != v or int(v) < 1:
            raise InvalidInputError(key, f"expected a positive integer, got {v}")
    if int(cfg.demos.n_demos) < 2:
        raise InvalidInputError("demos.n_demos", "a distribution needs at least 2 demonstrations")
    for key in ("dt", "demos.duration", "condition.std"):
        if not float(OmegaConf.select(cfg, key)) > 0:
            raise InvalidInputError(
                key, f"expected a positive number, got {OmegaConf.select(cfg, key)}"
            )
    T = float(cfg.demos.duration)
    if not 0 < float(cfg.condition.time) < T:
        raise InvalidInputError("condition.time", f"expected a time in (0, {T}) s")
    vt = list(cfg.demos.via_times)
    if np.shape(cfg.demos.via_means) != (len(vt), 2) or len(cfg.demos.via_stds) != len(vt):
        raise ShapeError("demos.via_means", "expected one (x, y) and one std per via-time")
    if np.shape(cfg.condition.offsets) != (2, 2):
        raise ShapeError("condition.offsets", "expected two (x, y) offsets [m]")
    if not list(cfg.condition.prior_scales) or min(cfg.condition.prior_scales) <= 0:
        raise InvalidInputError("condition.prior_scales", "expected positive scales")
    if str(cfg.priority) not in PRIORITIES:
        raise UnknownNameError("priority", str(cfg.priority), PRIORITIES)
    if str(cfg.priority) != "spread" and any(float(c) != 1.0 for c in cfg.condition.prior_scales):
        raise InvalidInputError(
            "condition.prior_scales",
            "the joint prior's priority is scaled through K_ref (priority_gains), which only "
            f"priority 'spread' uses; with {cfg.priority!r} use prior_scales=[1.0]",
        )
    # "equal" would give the joint (rad/s²) and task (m/s²) primitives one number: no units
    modes = [m for m in PRIORITY_ABLATIONS if m not in ("learned", "equal")]
    for mode in cfg.ablations:
        if str(mode) not in modes:
            raise UnknownNameError("ablations", str(mode), modes)
    if len(cfg.robust.perturbation) != int(cfg.robot.options.n_links):
        raise ShapeError("robust.perturbation", "expected one offset [rad] per joint")


def learn(cfg: DictConfig, robot) -> tuple[list[dict], ProMP, ProMP]:
    """The demonstrations and the joint and task (end-effector x, y) ProMPs."""
    d = cfg.demos
    demos = demonstrations(
        robot.model,
        robot.q_home,
        list(d.via_times),
        np.asarray(OmegaConf.to_container(d.via_means), dtype=float),
        list(d.via_stds),
        n_demos=int(d.n_demos),
        q_start_std=float(d.q_start_std),
        duration=float(d.duration),
        n_steps=int(d.n_steps),
        seed=int(cfg.seed),
    )
    kw = {
        "n_basis": int(cfg.promp.n_basis),
        "cov_reg": float(cfg.promp.cov_reg),
        "cov_reg_target": str(cfg.promp.cov_reg_target),
    }
    pm_q = ProMP.fit([(x["times"], x["q"]) for x in demos], **kw)
    pm_x = ProMP.fit([(x["times"], x["x"]) for x in demos], **kw)
    return demos, pm_q, pm_x


def reference(pm: ProMP, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position mean (L, d) and standard deviation (L, d) of ``pm`` at ``times``."""
    d = pm.n_dims
    mu = pm.mean(times)[:, :d]
    sd = np.sqrt(np.einsum("lii->li", pm.cov(times)[:, :d, :d]))
    return mu, sd


def compare(X: np.ndarray, mu: np.ndarray, sd: np.ndarray) -> dict:
    """Reproductions ``X`` (R, L, d) against a distribution (mean, sd per time)."""
    err = np.linalg.norm(X.mean(0) - mu, axis=-1)  # (L,) [units]
    ratio = X.std(0, ddof=1) / sd  # (L, d)
    return {
        "mean_error": err,
        "std_ratio": ratio,
        "mean_error_avg": float(err.mean()),
        "mean_error_max": float(err.max()),
        "std_ratio_median": float(np.median(ratio)),
        "std_ratio_p10": float(np.percentile(ratio, 10)),
        "std_ratio_p90": float(np.percentile(ratio, 90)),
    }


def task_share(ctrl: Controller, times: np.ndarray, Q: np.ndarray, Qd: np.ndarray) -> np.ndarray:
    """The end-effector task's share of the end-effector acceleration along one reproduction,
    (L,) in [0, 1]: with the prior's marginal ``P = J Σ_q Jᵀ`` and the task's priority
    ``Σ_x`` (both (2, 2)), the combined task-space command weighs the task by
    ``W = (P⁻¹ + Σ_x⁻¹)⁻¹ Σ_x⁻¹``; the share is ``tr(W) / 2`` (1: the task alone sets it, 0.5:
    task and joint prior weigh alike). For ``bayesian`` this is exact (one task: its rows'
    posterior is the product of the two Gaussians); for other solvers it is the Bayesian
    reading of the same covariances."""
    out = np.empty(len(times))
    for k, (t, q, qd) in enumerate(zip(times, Q, Qd)):
        pb = ctrl.problem(float(t), q, qd)
        J = pb.J[:2]
        P = J @ pb.Sq @ J.T
        Sx = pb.S[:2, :2]
        W = np.linalg.solve(np.linalg.inv(P) + np.linalg.inv(Sx), np.linalg.inv(Sx))
        out[k] = 0.5 * float(np.trace(W))
    return out


def run(cfg: DictConfig, *, quiet: bool = False) -> dict:
    """Everything of a run; arrays stay numpy (``report`` writes them)."""
    check_config(cfg)
    t_start = time.perf_counter()
    robot = get_robot(cfg.robot.name, **OmegaConf.to_container(cfg.robot.options))
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    say(f"teacher: {cfg.demos.n_demos} minimum-effort demonstrations ...")
    demos, pm_q, pm_x = learn(cfg, robot)
    T, dt = pm_x.duration, float(cfg.dt)
    n_ticks = int(round(T / dt))
    times = dt * np.arange(n_ticks)
    tc = float(cfg.condition.time)
    kc = int(round(tc / dt))
    vias = pm_x.mean(tc)[:2] + np.asarray(OmegaConf.to_container(cfg.condition.offsets), float)
    cov_c = float(cfg.condition.std) ** 2 * np.eye(2)
    solver_opts = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    base = get_solver(str(cfg.solver.name), **solver_opts)
    perturb = np.asarray(list(cfg.robust.perturbation), dtype=float)
    nv = robot.model.nv

    gains = np.asarray(DEFAULT_PRIORITY_GAINS, dtype=float)
    priority = str(cfg.priority)
    # one generator per primitive, reseeded in place before each reproduction (the
    # controllers keep a reference to it): the sampled commands, N(K_t y + k_t, Σ_u / dt)
    rng_q, rng_x = np.random.default_rng(0), np.random.default_rng(0)
    joint_ctrls: dict[tuple[float, bool, str], ProMPController] = {}

    def joint_controller(c: float, robust: bool, ablation: str) -> ProMPController:
        """The joint ProMP's controller with ``c`` times its priority: ``K_ref`` scaled by
        ``√c`` (``priority_gains``), so the same mean command and the same command noise
        ``Σ_u / dt``, ``1/c`` of its weight against the task; its priority ablated as
        ``ablation`` (:func:`wbc.promp.ablate_priorities`). Built once per case kind."""
        key = (c, robust, ablation)
        if key not in joint_ctrls:
            base_ctrl = ProMPController(
                pm_q,
                dt,
                robust=robust,
                priority=priority,
                priority_gains=tuple(np.sqrt(c) * gains),
                rng=rng_q if cfg.noise else None,
            )
            joint_ctrls[key] = ablate_priorities([base_ctrl], ablation)[0]
        return joint_ctrls[key]

    def controller(task_pm: ProMP, robust: bool, c: float, ablation: str) -> Controller:
        task = ProMPController(
            task_pm, dt, robust=robust, priority=priority, rng=rng_x if cfg.noise else None
        )
        return Controller(
            robot.model,
            JointPrior(joint_controller(c, robust, ablation)),
            [FrameProMPTask("ee", "ee", ablate_priorities([task], ablation)[0], axes=(0, 1))],
            base,
            dt=dt,
        )

    def reseed(seed: list[int]) -> None:
        for k, g in enumerate((rng_q, rng_x)):
            g.bit_generator.state = np.random.default_rng([*seed, k]).bit_generator.state

    # case: (via-point index or None, prior scale, robust, perturbed, priority ablation)
    setups = {"reproduction": (None, 1.0, False, False, "learned")}
    for j in range(len(vias)):
        for c in cfg.condition.prior_scales:
            setups[f"condition_{j}_scale{float(c):g}"] = (j, float(c), False, False, "learned")
    setups["original"] = (None, 1.0, False, True, "learned")
    setups["robust"] = (None, 1.0, True, True, "learned")
    for mode in cfg.ablations:  # both primitives' priorities ablated, joint prior × 1
        setups[f"reproduction_{mode}"] = (None, 1.0, False, False, str(mode))
        for j in range(len(vias)):
            setups[f"condition_{j}_scale1_{mode}"] = (j, 1.0, False, False, str(mode))
    R = int(cfg.n_reproductions)
    ref_x = reference(pm_x, times)
    cases = {}
    for ci, (case, (via, c, robust, perturbed, ablation)) in enumerate(setups.items()):
        t0 = time.perf_counter()
        ctrl = None if via is not None else controller(pm_x, robust, c, ablation)
        X, Q, fails, errs, gammas = [], [], [], [], []
        peak_tau = 0.0
        for i in range(R):
            rng = np.random.default_rng([int(cfg.seed), 1, i])  # same starts for every case
            y0 = pm_q.sample_trajectories(1, 0.0, rng)[0]
            q0, qd0 = y0[:nv], y0[nv:]
            if perturbed:
                q0 = q0 + perturb
            if via is not None:
                # condition on where the end effector is (observed, t = 0) and on the new
                # via-point: a task-space operation, no inverse kinematics
                robot.model.update(q0, qd0)
                x0 = robot.model.frame_position("ee")[:2]
                task_pm = pm_x.condition([0.0, tc], np.array([x0, vias[via]]), cov=cov_c)
                ctrl = controller(task_pm, robust, c, ablation)
            if cfg.noise:
                reseed([int(cfg.seed), 2, ci, i])
            try:
                roll = simulate(robot, ctrl, T, q0=q0, qd0=qd0, record=("tasks",))
            except (SolverError, SimulationError) as exc:
                fails.append(f"{type(exc).__name__}: {exc}")
                continue
            x = roll.task_positions["ee"]
            if not X:  # the first reproduction: the task's share of the weight over time
                k_s = slice(None, None, SHARE_STRIDE)
                share = task_share(ctrl, times[k_s], roll.q[k_s], roll.qd[k_s])
            X.append(x)
            Q.append(roll.q)
            peak_tau = max(peak_tau, float(np.abs(roll.tau).max()))
            if via is not None:
                errs.append(np.linalg.norm(x - reference(task_pm, times)[0], axis=1))
            if robust or perturbed:
                jc = ctrl.prior.controller
                gammas.append(
                    [jc.gamma(t, np.r_[q, qd]) for t, q, qd in zip(times, roll.q, roll.qd)][
                        :: max(1, len(times) // 50)
                    ]
                )
        res = {
            "n_failed": len(fails),
            "failures": fails[:3],
            "peak_torque": peak_tau,
            "prior_scale": c,
            "robust": robust,
            "perturbed": perturbed,
            "priority": priority if ablation == "learned" else ablation,
            "ablation": ablation,
        }
        if X:
            res["task_share"] = share
            X, Q = np.asarray(X), np.asarray(Q)
            res.update(compare(X, *ref_x))
            res["mean"], res["std"] = X.mean(0), X.std(0, ddof=1)
            res["paths"] = X
            if case == "reproduction":
                jq = compare(Q, *reference(pm_q, times))
                res["joint"] = {k: v for k, v in jq.items() if not isinstance(v, np.ndarray)}
            if via is not None:
                v = vias[via]
                e_via = np.linalg.norm(X[:, kc] - v, axis=1)
                E = np.asarray(errs)  # (R, L) distance to the own conditioned mean
                res.update(
                    {
                        "via_point": v,
                        "via_index": via,
                        "via_error_mean": float(e_via.mean()),
                        "via_error_max": float(e_via.max()),
                        "via_std": X[:, kc].std(0, ddof=1),
                        "cond_error_avg": float(E.mean()),
                        "cond_error_max": float(E.max()),
                    }
                )
            if gammas:
                res["joint_gamma_median"] = np.median(np.asarray(gammas), axis=0)
        res["wall_time_s"] = time.perf_counter() - t0
        cases[case] = res
        if len(X) and via is not None:
            say(
                f"[{ci + 1}/{len(setups)}] {case:22s} via error {1e3 * res['via_error_mean']:6.1f}"
                f" mm (max {1e3 * res['via_error_max']:.1f})  error to the conditioned mean "
                f"{1e3 * res['cond_error_avg']:.1f} mm  failed {len(fails)}"
                f"  ({res['wall_time_s']:.1f} s)"
            )
        elif len(X):
            say(
                f"[{ci + 1}/{len(setups)}] {case:22s} error {1e3 * res['mean_error_avg']:6.1f} "
                f"mm (max {1e3 * res['mean_error_max']:.1f})  std ratio "
                f"{res['std_ratio_median']:.2f} [{res['std_ratio_p10']:.2f}, "
                f"{res['std_ratio_p90']:.2f}]  failed {len(fails)}  ({res['wall_time_s']:.1f} s)"
            )
        else:
            say(f"[{ci + 1}/{len(setups)}] {case:22s} every reproduction failed: {fails[:1]}")
    # the conditioned distributions for the figure: conditioned on the mean start
    y0 = pm_q.mean(0.0)
    robot.model.update(y0[:nv], y0[nv:])
    x0 = robot.model.frame_position("ee")[:2]
    conditioned = [
        reference(pm_x.condition([0.0, tc], np.array([x0, v]), cov=cov_c), times) for v in vias
    ]
    return {
        "times": times,
        "demo_x": np.asarray([x["x"] for x in demos]),
        "demo_times": demos[0]["times"],
        "demo_via": np.asarray([x["via"] for x in demos]),
        "reference": {"mean": ref_x[0], "std": ref_x[1]},
        "conditioned": conditioned,
        "vias": vias,
        "cases": cases,
        "share_times": times[::SHARE_STRIDE],
        "wall_time_s": time.perf_counter() - t_start,
    }
