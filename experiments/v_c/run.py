"""Sec. V-C trials: demonstrations, the two ways of learning from them, MuJoCo reproductions.

The expert: for the combination (left target i, right target j), each hand follows a smooth
path (clamped cubic spline, at rest at both ends) from its position at ``q_home`` through a
mid-time via-point (σ = 0.2 m around the midpoint moved 1 m outwards, away from
the body, which keeps the IK on one branch) to the true end-point plus noise
(σ = 0.1 m); both hands are solved at once by damped least-squares IK with the home posture
in the null space (:mod:`experiments.v_b.ik`). A trial draws 20 demonstrations per
combination and uses the first ``n`` of them for each ``n`` of the sweep (nested sets).

- baseline (``per_combination``): one joint-space ProMP per combination from its ``n``
  demonstrations; reproduced by its stochastic controller (``JointPrior``, no tasks).
- ours (``prioritised``): one 2-D task ProMP per hand target, from the ``3 n``
  demonstrations that contain it; per combination, the two hand primitives
  (``FrameProMPTask``) are combined by the configured solver with a joint-space prior (one
  joint ProMP learned from all ``9 n`` demonstrations).

Both are simulated in MuJoCo from ``q_home`` at rest for 1 s. Score of a trial: the negative
squared deviation of the two hands from their true end-points at t = 1 s, summed over the
hands and averaged over the nine combinations [m²] (the paper's Fig. 7 metric).
"""

from __future__ import annotations

import itertools

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.v_b.ik import frame_positions, ik_path
from wbc.control import Controller, simulate
from wbc.demonstrations import smooth_path
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError, WbcError
from wbc.promp import ProMP, ProMPController
from wbc.robots import get_robot
from wbc.solvers import available_solvers
from wbc.tasks import FrameProMPTask, JointPrior

ROBOT = "planar_two_arm"
HANDS = ("left_hand", "right_hand")
METHODS = ("per_combination", "prioritised")
MAX_DEMOS = 20


def check_config(cfg: DictConfig) -> None:
    """Typed errors for a malformed configuration, naming the key."""
    if cfg.robot.name != ROBOT:
        raise UnknownNameError("robot.name", str(cfg.robot.name), [ROBOT])
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", str(cfg.solver.name), available_solvers())
    for key in ("duration", "dt", "expert.sample_rate"):
        value = OmegaConf.select(cfg, key)
        if not float(value) > 0:
            raise InvalidInputError(key, f"expected a positive number, got {value}")
    if int(cfg.n_trials) < 1:
        raise InvalidInputError("n_trials", f"expected a positive integer, got {cfg.n_trials}")
    ns = list(cfg.n_demos)
    if not ns or any(int(n) < 2 or int(n) > MAX_DEMOS for n in ns):
        raise InvalidInputError("n_demos", f"expected counts in [2, {MAX_DEMOS}], got {ns}")
    for side in ("left", "right"):
        t = np.asarray(OmegaConf.to_container(cfg.targets[side]), dtype=float)
        if t.ndim != 2 or t.shape[1] != 2 or t.shape[0] < 1:
            raise ShapeError(f"targets.{side}", f"expected (k, 2) end-points, got {t.shape}")


def targets(cfg: DictConfig) -> dict[str, np.ndarray]:
    return {
        "left_hand": np.asarray(OmegaConf.to_container(cfg.targets.left), dtype=float),
        "right_hand": np.asarray(OmegaConf.to_container(cfg.targets.right), dtype=float),
    }


def combinations(cfg: DictConfig) -> list[tuple[int, int]]:
    tg = targets(cfg)
    return list(itertools.product(range(len(tg["left_hand"])), range(len(tg["right_hand"]))))


def demonstrations(cfg: DictConfig, robot, rng, n: int) -> dict[tuple[int, int], list[dict]]:
    """``n`` expert demonstrations per combination: times (T,), q (T, 13), hands (T, 2) each."""
    tg = targets(cfg)
    e = cfg.expert
    T = float(cfg.duration)
    t = np.linspace(0.0, T, int(round(T * float(e.sample_rate))) + 1)
    start = dict(zip(HANDS, frame_positions(robot.model, robot.q_home, HANDS)))
    out = {}
    for combo in combinations(cfg):
        demos = []
        for _ in range(n):
            paths = {}
            for hand, k in zip(HANDS, combo):
                end = tg[hand][k] + float(e.sigma_end) * rng.standard_normal(2)
                away = np.array([float(e.outward) * np.sign(start[hand][0]), 0.0])
                mid = 0.5 * (start[hand] + tg[hand][k]) + away
                mid = mid + float(e.sigma_mid) * rng.standard_normal(2)
                paths[hand], _, _ = smooth_path([0.0, T / 2, T], [start[hand], mid, end], t)
            q = ik_path(
                robot.model,
                paths,
                robot.q_home,
                posture=robot.q_home,
                posture_gain=float(e.posture_gain),
            )
            demos.append({"times": t, "q": q, **paths})
        out[combo] = demos
    return out


def _simulate_final(robot, cfg, prior, tasks) -> np.ndarray:
    """Hands (2, 2) [m] at the end of a MuJoCo run from q_home at rest."""
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    ctrl = Controller(
        robot.model,
        prior,
        tasks,
        str(cfg.solver.name),
        dt=float(cfg.dt),
        solver_options=options,
    )
    roll = simulate(robot, ctrl, float(cfg.duration), record=())
    return frame_positions(robot.model, roll.q[-1], HANDS)


def fit(demos, n_basis: int, cov_reg: float) -> ProMP:
    return ProMP.fit(demos, n_basis=n_basis, cov_reg=cov_reg)


def trial(cfg: DictConfig, k: int) -> list[dict]:
    """Trial ``k``: one record per (n, method, combination) with the final hand errors."""
    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    robot = get_robot(ROBOT)
    rng = np.random.default_rng([int(cfg.seed), k])
    n_max = max(int(n) for n in cfg.n_demos)
    pool = demonstrations(cfg, robot, rng, n_max)
    tg = targets(cfg)
    nb, cr, dt = int(cfg.promp.n_basis), float(cfg.promp.cov_reg), float(cfg.dt)
    records = []
    for n in sorted(int(n) for n in cfg.n_demos):
        sub = {c: d[:n] for c, d in pool.items()}
        all_joint = [(d["times"], d["q"]) for ds in sub.values() for d in ds]
        joint_prior = fit(all_joint, nb, cr)
        hand_prims = {
            (hand, i): fit(
                [(d["times"], d[hand]) for c, ds in sub.items() if c[h] == i for d in ds], nb, cr
            )
            for h, hand in enumerate(HANDS)
            for i in range(len(tg[hand]))
        }
        for combo, ds in sub.items():
            truth = np.array([tg[hand][i] for hand, i in zip(HANDS, combo)])  # (2, 2)
            for method in METHODS:
                failure = ""
                try:
                    if method == "per_combination":
                        pm = fit([(d["times"], d["q"]) for d in ds], nb, cr)
                        final = _simulate_final(robot, cfg, JointPrior(ProMPController(pm, dt)), [])
                    else:
                        tasks = [
                            FrameProMPTask(
                                hand, hand, ProMPController(hand_prims[(hand, i)], dt), axes=(0, 1)
                            )
                            for hand, i in zip(HANDS, combo)
                        ]
                        final = _simulate_final(
                            robot, cfg, JointPrior(ProMPController(joint_prior, dt)), tasks
                        )
                    sq = np.sum((final - truth) ** 2, axis=1)  # (2,) [m²]
                except WbcError as exc:  # recorded, counted as failed
                    failure, final, sq = f"{type(exc).__name__}: {exc}", None, None
                records.append(
                    {
                        "trial": k,
                        "n_demos": n,
                        "method": method,
                        "combination": list(combo),
                        "truth": truth,
                        "final": final,
                        "sq_error": None if sq is None else sq,
                        "score": None if sq is None else -float(np.sum(sq)),
                        "failure": failure,
                    }
                )
    return records
