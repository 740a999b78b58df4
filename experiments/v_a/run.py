"""One Sec. V-A cell: the demonstrations, the two ProMPs, and one case's reproductions.

A cell is one case (``n_reproductions`` MuJoCo runs of the 7-link arm under torque control):

* ``case=reproduction``: joint ProMP as the prior (``JointPrior``) and the end-effector ProMP
  as a task (``FrameProMPTask``, axes x, y), combined by the configured solver; the start
  state drawn from the joint ProMP at t = 0; compared with the task ProMP's marginals
  (the demonstrated distribution) at every tick;
* ``case=condition via=j``: the task ProMP conditioned at ``condition.time`` on via-point j
  (task ProMP mean + ``condition.offsets[j]``); the joint prior's priority × ``prior_scale``
  (``K_ref`` × √c); compared with the conditioned task ProMP, and the distance of the mean
  reproduction to the via-point at that time;
* ``case=original`` and ``case=robust``: from a perturbed start (``robust.perturbation``
  added to the drawn start configuration), with ``ProMPController(robust=False)`` and
  ``robust=True`` for both primitives; compared with the demonstrated distribution;
* ``ablation=<mode>`` (``literal``, ``time_average``; ``wbc.promp.ablate_priorities`` on both
  primitives): the same case with both primitives' priorities ablated.

Priorities: both primitives hand the solver their ``priority`` (default ``spread``, the
demonstrated state spread through ``K_ref``). With ``noise`` each controller samples its own
command, ``N(K_t y + k_t, Σ_u / dt)`` (``ProMPController(rng=...)``), and the solver combines
the samples with the priorities as weights. Reproduction ``i`` of every case starts from the
same drawn state (``[seed, 1, i]``) and draws the same command noise (``[seed, 2, i, k]`` for
primitive ``k``): the cases are compared on common random numbers.

Nothing in the controller solves inverse kinematics: the joint motion for a conditioned
task comes from the prioritisation alone.
"""

from __future__ import annotations

import functools
import json

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.v_a.expert import demonstrations
from wbc.control import Controller, simulate
from wbc.errors import InvalidInputError, ShapeError, SimulationError, SolverError, UnknownNameError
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
#: the cases of one cell (``case``)
CASES = ("reproduction", "condition", "original", "robust")
#: reproductions kept whole in a record (the figure's thin lines)
N_PATHS_KEPT = 10
#: the ablations offered: "equal" would give the joint (rad/s²) and task (m/s²) primitives
#: one number, which has no units
ABLATIONS = tuple(m for m in PRIORITY_ABLATIONS if m != "equal")


def check(cfg: DictConfig) -> None:
    """Domain checks the schema cannot express (typed errors naming the key)."""
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", cfg.solver.name, available_solvers())
    if cfg.n_reproductions < 2:
        raise InvalidInputError("n_reproductions", "a spread needs at least 2 reproductions")
    for key in ("demos.n_steps", "promp.n_basis"):
        if (v := OmegaConf.select(cfg, key)) < 1:
            raise InvalidInputError(key, f"expected a positive integer, got {v}")
    if cfg.demos.n_demos < 2:
        raise InvalidInputError("demos.n_demos", "a distribution needs at least 2 demonstrations")
    for key in ("dt", "demos.duration", "condition.std"):
        if not (v := OmegaConf.select(cfg, key)) > 0:
            raise InvalidInputError(key, f"expected a positive number, got {v}")
    T = cfg.demos.duration
    if not 0 < cfg.condition.time < T:
        raise InvalidInputError("condition.time", f"expected a time in (0, {T}) s")
    vt = list(cfg.demos.via_times)
    if np.shape(cfg.demos.via_means) != (len(vt), 2) or len(cfg.demos.via_stds) != len(vt):
        raise ShapeError("demos.via_means", "expected one (x, y) and one std per via-time")
    offsets = np.asarray(OmegaConf.to_container(cfg.condition.offsets), dtype=float)
    if offsets.ndim != 2 or offsets.shape[1] != 2 or len(offsets) < 1:
        raise ShapeError("condition.offsets", f"expected (k, 2) offsets [m], got {offsets.shape}")
    if cfg.priority not in PRIORITIES:
        raise UnknownNameError("priority", cfg.priority, PRIORITIES)
    if cfg.case not in CASES:
        raise UnknownNameError("case", cfg.case, CASES)
    if not 0 <= cfg.via < len(offsets):
        raise InvalidInputError("via", f"expected an index of condition.offsets, got {cfg.via}")
    scales = [("prior_scale", cfg.prior_scale)] + [
        (f"prior_scales[{i}]", c) for i, c in enumerate(cfg.prior_scales)
    ]
    for key, c in scales:
        if not c > 0:
            raise InvalidInputError(key, f"expected a positive factor, got {c}")
        if cfg.priority != "spread" and c != 1.0:
            raise InvalidInputError(
                key,
                "the joint prior's priority is scaled through K_ref (priority_gains), which only "
                f"priority 'spread' uses; with {cfg.priority!r} use 1.0",
            )
    if cfg.ablation not in ABLATIONS:
        raise UnknownNameError("ablation", cfg.ablation, ABLATIONS)
    for i, mode in enumerate(cfg.ablations):
        if mode not in ABLATIONS or mode == "learned":
            raise UnknownNameError(
                f"ablations[{i}]", mode, [m for m in ABLATIONS if m != "learned"]
            )
    if len(cfg.robust.perturbation) != cfg.robot.options.n_links:
        raise ShapeError("robust.perturbation", "expected one offset [rad] per joint")


def learn(cfg: DictConfig) -> tuple[list[dict], ProMP, ProMP]:
    """The demonstrations and the joint and task (end-effector x, y) ProMPs (the same for
    every cell of one config: made once per process, :func:`_learned`)."""
    key = {k: OmegaConf.to_container(cfg[k]) for k in ("demos", "promp", "robot")}
    return _learned(json.dumps({**key, "seed": cfg.seed}, sort_keys=True))


@functools.lru_cache(maxsize=4)
def _learned(key: str) -> tuple[list[dict], ProMP, ProMP]:
    cfg = OmegaConf.create(json.loads(key))
    robot = get_robot(cfg.robot.name, **cfg.robot.options)
    d = cfg.demos
    demos = demonstrations(
        robot.model,
        robot.q_home,
        list(d.via_times),
        np.asarray(OmegaConf.to_container(d.via_means), dtype=float),
        list(d.via_stds),
        n_demos=d.n_demos,
        q_start_std=d.q_start_std,
        duration=d.duration,
        n_steps=d.n_steps,
        seed=cfg.seed,
    )
    kw = {"n_basis": cfg.promp.n_basis, "cov_reg": cfg.promp.cov_reg}
    kw["cov_reg_target"] = cfg.promp.cov_reg_target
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


def run_cell(cfg: DictConfig) -> dict:
    """One case's reproductions: its metrics, per-time curves (mean, sd, errors, task
    share), the first :data:`N_PATHS_KEPT` paths, and what the figures draw them against
    (the demonstrations, the demonstrated and the conditioned distributions)."""
    check(cfg)
    robot = get_robot(cfg.robot.name, **OmegaConf.to_container(cfg.robot.options))
    demos, pm_q, pm_x = learn(cfg)
    T, dt = pm_x.duration, cfg.dt
    times = dt * np.arange(int(round(T / dt)))
    tc = cfg.condition.time
    kc = int(round(tc / dt))
    offsets = np.asarray(OmegaConf.to_container(cfg.condition.offsets), dtype=float)
    vias = pm_x.mean(tc)[:2] + offsets
    cov_c = cfg.condition.std**2 * np.eye(2)
    base = get_solver(cfg.solver.name, **(OmegaConf.to_container(cfg.solver.options) or {}))
    nv = robot.model.nv
    case, ablation, priority = cfg.case, cfg.ablation, cfg.priority
    via = cfg.via if case == "condition" else None
    c = cfg.prior_scale
    robust, perturbed = case == "robust", case in ("original", "robust")
    perturb = np.asarray(list(cfg.robust.perturbation), dtype=float)

    # one generator per primitive, reseeded in place before each reproduction (the
    # controllers keep a reference to it): the sampled commands, N(K_t y + k_t, Σ_u / dt)
    rng_q, rng_x = np.random.default_rng(0), np.random.default_rng(0)
    # the joint prior with c times its priority: K_ref × √c (priority_gains), the same mean
    # command and command noise Σ_u / dt, 1/c of its weight against the task
    joint = ProMPController(
        pm_q,
        dt,
        robust=robust,
        priority=priority,
        priority_gains=tuple(np.sqrt(c) * np.asarray(DEFAULT_PRIORITY_GAINS, dtype=float)),
        rng=rng_q if cfg.noise else None,
    )
    joint = ablate_priorities([joint], ablation)[0]

    def controller(task_pm: ProMP) -> Controller:
        task = ProMPController(
            task_pm, dt, robust=robust, priority=priority, rng=rng_x if cfg.noise else None
        )
        return Controller(
            robot.model,
            JointPrior(joint),
            [FrameProMPTask("ee", "ee", ablate_priorities([task], ablation)[0], axes=(0, 1))],
            base,
            dt=dt,
        )

    ref_x = reference(pm_x, times)
    ctrl = None if via is not None else controller(pm_x)
    X, Q, fails, errs, gammas = [], [], [], [], []
    share = None
    peak_tau = 0.0
    for i in range(cfg.n_reproductions):
        rng = np.random.default_rng([cfg.seed, 1, i])  # same starts for every case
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
            ctrl = controller(task_pm)
        for k, g in enumerate((rng_q, rng_x)):  # same command noise for every case
            g.bit_generator.state = np.random.default_rng([cfg.seed, 2, i, k]).bit_generator.state
        try:
            roll = simulate(robot, ctrl, T, q0=q0, qd0=qd0, record=("tasks",))
        except (SolverError, SimulationError) as exc:
            fails.append(f"{type(exc).__name__}: {exc}")
            continue
        x = roll.task_positions["ee"]
        if share is None:  # the first reproduction: the task's share of the weight over time
            k_s = slice(None, None, SHARE_STRIDE)
            share = task_share(ctrl, times[k_s], roll.q[k_s], roll.qd[k_s])
        X.append(x)
        Q.append(roll.q)
        peak_tau = max(peak_tau, float(np.abs(roll.tau).max()))
        if via is not None:
            errs.append(np.linalg.norm(x - reference(task_pm, times)[0], axis=1))
        if perturbed:
            jc = ctrl.prior.controller
            gammas.append(
                [jc.gamma(t, np.r_[q, qd]) for t, q, qd in zip(times, roll.q, roll.qd)][
                    :: max(1, len(times) // 50)
                ]
            )
    # the demonstrated and (for a conditioning) the conditioned distributions, conditioned
    # on the mean start, and the demonstrations: what the figures draw the case against
    y0 = pm_q.mean(0.0)
    robot.model.update(y0[:nv], y0[nv:])
    x0 = robot.model.frame_position("ee")[:2]
    res = {
        "case": case,
        "via_index": via,
        "prior_scale": c,
        "robust": robust,
        "perturbed": perturbed,
        "priority": priority if ablation == "learned" else ablation,
        "ablation": ablation,
        "n_reproductions": cfg.n_reproductions,
        "n_failed": len(fails),
        "failures": fails[:3],
        "peak_torque": peak_tau,
        "times": times,
        "share_times": times[::SHARE_STRIDE],
        "condition_time": tc,
        "reference": {"mean": ref_x[0], "std": ref_x[1]},
        "demo_x": np.asarray([x["x"] for x in demos]),
        "demo_times": demos[0]["times"],
        "demo_via": np.asarray([x["via"] for x in demos]),
        "via_times": list(cfg.demos.via_times),
        "vias": vias,
    }
    if via is not None:
        cm, cs = reference(pm_x.condition([0.0, tc], np.array([x0, vias[via]]), cov=cov_c), times)
        res["conditioned"] = {"mean": cm, "std": cs}
    if X:
        res["task_share"] = share
        X, Q = np.asarray(X), np.asarray(Q)
        res.update(compare(X, *ref_x))
        res["mean"], res["std"] = X.mean(0), X.std(0, ddof=1)
        res["paths"] = X[:N_PATHS_KEPT]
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
                    "via_error_mean": float(e_via.mean()),
                    "via_error_max": float(e_via.max()),
                    "via_std": X[:, kc].std(0, ddof=1),
                    "cond_error_avg": float(E.mean()),
                    "cond_error_max": float(E.max()),
                }
            )
        if gammas:
            res["joint_gamma_median"] = np.median(np.asarray(gammas), axis=0)
    return res
