"""Table III of the paper (Sec. V-E) on the Franka Panda: adapting library primitives to an
obstacle by prioritisation with a separately demonstrated avoidance primitive.

``python -m experiments table3`` runs the whole comparison (see ``docs/results.md``):

1. ``prepare``: learn the library once (three primitives and the avoidance primitive,
   ``library.n_demos`` demonstrations each) into ``<out>/library``; every cell loads it;
2. stage 1: the λ sweep of ``damped`` (``lambdas``) on the reproductions of ``tune_seed``
   (other objects than the scored ones), on the nominal and on the mismatched plant, and
   every scored cell that does not need λ: before adaptation, ``bayesian`` and ``qp``
   (deterministic, sampled, the priority ablations), ``nullspace``, the rows without robust
   tracking, and the model-mismatch rows;
3. stage 2, once the sweep of a (primitive, plant) is complete: ``damped`` at the λ with the
   smallest mean final error on the tuning reproductions;
4. ``report``: ``table3.md``, ``summary.json``, ``paths.png``, ``priorities.png``,
   ``frames_bottle.png`` and ``videos/bottle_<method>.mp4`` from every run in ``out``.

A cell is one reproduction (``rep``) of one primitive with one method::

    python -m experiments table3 cell primitive=peg solver=qp rep=3
    python -m experiments table3 n_reproductions=2 seed=1       # the whole table, seed 1
    python -m experiments table3 report                         # tables and figures again
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from experiments._app import Experiment, ExperimentConfig, RobotConfig, Run, SolverConfig
from experiments.table3 import report as _report
from experiments.table3 import run as _run
from experiments.table3 import scene
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.solvers import available_solvers


@dataclass
class PriorConfig:
    """The joint-space prior N(-kd qd, sigma^2 I) over qdd (a damping prior, not a joint-space
    ProMP learned from the demonstrations)."""

    kd: float = 5.0  # [1/s]
    # [rad/s^2] the smallest of 10, 30, 100, 300, 1000 whose mean final error (bayesian) on
    # the seed-1 reproductions is within 0.1 mm of the best, for each primitive
    sigma: float = 100.0


@dataclass
class MismatchConfig:
    """The plant is not the controller's model (experiments/table3/mismatch.py)."""

    enabled: bool = False
    mass: float = 0.1  # each link's mass x U(0.9, 1.1)
    inertia: float = 0.1  # each link's inertia x U(0.9, 1.1)
    damping: float = 0.1  # [N m s/rad] joint damping, per joint x U(0.5, 1.5)
    # [N m] joint dry friction, per joint x U(0.5, 1.5) (a residual after friction
    # compensation: the Panda's own is 0.5-1.2 N m)
    frictionloss: float = 0.1
    q_noise: float = 5.0e-4  # [rad] sd of the white noise on the measured q
    qd_noise: float = 5.0e-3  # [rad/s] sd of the white noise on the measured qd


@dataclass
class LibraryConfig:
    """The primitives, learned once by ``prepare`` and reused by every cell (never
    retrained): ``<out>/library/<robot>_seed<seed>_demos<n_demos>_basis<n_basis>/``."""

    n_demos: int = 10  # demonstrations per primitive
    n_basis: int = 15  # basis functions per dimension
    seed: int = 0  # seed of the demonstrations


@dataclass
class Table3Config(ExperimentConfig):
    """Table III (paper Sec. V-E): adapting a library of primitives to an obstacle.
    One cell = one primitive, one method, one reproduction ``rep``."""

    defaults: list[Any] = field(
        default_factory=lambda: ["_self_", {"robot": "panda"}, {"solver": "bayesian"}]
    )
    robot: RobotConfig = field(default_factory=RobotConfig)  # the robot group: panda
    solver: SolverConfig = field(default_factory=SolverConfig)  # the solver group of the cell
    primitive: str = "bottle"  # bottle | peg | button
    adapt: bool = True  # false: the library primitive alone ("before adaptation")
    # promp (ProMP controller) | mean (mean trajectory, fixed gains) | auto: mean for the
    # standard approaches (damped, nullspace)
    tracking: str = "auto"
    mean_kp: float = 400.0  # [1/s^2] gain of mean tracking (kd = 2 sqrt(kp))
    nullspace_order: str = "avoidance_first"  # solver=nullspace: avoidance_first | library_first
    rep: int = 0  # cell key: which reproduction (object position from [seed, rep])
    n_reproductions: int = 10  # cells per row: reps 0 .. n-1, objects in the 25 cm x 25 cm area
    dt: float = 0.002  # control step [s], a multiple of the Panda scene's 2 ms timestep
    prior: PriorConfig = field(default_factory=PriorConfig)
    # priorities of the two ProMP tasks (tracking=promp): learned (the controllers' own, from
    # the demonstrated spread) | time_average | equal | literal (Sigma_u/dt):
    # wbc.promp.PRIORITY_ABLATIONS
    priority: str = "learned"
    robust: bool = True  # the ProMP controllers' robust tracking (paper Sec. III-D, Eq. 10-12)
    # true: the ProMP commands are sampled from their Gaussians (rng seeded per
    # reproduction); false: their means
    stochastic: bool = False
    mismatch: MismatchConfig = field(default_factory=MismatchConfig)
    condition_cov: float = 1.0e-8  # covariance [m^2] of the conditioning on the target (0.1 mm)
    library: LibraryConfig = field(default_factory=LibraryConfig)
    # The whole experiment (not in a cell's key): the solvers compared, each a solver config
    # group option (damped and nullspace follow the means; the others are the ProMP rows,
    # the first of them also without robust tracking and with every variant on the
    # mismatched plant)
    solvers: list[str] = field(default_factory=lambda: ["bayesian", "qp", "nullspace", "damped"])
    lambdas: list[float] = field(
        default_factory=lambda: [1e-2, 1e-1, 1.0, 10.0, 100.0]
    )  # λ of the damped sweep
    tune_seed: int | None = None  # seed of the reproductions λ is tuned on (null: seed + 1)


#: Config keys that make the cells of the experiment, not one cell's record.
NOT_IN_KEY = ("n_reproductions", "solvers", "lambdas", "tune_seed")
MISMATCH = "mismatch.enabled=true"


def tune_seed(cfg) -> int:
    """The seed λ is tuned on: ``tune_seed``, or ``seed + 1``."""
    return cfg.seed + 1 if cfg.tune_seed is None else cfg.tune_seed


def check_experiment(cfg: DictConfig) -> None:
    """Typed errors for the settings of the whole experiment (naming the key)."""
    if cfg.n_reproductions < 1:
        raise InvalidInputError(
            "n_reproductions", f"expected a positive integer, got {cfg.n_reproductions}"
        )
    if tune_seed(cfg) == cfg.seed:
        raise InvalidInputError(
            "tune_seed", f"must differ from the scored seed {cfg.seed}: λ is tuned on others"
        )
    if not cfg.lambdas or any(not (lam > 0 and math.isfinite(lam)) for lam in cfg.lambdas):
        raise InvalidInputError(
            "lambdas", f"expected a list of positive numbers, got {list(cfg.lambdas)}"
        )
    known = [s for s in available_solvers() if _report.solver_defaults(s) is not None]
    for s in cfg.solvers:
        if s not in known:
            raise UnknownNameError("solvers", str(s), known, "a solver config group option")
    if len(set(cfg.solvers)) != len(cfg.solvers):
        raise InvalidInputError("solvers", f"listed twice in {list(cfg.solvers)}")


def promp_solvers(cfg) -> list[str]:
    """The solvers of ``cfg.solvers`` that combine the ProMP controllers (not the means)."""
    return [s for s in cfg.solvers if s not in _run.MEAN_TRACKING]


def scored_rows(cfg, lam: dict | None = None) -> list[list[str]]:
    """The overrides of every scored row (without ``rep``); ``lam`` maps (primitive,
    mismatch) to the tuned λ of ``damped`` (no damped row where it has none)."""
    rows = []
    promp = promp_solvers(cfg)
    for prim in scene.PRIMITIVES:
        p = f"primitive={prim}"
        for mm in ([], [MISMATCH]):
            rows.append([p, "adapt=false", "solver=bayesian", *mm])
            for j, solver in enumerate(promp):
                rows.append([p, f"solver={solver}", *mm])
                if mm and j > 0:
                    continue  # on the mismatched plant the variants of the first one only
                rows.append([p, f"solver={solver}", "stochastic=true", *mm])
                rows += [[p, f"solver={solver}", f"priority={a}", *mm] for a in ABLATIONS]
            if "nullspace" in cfg.solvers:
                rows.append([p, "solver=nullspace", *mm])
            if promp:  # without the robust tracking of Sec. III-D: the ProMP gains alone
                rows.append([p, f"solver={promp[0]}", "robust=false", *mm])
                if not mm:
                    rows += [
                        [p, f"solver={promp[0]}", "robust=false", f"priority={a}"]
                        for a in ABLATIONS
                    ]
            if lam is not None and (prim, bool(mm)) in lam:
                rows.append(
                    [p, "solver=damped", f"solver.options.lam={lam[prim, bool(mm)]!r}", *mm]
                )
    return rows


def tuning_rows(cfg) -> list[list[str]]:
    """The overrides of the λ sweep of ``damped`` on the tuning seed (without ``rep``)."""
    if "damped" not in cfg.solvers:
        return []
    return [
        [
            f"primitive={prim}",
            "solver=damped",
            f"solver.options.lam={float(lam)!r}",
            *mm,
            f"seed={tune_seed(cfg)}",
        ]
        for prim in scene.PRIMITIVES
        for mm in ([], [MISMATCH])
        for lam in cfg.lambdas
    ]


ABLATIONS = [a for a in _run.PRIORITIES if a != "learned"]


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    """Stage 1: the λ sweep (seed ``tune_seed``) and every scored cell that needs no λ;
    stage 2, per (primitive, plant) whose sweep is complete in ``done``: ``damped`` at the
    tuned λ. Each row × ``rep`` = 0 .. ``n_reproductions`` − 1."""
    check_experiment(cfg)
    reps = range(cfg.n_reproductions)
    lam = None
    if "damped" in cfg.solvers:
        lam = _report.tuned_lambdas(
            _report.groups(done),
            _report.base_of(cfg, seed=tune_seed(cfg)),
            lambdas=list(cfg.lambdas),
            reps=list(reps),
        )
    rows = tuning_rows(cfg) + scored_rows(cfg, lam)
    return [[*row, f"rep={i}"] for row in rows for i in reps]


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    """One reproduction (``rep``) of one primitive with one method: its record
    (:func:`experiments.table3.run.reproduce`)."""
    _run.check(cfg)
    robot = _run.robot_named(cfg.robot.name)
    return _run.reproduce(cfg, robot, _run.load_library(cfg), cfg.rep)


def describe(run: Run) -> str:
    """One progress line: primitive, method and variant, reproduction, score."""
    c, r = run.config, run.record
    status = r["failure"] or (
        f"contact {r['contact']!s:5s}  error {r['final_error_cm']:6.2f} cm  "
        f"saturated {r.get('saturated_ticks', 0)} ticks"
    )
    label = _report.label(_report.flat(c))
    return f"{c['primitive']:7s} {label:44s} seed {c['seed']} rep {c['rep']:2d}: {status}"


def prepare(cfg: DictConfig) -> None:
    """Learn the library of ``cfg`` once (``<out>/library/...``), before the cells load it."""
    _run.load_library(cfg)


def make_report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    """Every table and figure from ``runs`` (:func:`experiments.table3.report.write`)."""
    return _report.write(cfg, runs, Path(out))


EXPERIMENT = Experiment(
    name="table3",
    schema=Table3Config,
    cells=cells,
    run_cell=run_cell,
    report=make_report,
    describe=describe,
    version=4,  # 4: one reproduction a cell, q and the contact points in the record
    not_in_key=NOT_IN_KEY,
    prepare=prepare,
    doc=__doc__,
)
