"""Sec. V-D of the paper (Table II): the iCub initiates a supporting contact on a table with
its left hand while its right hand reaches an object; all nine combinations reproduced by
prioritising two single-arm primitives that were never demonstrated together.

    python -m experiments v_d_fixed                        # every cell below, then the report
    python -m experiments v_d_fixed ablations=[learned] sampled=false trace=false media=false
    python -m experiments v_d_fixed cell contact=red object=cake priorities=equal stochastic=true
    python -m experiments v_d_fixed report           # rebuild from every run in results/v_d_fixed

1. ``prepare``: learn the library once (10 single-arm demonstrations per contact location
   and per object, one joint-space prior; cached in ``<out>/library/<key>``),
2. the cells: each contact × object × reproduction (``rep`` < ``n_reproductions``, none
   demonstrated as a combination), once per variant: each of ``ablations`` (the hand tasks'
   priorities, :data:`wbc.promp.PRIORITY_ABLATIONS`) with the mean command, and the learned
   priorities with sampled commands (``stochastic=true``; ``sampled=false`` leaves it out);
   two ``kind=trace`` cells trace the priorities along one reproduction (blue — marker,
   learned and time-average), and one ``kind=media`` cell per variant films reproduction 0
   of green — ball (``media=false`` leaves them out),
3. the report: ``<out>/table2.md`` (Table II per setup and the ablation), ``paths.png``,
   ``priorities.png``, ``frames.png``, ``videos/<variant>.mp4`` and ``summary.json``, from
   every run in ``<out>``: runs made with other values (``-m seed=0,1``, ``solver=qp``) are
   their own setup, labelled by the values that differ.

:mod:`.run` one reproduction, :mod:`.report` the tables and figures, :mod:`.tasks` the left
hand's contact point, :mod:`.scene` the scene. See ``docs/results.md`` (Sec. V-D).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import II, DictConfig

from experiments._app import Experiment, ExperimentConfig, RobotConfig, Run, SolverConfig
from experiments.v_d_fixed import report as _report
from experiments.v_d_fixed import run as _run
from experiments.v_d_fixed import scene
from wbc.errors import UnknownNameError
from wbc.promp import PRIORITY_ABLATIONS

KINDS = ("reproduction", "trace", "media")
#: The reproduction whose priorities ``priorities.png`` traces, and the two modes traced.
TRACE_CELL = ("blue", "marker")
TRACE_MODES = ("learned", "time_average")
#: The combination filmed (reproduction 0, every variant): where the variants differ most.
MEDIA_CELL = ("green", "ball")


@dataclass
class DefaultPriorConfig:  # used when prior = default
    kd: float = 5.0  # [1/s]
    sigma: float = 10.0  # [rad/s^2]


@dataclass
class DemosConfig:
    n_demos: int = 10  # per task (single arm)
    n_basis: int = 15
    duration: float = 2.0  # [s], +-5 % per demonstration
    target_noise: float = 0.01  # [m] std of a demonstration's end point around the task's
    via_noise: float = 0.02  # [m] std of the mid-way via-point
    start_noise: float = II("init_noise")  # [rad] std per joint of a demonstration's start
    # around q_home
    approach_height: float = 0.06  # [m] left hand: via-point this high above the contact
    approach_at: float = 0.65  # ... at this fraction of the duration, then straight down
    seed: int = 0


@dataclass
class VDConfig(ExperimentConfig):
    """Table II (Sec. V-D): the left hand makes a supporting contact on the table at one of
    three locations, the right hand reaches one of three objects; nine combinations, none
    demonstrated as a combination (10 single-arm demonstrations per task)."""

    defaults: list[Any] = field(
        default_factory=lambda: ["_self_", {"robot": "icub"}, {"solver": "bayesian"}]
    )
    robot: RobotConfig = field(default_factory=RobotConfig)  # the iCub upper body, hip fixed
    solver: SolverConfig = field(default_factory=SolverConfig)
    kind: str = "reproduction"  # cell key: reproduction | trace (the priorities along rep)
    # | media (rep filmed: frames and an MP4)
    contact: str = "blue"  # cell key: blue | green | red   (left hand, on the table)
    object: str = "marker"  # cell key: marker | ball | cake  (right hand)
    rep: int = 0  # cell key: which reproduction (its start and its sampled commands)
    priorities: str = "learned"  # cell key: the hand tasks' priorities (PRIORITY_ABLATIONS):
    # learned (time-varying, from the demonstrated spread) | time_average | equal |
    # literal (Sigma_u/dt); the prior's are never ablated
    stochastic: bool = False  # cell key: true: every controller samples its command (rng
    # seeded per reproduction); false: the mean command
    prior: str = "joint"  # joint: joint-space ProMP of all demonstrations (JointPrior) |
    # default: N(-kd qd, sigma^2 I) (DefaultPrior)
    default_prior: DefaultPriorConfig = field(default_factory=DefaultPriorConfig)
    prior_scale: float = 10.0  # prior = joint: its priority x c (K_ref x sqrt(c)), 1/c of
    # its weight (chosen on held-out seeds, docs/results.md)
    prior_demos: str = "all"  # prior = joint, learned from: all (the 60 single-arm
    # demonstrations) | own (each arm's joints from its own primitive's 10 demonstrations,
    # the torso from those 20; no cross-covariance between the blocks)
    robust: bool = True  # robust tracking (paper Sec. III-D) of the hand ProMPs
    init_noise: float = 0.02  # [rad] each reproduction starts from q_home + N(0, init_noise^2)
    settle: float = 0.0  # [s] simulated after the primitives end (the ProMP controllers do
    # not hold the end point beyond the duration: the hand drifts)
    dt: float = 0.005  # control step [s], a multiple of the iCub scene's 1 ms timestep
    demos: DemosConfig = field(default_factory=DemosConfig)
    # how many cells (not in a cell's key):
    n_reproductions: int = 5  # per combination and variant
    ablations: list[str] = field(default_factory=lambda: list(PRIORITY_ABLATIONS))  # the
    # priority variants run with the mean command
    sampled: bool = True  # also the learned priorities with sampled commands
    trace: bool = True  # also the two trace cells (priorities.png)
    media: bool = True  # also one media cell per variant (frames.png, videos/<variant>.mp4)


def _check_lists(cfg: DictConfig) -> None:
    for p in cfg.ablations:
        if p not in PRIORITY_ABLATIONS:
            raise UnknownNameError("ablations", str(p), list(PRIORITY_ABLATIONS))
    if cfg.kind not in KINDS:
        raise UnknownNameError("kind", str(cfg.kind), list(KINDS))
    _run.check_values(cfg)


def variants(cfg: DictConfig) -> list[tuple[str, bool]]:
    """``(priorities, stochastic)`` of every variant run: the deterministic ``ablations``,
    then (``sampled``) the learned priorities sampled."""
    _check_lists(cfg)
    return [(p, False) for p in cfg.ablations] + ([("learned", True)] if cfg.sampled else [])


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    """Every variant × contact × object × reproduction, then the films (one per variant)
    and the trace cells. (The run folder's name reads the overrides from the last: the
    variant first.)"""
    out = []
    for p, stochastic in variants(cfg):
        for c in scene.CONTACTS:
            for o in scene.OBJECTS:
                for i in range(cfg.n_reproductions):
                    out.append(
                        [
                            "kind=reproduction",
                            f"rep={i}",
                            f"object={o}",
                            f"contact={c}",
                            f"stochastic={str(stochastic).lower()}",
                            f"priorities={p}",
                        ]
                    )
    if cfg.media:
        c, o = MEDIA_CELL
        for p, stochastic in variants(cfg):
            out.append(
                [
                    "rep=0",
                    f"object={o}",
                    f"contact={c}",
                    f"stochastic={str(stochastic).lower()}",
                    f"priorities={p}",
                    "kind=media",
                ]
            )
    if cfg.trace:
        c, o = TRACE_CELL
        for mode in TRACE_MODES:
            out.append(
                [
                    "rep=0",
                    f"object={o}",
                    f"contact={c}",
                    "stochastic=false",
                    f"priorities={mode}",
                    "kind=trace",
                ]
            )
    return out


def prepare(cfg: DictConfig) -> None:
    """Learn the library once (cached in ``<out>/library/<key>``) before the cells run."""
    from wbc.robots import get_robot

    _run.check_values(cfg)
    _run.load_library(cfg, get_robot(cfg.robot.name))


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    """One reproduction (``kind=reproduction``: :func:`.run.reproduce`) or the priorities
    along one (``kind=trace``: :func:`.run.trace`)."""
    from wbc.robots import get_robot

    _check_lists(cfg)
    if cfg.kind == "trace":
        return {"kind": "trace", **_run.trace(cfg, cfg.rep)}
    if cfg.kind == "media":
        return {"kind": "media", **_run.media(cfg, folder, cfg.rep)}
    robot = get_robot(cfg.robot.name)
    prims = _run.load_library(cfg, robot)
    return {"kind": "reproduction", **_run.reproduce(cfg, robot, prims, cfg.rep)}


def describe(run: Run) -> str:
    """One progress line: the variant, the combination, the errors and the contact."""
    c, r = run.config, run.record
    name = _report.variant_name(c["priorities"], c["stochastic"])
    where = f"{name:16s} {c['contact']:5s} {c['object']:6s} rep {c['rep']}"
    if r.get("kind") == "trace":
        return f"trace {where}: {len(r['times'])} ticks"
    if r.get("kind") == "media" and not r["failure"]:
        return f"media {where}: {len(r['frame_times'])} frames, {r['n_video_frames']}-frame video"
    if r["failure"]:
        return f"{where}: FAILED {r['failure']}"
    return (
        f"{where}: left {r['left_error_cm']:5.2f} cm, right {r['right_error_cm']:5.2f} cm, "
        f"touched {'yes' if r['hand_table_contact'] else 'no'}"
    )


EXPERIMENT = Experiment(
    name="v_d_fixed",
    schema=VDConfig,
    cells=cells,
    run_cell=run_cell,
    report=_report.report,
    describe=describe,
    version=1,
    not_in_key=("n_reproductions", "ablations", "sampled", "trace", "media"),
    prepare=prepare,
    doc=__doc__,
)
