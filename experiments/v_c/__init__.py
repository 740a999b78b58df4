"""Paper Sec. V-C, Fig. 7: data efficiency of prioritised hand primitives (13-DoF planar
robot).

Each hand reaches one of three end-points at t = 1 s (left hand the -x ones, right hand the
+x ones): nine combinations. Baselines, from each combination's demonstrations only: the
paper's, one task-space ProMP per hand and combination with the same joint prior as ours
(``task_per_combination``); and one joint-space ProMP per combination
(``joint_per_combination``). Ours: one task-space ProMP per hand target, from every
demonstration that contains it (3x the data), combined by the solver with a joint-space
ProMP prior (learned from all demonstrations). One cell is one trial (``part=trial
trial=k``: every ``n_demos``, combination and row) or the priority trace (``part=trace``).

    python -m experiments v_c                            # the whole figure (results/v_c)
    python -m experiments v_c stochastic=true out=results/v_c_sampled
    python -m experiments v_c n_demos=[5] n_trials=2 dt=0.01
    python -m experiments v_c cell part=trial trial=3

Report (from every run in ``out``; runs of another solver, seed, ``stochastic``, ... as
their own rows): ``v_c.md``, ``summary.json``, ``fig7.png`` (score against the number of
demonstrations, mean ± std over trials) and ``priorities.png`` (the tasks' shares along
one reproduction beside the demonstrated spread).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import MISSING, DictConfig

from experiments._app import Experiment, ExperimentConfig, Run, SolverConfig
from experiments.v_c import report as _report
from experiments.v_c import run as _run


@dataclass
class RobotConfig:
    name: str = MISSING  # wbc.robots.get_robot(name); V-C needs planar_two_arm
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class TargetsConfig:
    """End-points [m]; the paper's (+-4, 1), (+-4, 4), (+-2, 6)."""

    left: list[list[float]] = field(default_factory=lambda: [[-4.0, 1.0], [-4.0, 4.0], [-2.0, 6.0]])
    right: list[list[float]] = field(default_factory=lambda: [[4.0, 1.0], [4.0, 4.0], [2.0, 6.0]])


@dataclass
class ExpertConfig:
    """The demonstrator: IK of smooth hand paths, both hands at once."""

    sample_rate: float = 50.0  # [Hz]
    outward: float = 1.0  # [m] the mid via-point is moved this far away from the body in x
    sigma_mid: float = 0.2  # [m] std of the mid-time via-point of each hand
    sigma_end: float = 0.1  # [m] std of a demonstration's end-point around the true one
    posture_gain: float = 0.2  # IK null-space pull to q_home per iteration (keeps one branch)


@dataclass
class ProMPConfig:
    n_basis: int = 8  # per dimension, task and joint primitives alike
    cov_reg: float = 1.0e-2
    robust: bool = False  # robust tracking (paper Sec. III-D) of the hand primitives


@dataclass
class TraceConfig:
    """The priority figure: one ``prioritised`` reproduction."""

    trial: int = 0
    n_demos: int = 20
    # (left target, right target) indices: (-2, 6) with (2, 6)
    combination: list[int] = field(default_factory=lambda: [2, 2])


@dataclass
class VCConfig(ExperimentConfig):
    defaults: list[Any] = field(
        default_factory=lambda: ["_self_", {"robot": "planar_two_arm"}, {"solver": "bayesian"}]
    )
    robot: RobotConfig = field(default_factory=RobotConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)  # the solver group fills it
    # seed: trial k draws its demonstrations from [seed, k]
    duration: float = 1.0  # [s] the end-points are reached at t = 1 s
    dt: float = 0.005  # control step [s] (planar scene: 1 ms MuJoCo timestep)
    # demonstrations per task combination (nested subsets of one trial's pool)
    n_demos: list[int] = field(default_factory=lambda: [5, 10, 15, 20])
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    promp: ProMPConfig = field(default_factory=ProMPConfig)
    # The hand tasks' priorities of the `prioritised` rows, one row each (wbc.promp
    # PRIORITY_ABLATIONS): learned (time-varying, from the demonstrated spread; the default),
    # time_average (each task's priority fixed at its time-average), equal, literal (Sigma_u/dt).
    priorities: list[str] = field(
        default_factory=lambda: ["learned", "time_average", "equal", "literal"]
    )
    # the shared joint prior's priority x c (K_ref x sqrt(c)): 1/c of its weight against the
    # hand tasks, same mean command
    prior_scale: float = 1.0
    stochastic: bool = False  # true: every controller samples its command (rng seeded per run)
    trace: TraceConfig = field(default_factory=TraceConfig)
    # -- the cell --
    part: str = "trial"  # trial (one trial: every n, combination, row) | trace
    trial: int = 0  # part=trial: which trial
    # -- how many cells (not in a cell's key) --
    n_trials: int = 10  # different random demonstration sets


CELL_KEYS = ("part", "trial")
NOT_IN_KEY = ("n_trials",)


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    """The priority trace and the trials ``0 … n_trials − 1``."""
    _run.check(cfg)
    return [["part=trace", "trial=0"]] + [["part=trial", f"trial={k}"] for k in range(cfg.n_trials)]


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    """``part=trial``: ``{"part", "trial", "records"}`` (one record per n, row and
    combination, :func:`experiments.v_c.run.trial`); ``part=trace``: the trace
    (:func:`experiments.v_c.run.trace`) with ``part``."""
    _run.check(cfg)
    if cfg.part == "trace":
        c = cfg.trace
        return {"part": "trace", **_run.trace(cfg, c.trial, c.n_demos, list(c.combination))}
    return {"part": "trial", "trial": cfg.trial, "records": _run.trial(cfg, cfg.trial)}


def make_report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    return _report.report(runs, Path(out), cell_keys=CELL_KEYS, not_in_key=NOT_IN_KEY)


def describe(run: Run) -> str:
    return _report.describe(run.record)


EXPERIMENT = Experiment(
    name="v_c",
    schema=VCConfig,
    cells=cells,
    run_cell=run_cell,
    report=make_report,
    describe=describe,
    version=1,
    not_in_key=NOT_IN_KEY,
    doc=__doc__,
)
