"""Paper Sec. V-B, the iCub part (Fig. 4): two hand targets at different times, hip fixed.

The base is fixed at the hip; a target for each hand is reached with high accuracy at a
different time. Each hand's importance over time is learned: its palm ProMP is
demonstrated precisely (sd 3 mm) at its own time and loosely (sd 4 cm) elsewhere, around
targets far in front that the two arms cannot reach together (:mod:`experiments.icub_v_b.run`).

    python -m experiments icub_v_b                   # every cell, then the report
    python -m experiments icub_v_b solvers=[bayesian,hqp] trials=2 frames=false
    python -m experiments icub_v_b cell solver=qp limits.kind=damper      # one cell
    python -m experiments icub_v_b report            # rebuild the report from results/icub_v_b

Cells: every solver (``solvers``; default every registered one with a config in
``conf/solver/``): in every task order where it is a strict hierarchy (``ordered``), with
each of the limit kinds ``limited`` where it can enforce limits (``qp``, ``hqp``), with its
``solver_options`` (``hqp``: ``tol=1e-5``); the ``extra`` cells (``hqp`` with the one-step
``RobotLimits``, kept to show why it fails); the priority ablations and ``trials`` sampled
runs with the base config's solver. Report (``<out>/``): ``icub_v_b.md`` (a row per run, the
sampled trials as mean ± sd, runs that differ in other values as rows of their own),
``summary.json``, ``distance.png`` (each hand's distance to its target over time, every
row), ``shares.png`` (each hand's weight share per row of the base solver, each hand's
demonstrated spread) and ``frames.png`` (MuJoCo frames of every row side by side at the
two target times, the targets marked).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING, DictConfig

from experiments import _vb
from experiments.icub_v_b import run
from experiments.icub_v_b.figures import plot_all
from wbc.promp import PRIORITY_ABLATIONS
from wbc.solvers import available_solvers

#: Record entries that are time series: in summary.json only every 10th sample of some.
SERIES = ("q", "times", "distance", "shares", "share_times", "hand_sd", "hand_paths")


@dataclass
class LimitsConfig:
    """Joint-range and torque limits in the solver (qp and hqp only)."""

    kind: str = "none"  # none | damper (run.DamperLimits) | one_step (wbc.control.RobotLimits)
    kp: float = 100.0  # [1/s^2] damper stiffness (kd = 2 sqrt(kp)): approach a limit at 10 rad/s
    margin_deg: float = 2.0  # [deg] kept from each end of every joint's range (damper)
    torque: bool = True  # also |M qdd + h| <= tau_max


@dataclass
class DemosConfig:
    """The IK expert's demonstrations, one hand at a time."""

    n_demos: int = 10
    n_basis: int = 15
    cov_reg: float = 1.0e-2  # ProMP.fit ridge
    start_sd: float = 0.03  # [m] sd of the start knot (the palm at q_home)
    max_redraws: int = 100  # sampled paths the expert may refuse per hand before giving up


@dataclass
class HandConfig:
    """One hand: knots, rows [time [s], x, y, z [m] world, sd [m]] after the start (the palm
    at q_home, sd demos.start_sd); a tight knot on the target at the hand's own time, loose
    ones around a hover point elsewhere."""

    frame: str = MISSING  # the palm frame
    target: list[float] = MISSING  # [m] world
    time: float = MISSING  # [s] when it must be reached
    knots: list[list[float]] = MISSING


@dataclass
class HandsConfig:
    left: HandConfig = field(
        default_factory=lambda: HandConfig(
            frame="l_gripper",
            target=[0.47, 0.15, 0.70],  # far in front, left (alone: reachable)
            time=1.0,
            knots=[
                [1.0, 0.47, 0.15, 0.70, 0.003],
                [2.0, 0.45, 0.05, 0.90, 0.04],
                [3.0, 0.45, 0.05, 0.90, 0.04],
            ],
        )
    )
    right: HandConfig = field(
        default_factory=lambda: HandConfig(
            frame="r_gripper",
            target=[0.47, -0.15, 0.70],  # far in front, right
            time=2.0,
            knots=[
                [1.0, 0.45, -0.05, 0.90, 0.04],
                [2.0, 0.47, -0.15, 0.70, 0.003],
                [3.0, 0.45, -0.05, 0.90, 0.04],
            ],
        )
    )


@dataclass
class PostureConfig:
    """wbc.tasks.Posture towards q_home, all 17 joints (lowest priority)."""

    kp: float = 25.0  # [1/s^2]
    cov: float = 1.0e4  # [rad^2/s^4]: weak, it only resolves the redundancy


@dataclass
class ICubVBConfig(_vb.VBConfig):
    """Sec. V-B on the iCub upper body (17 DoF, base fixed at the hip); ``seed`` draws the
    demonstrations."""

    defaults: list[Any] = field(
        default_factory=lambda: ["_self_", {"robot": "icub"}, {"solver": "bayesian"}]
    )
    robust: bool = True  # robust tracking of the hand ProMPs (paper Sec. III-D)
    order: list[str] = field(default_factory=lambda: ["left", "right"])  # task order: the
    #                                                  hierarchy of nullspace and hqp
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    demos: DemosConfig = field(default_factory=DemosConfig)
    hands: HandsConfig = field(default_factory=HandsConfig)
    posture: PostureConfig = field(default_factory=PostureConfig)
    prior: _vb.PriorConfig = field(default_factory=lambda: _vb.PriorConfig(kd=5.0, sigma=30.0))
    # -- which cells (not in a cell's key) --
    # the strict hierarchies (the task order changes their answer): a cell per task order
    ordered: list[str] = field(default_factory=lambda: ["nullspace", "hqp"])
    # the limit kinds of the cells of a solver that can enforce limits (supports_limits)
    limited: list[str] = field(default_factory=lambda: ["damper"])
    # further cells: hqp with the one-step RobotLimits, kept to show why it fails
    extra: list[list[str]] = field(default_factory=lambda: [["solver=hqp", "limits.kind=one_step"]])
    # hqp's band width 1e-5: at daqp's default 1e-9 a level below an active limit is not
    # found (docs/results.md)
    solver_options: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {"hqp": {"tol": 1.0e-5}}
    )


def variants(cfg: DictConfig, solver: str) -> list[list[str]]:
    """A solver's cells: every task order of a strict hierarchy (``ordered``), each of the
    ``limited`` kinds where the solver can enforce limits."""
    orders = [list(cfg.order)]
    if solver in cfg.ordered:
        orders += [o for o in (list(run.HANDS), list(reversed(run.HANDS))) if o != orders[0]]
    from wbc.solvers import get_solver

    kinds = list(cfg.limited) if get_solver(solver).supports_limits else [None]
    out = []
    for o in orders:
        for k in kinds:
            cell = [f"order=[{','.join(o)}]"] if solver in cfg.ordered else []
            out.append(cell + ([f"limits.kind={k}"] if k else []))
    return out


class Table(_vb.Table):
    """The report: its columns, row labels and order, figures."""

    drop = SERIES
    every10 = ("distance",)

    def label(self, config: dict) -> str:
        """``solver(options) (left > right), <kind> limits, priorities``."""
        text = _vb.solver_label(config)
        if config["solver"]["name"] in config.get("ordered", ()):
            text += " (" + " > ".join(config["order"]) + ")"
        if config["limits"]["kind"] != "none":
            text += f", {config['limits']['kind']} limits"
        return f"{text}, {config['priorities']}"

    shown = ("solver", "priorities", "stochastic", "order", "limits.kind")

    def order(self, config: dict) -> tuple:
        names = available_solvers()
        s = config["solver"]["name"]
        return (
            names.index(s) if s in names else len(names),
            s,
            ("none", *run.LIMIT_KINDS).index(config["limits"]["kind"]),
            config["order"] != ["left", "right"],
            PRIORITY_ABLATIONS.index(config["priorities"]),
        )

    def metrics(self, r: dict) -> str:
        e, o, due = r["error_at_time"], r["other_at_time"], r["target_times"]
        return (
            f"left hand at t = {due['left']:g} s: {100 * e['left']:.2f} cm (right "
            f"{100 * o['left']:.1f} cm away); right hand at t = {due['right']:g} s: "
            f"{100 * e['right']:.2f} cm (left {100 * o['right']:.1f} cm away); peak |tau|/limit "
            f"{r['peak_torque_ratio']:.2f}"
        )

    header = (
        "left hand at t₁: error [cm]",
        "right hand at t₁ [cm]",
        "right hand at t₂: error [cm]",
        "left hand at t₂ [cm]",
        "peak \\|τ\\|/τ_max (joint), saturated ticks",
        "torso Δq max [°]",
        "past a limit [°]",
        "solve [µs]",
    )

    def one(self, r: dict) -> list[str]:
        e, o = r["error_at_time"], r["other_at_time"]
        return [
            f"{100 * e['left']:.2f}",
            f"{100 * o['left']:.1f}",
            f"{100 * e['right']:.2f}",
            f"{100 * o['right']:.1f}",
            f"{r['peak_torque_ratio']:.2f} ({r['peak_torque_joint']}), "
            f"{r['limits']['saturated_ticks']}",
            f"{max(r['torso_max_dq_deg'].values()):.1f}",
            f"{r['past_limit_deg']:.2f}",
            f"{r['mean_solve_time_us']:.0f}",
        ]

    def many(self, rs: list[dict]) -> list[str]:
        def ms(key, hand, nd=2):
            return _vb.mean_sd((r[key][hand] for r in rs), 100, nd)

        return [
            ms("error_at_time", "left"),
            ms("other_at_time", "left", 1),
            ms("error_at_time", "right"),
            ms("other_at_time", "right", 1),
            f"{_vb.mean_sd(r['peak_torque_ratio'] for r in rs)}, "
            f"{sum(r['limits']['saturated_ticks'] for r in rs)}",
            _vb.mean_sd((max(r["torso_max_dq_deg"].values()) for r in rs), 1, 1),
            _vb.mean_sd(r["past_limit_deg"] for r in rs),
            f"{sum(r['mean_solve_time_us'] for r in rs) / len(rs):.0f}",
        ]

    def title(self, cfg: DictConfig) -> str:
        return (
            "# Sec. V-B on the iCub: two hand targets at different times, hip fixed\n\n"
            f"t₁ = {cfg.hands.left.time} s (left), t₂ = {cfg.hands.right.time} s (right); "
            "distances are of the palm frames to their targets.\n\n"
        )

    figures = staticmethod(plot_all)  # (cfg, det, base, out): every figure


EXPERIMENT = _vb.experiment(
    "icub_v_b",
    ICubVBConfig,
    run.check,
    run.run,
    Table(),
    variants=variants,
    extra=lambda cfg: cfg.extra,
    not_in_key=("ordered", "limited", "extra"),
    doc=__doc__,
)
