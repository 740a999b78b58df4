"""Sec. V-C trials: demonstrations, the two ways of learning from them, MuJoCo reproductions.

The expert: for the combination (left target i, right target j), each hand follows a smooth
path (clamped cubic spline, at rest at both ends) from its position at ``q_home`` through a
mid-time via-point (σ = 0.2 m around the midpoint moved 1 m outwards, away from
the body, which keeps the IK on one branch) to the true end-point plus noise
(σ = 0.1 m); both hands are solved at once by damped least-squares IK with the home posture
in the null space (:mod:`experiments.v_b.ik`). A trial draws 20 demonstrations per
combination and uses the first ``n`` of them for each ``n`` of the sweep (nested sets).

Three ways of learning from them (the rows of Fig. 7):

- ``joint_per_combination``: one joint-space ProMP per combination from its ``n``
  demonstrations; reproduced by its own controller (``JointPrior``, no tasks).
- ``task_per_combination`` (the paper's baseline): per combination, one 2-D task ProMP per
  hand from that combination's ``n`` demonstrations only, combined by the configured solver
  with the same joint-space prior as ``prioritised``.
- ``prioritised`` (ours): one 2-D task ProMP per hand target, from the ``3 n``
  demonstrations that contain it; per combination, the two hand primitives
  (``FrameProMPTask``) are combined by the configured solver with a joint-space prior (one
  joint ProMP learned from all ``9 n`` demonstrations).

``prioritised`` is run once per entry of ``priorities`` (:data:`wbc.promp.PRIORITY_ABLATIONS`:
the hand tasks' controllers ablated by :func:`wbc.promp.ablate_priorities`, the prior kept);
the two baselines use the learned priorities. ``stochastic: true`` builds every controller
with one generator seeded per (seed, trial, n): the commands are then sampled from their
Gaussians instead of taken at their means.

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
from wbc.promp import (
    DEFAULT_PRIORITY_GAINS,
    PRIORITY_ABLATIONS,
    ProMP,
    ProMPController,
    ablate_priorities,
)
from wbc.robots import get_robot
from wbc.solvers import available_solvers, weight_shares
from wbc.tasks import FrameProMPTask, JointPrior

ROBOT = "planar_two_arm"
HANDS = ("left_hand", "right_hand")
METHODS = ("joint_per_combination", "task_per_combination", "prioritised")
MAX_DEMOS = 20


def rows(cfg: DictConfig) -> list[tuple[str, str]]:
    """The (method, priorities) of every row: the two baselines with the learned priorities,
    ``prioritised`` once per entry of ``cfg.priorities``."""
    out = [("joint_per_combination", "learned"), ("task_per_combination", "learned")]
    return out + [("prioritised", p) for p in cfg.priorities]


def row_name(method: str, priorities: str) -> str:
    """``prioritised`` with the learned priorities, ``prioritised/<mode>`` for an ablation."""
    return method if priorities == "learned" else f"{method}/{priorities}"


#: what one cell runs (``part``)
PARTS = ("trial", "trace")


def check(cfg: DictConfig) -> None:
    """Domain checks the schema cannot express (typed errors naming the key)."""
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", cfg.solver.name, available_solvers())
    if cfg.robot.name != ROBOT:
        raise UnknownNameError("robot.name", cfg.robot.name, [ROBOT])
    for key in ("duration", "dt", "expert.sample_rate"):
        if not (value := OmegaConf.select(cfg, key)) > 0:
            raise InvalidInputError(key, f"expected a positive number, got {value}")
    if cfg.n_trials < 1:
        raise InvalidInputError("n_trials", f"expected a positive integer, got {cfg.n_trials}")
    if cfg.part not in PARTS:
        raise UnknownNameError("part", cfg.part, PARTS)
    if cfg.trial < 0:
        raise InvalidInputError("trial", f"expected a trial index >= 0, got {cfg.trial}")
    ns = list(cfg.n_demos)
    if not ns or any(n < 2 or n > MAX_DEMOS for n in ns):
        raise InvalidInputError("n_demos", f"expected counts in [2, {MAX_DEMOS}], got {ns}")
    if not 2 <= cfg.trace.n_demos <= MAX_DEMOS:
        raise InvalidInputError(
            "trace.n_demos", f"expected a count in [2, {MAX_DEMOS}], got {cfg.trace.n_demos}"
        )
    pr = list(cfg.priorities)
    if not pr or any(p not in PRIORITY_ABLATIONS for p in pr) or len(set(pr)) != len(pr):
        raise InvalidInputError(
            "priorities", f"expected distinct entries of {list(PRIORITY_ABLATIONS)}, got {pr}"
        )
    if not cfg.prior_scale > 0:
        raise InvalidInputError("prior_scale", f"expected a positive factor, got {cfg.prior_scale}")
    for side in ("left", "right"):
        t = np.asarray(OmegaConf.to_container(cfg.targets[side]), dtype=float)
        if t.ndim != 2 or t.shape[1] != 2 or t.shape[0] < 1:
            raise ShapeError(f"targets.{side}", f"expected (k, 2) end-points, got {t.shape}")
    if tuple(cfg.trace.combination) not in combinations(cfg):
        raise InvalidInputError(
            "trace.combination",
            f"expected (left, right) target indices of {combinations(cfg)}, "
            f"got {list(cfg.trace.combination)}",
        )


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
    T = cfg.duration
    t = np.linspace(0.0, T, int(round(T * e.sample_rate)) + 1)
    start = dict(zip(HANDS, frame_positions(robot.model, robot.q_home, HANDS)))
    out = {}
    for combo in combinations(cfg):
        demos = []
        for _ in range(n):
            paths = {}
            for hand, k in zip(HANDS, combo):
                end = tg[hand][k] + e.sigma_end * rng.standard_normal(2)
                away = np.array([e.outward * np.sign(start[hand][0]), 0.0])
                mid = 0.5 * (start[hand] + tg[hand][k]) + away
                mid = mid + e.sigma_mid * rng.standard_normal(2)
                paths[hand], _, _ = smooth_path([0.0, T / 2, T], [start[hand], mid, end], t)
            q = ik_path(
                robot.model,
                paths,
                robot.q_home,
                posture=robot.q_home,
                posture_gain=e.posture_gain,
            )
            demos.append({"times": t, "q": q, **paths})
        out[combo] = demos
    return out


def _controller(robot, cfg, prior, tasks) -> Controller:
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    return Controller(robot.model, prior, tasks, cfg.solver.name, dt=cfg.dt, solver_options=options)


def _simulate_final(robot, cfg, prior, tasks) -> tuple[np.ndarray, int]:
    """Hands (2, 2) [m] at the end of a MuJoCo run from q_home at rest, and the number of
    ticks where MuJoCo clipped a torque."""
    roll = simulate(robot, _controller(robot, cfg, prior, tasks), cfg.duration, record=())
    return frame_positions(robot.model, roll.q[-1], HANDS), roll.n_saturated


def fit(demos, n_basis: int, cov_reg: float) -> ProMP:
    return ProMP.fit(demos, n_basis=n_basis, cov_reg=cov_reg)


def learn(cfg: DictConfig, sub: dict[tuple[int, int], list[dict]]) -> dict:
    """The primitives of one demonstration set (``n`` per combination): ``joint`` (the prior,
    from all of them), ``hand`` {(hand, i): from every demonstration with target i},
    ``combo_hand`` {(combo, hand): from that combination's only}, ``combo_joint`` {combo}."""
    nb, cr = cfg.promp.n_basis, cfg.promp.cov_reg
    tg = targets(cfg)
    return {
        "joint": fit([(d["times"], d["q"]) for ds in sub.values() for d in ds], nb, cr),
        "hand": {
            (hand, i): fit(
                [(d["times"], d[hand]) for c, ds in sub.items() if c[h] == i for d in ds], nb, cr
            )
            for h, hand in enumerate(HANDS)
            for i in range(len(tg[hand]))
        },
        "combo_hand": {
            (c, hand): fit([(d["times"], d[hand]) for d in ds], nb, cr)
            for c, ds in sub.items()
            for hand in HANDS
        },
        "combo_joint": {
            c: fit([(d["times"], d["q"]) for d in ds], nb, cr) for c, ds in sub.items()
        },
    }


def controllers(cfg: DictConfig, prims: dict, rng=None) -> dict:
    """:func:`learn`'s primitives as :class:`~wbc.promp.ProMPController` s (same keys), all
    sharing ``rng`` (a Generator: commands sampled; None: the mean command). Built once per
    demonstration set and reused by every combination and row (deterministic controllers
    are stateless; sampled ones draw in the fixed order of the runs). The hand controllers
    use robust tracking (Sec. III-D) when ``promp.robust``; the joint ones never. The
    shared joint prior's priority is ``prior_scale`` times the learned one (``K_ref`` × √c:
    the same mean command and command noise, 1/c of its weight)."""
    dt, robust = cfg.dt, cfg.promp.robust

    def task(pm):
        return ProMPController(pm, dt, robust=robust, rng=rng)

    gains = tuple(np.sqrt(cfg.prior_scale) * np.asarray(DEFAULT_PRIORITY_GAINS))
    return {
        "joint": ProMPController(prims["joint"], dt, priority_gains=gains, rng=rng),
        "hand": {k: task(pm) for k, pm in prims["hand"].items()},
        "combo_hand": {k: task(pm) for k, pm in prims["combo_hand"].items()},
        "combo_joint": {
            k: ProMPController(pm, dt, rng=rng) for k, pm in prims["combo_joint"].items()
        },
    }


def build(ctrls: dict, combo, method: str, priorities: str):
    """``(prior, tasks)`` of one reproduction from :func:`controllers`: ``priorities``
    ablates the two hand tasks' controllers (:func:`wbc.promp.ablate_priorities`), never
    the prior's."""
    combo = tuple(combo)
    if method == "joint_per_combination":
        return JointPrior(ctrls["combo_joint"][combo]), []
    if method == "task_per_combination":
        hand = [ctrls["combo_hand"][(combo, h)] for h in HANDS]
    elif method == "prioritised":
        hand = [ctrls["hand"][(h, i)] for h, i in zip(HANDS, combo)]
    else:
        raise UnknownNameError("method", method, list(METHODS))
    hand = ablate_priorities(hand, priorities)
    tasks = [FrameProMPTask(h, h, c, axes=(0, 1)) for h, c in zip(HANDS, hand)]
    return JointPrior(ctrls["joint"]), tasks


def _rng(cfg: DictConfig, *key: int):
    return np.random.default_rng([cfg.seed, *key]) if cfg.stochastic else None


def trial(cfg: DictConfig, k: int) -> list[dict]:
    """Trial ``k``: one record per (n, row, combination) with the final hand errors."""
    robot = get_robot(ROBOT)
    rng = np.random.default_rng([cfg.seed, k])
    n_max = max(cfg.n_demos)
    pool = demonstrations(cfg, robot, rng, n_max)
    tg = targets(cfg)
    records = []
    for n in sorted(cfg.n_demos):
        ctrls = controllers(
            cfg, learn(cfg, {c: d[:n] for c, d in pool.items()}), _rng(cfg, 1, k, n)
        )
        for combo in combinations(cfg):
            truth = np.array([tg[hand][i] for hand, i in zip(HANDS, combo)])  # (2, 2)
            for method, priorities in rows(cfg):
                failure, saturated = "", 0
                try:
                    prior, tasks = build(ctrls, combo, method, priorities)
                    final, saturated = _simulate_final(robot, cfg, prior, tasks)
                    sq = np.sum((final - truth) ** 2, axis=1)  # (2,) [m²]
                except WbcError as exc:  # recorded, counted as failed
                    failure, final, sq = f"{type(exc).__name__}: {exc}", None, None
                records.append(
                    {
                        "trial": k,
                        "n_demos": n,
                        "method": method,
                        "priorities": priorities,
                        "row": row_name(method, priorities),
                        "stochastic": cfg.stochastic,
                        "combination": list(combo),
                        "truth": truth,
                        "final": final,
                        "sq_error": None if sq is None else sq,
                        "score": None if sq is None else -float(np.sum(sq)),
                        "saturated_ticks": int(saturated),
                        "failure": failure,
                    }
                )
    return records


def trace(cfg: DictConfig, k: int, n: int, combo, priorities=("learned", "time_average")) -> dict:
    """The priorities along one ``prioritised`` reproduction (trial ``k``, ``n`` demos,
    ``combo``): per ``priorities`` mode the share of each task and of the prior
    (:func:`wbc.solvers.weight_shares`) at every control tick, and the demonstrated position
    sd (T, 2) [m] of each hand primitive over the same times.

    Returns ``{"times": (T,), "shares": {mode: {task: (T,)}}, "sd": {hand: (T, 2)},
    "final": {mode: (2, 2)}}`` (the final hand positions [m])."""
    robot = get_robot(ROBOT)
    pool = demonstrations(cfg, robot, np.random.default_rng([cfg.seed, k]), n)
    prims = learn(cfg, pool)
    ctrls = controllers(cfg, prims, _rng(cfg, 2, k, n))
    combo = tuple(combo)
    out = {"combination": list(combo), "trial": k, "n_demos": n, "shares": {}, "final": {}}
    out["n_joints"] = int(robot.model.nv)
    for mode in priorities:
        prior, tasks = build(ctrls, combo, "prioritised", mode)
        ctrl = _controller(robot, cfg, prior, tasks)
        roll = simulate(robot, ctrl, cfg.duration, record=())
        shares: dict[str, list[float]] = {}
        for t, q, qd in zip(roll.times, roll.q, roll.qd):
            for name, s in weight_shares(ctrl.problem(float(t), q, qd)).items():
                shares.setdefault(name, []).append(s)
        out["shares"][mode] = {name: np.asarray(v) for name, v in shares.items()}
        out["final"][mode] = frame_positions(robot.model, roll.q[-1], HANDS)
        out["times"] = np.asarray(roll.times)
    out["sd"] = {
        hand: np.sqrt(np.diagonal(prims["hand"][(hand, i)].cov(out["times"]), axis1=1, axis2=2))[
            :, :2
        ]
        for hand, i in zip(HANDS, combo)
    }
    return out
