"""Paper Sec. IV / Table I: strict and regularised prioritisation near kinematic singularities.

A planar arm is driven to, near and past full extension (task 1: an end-effector ProMP
learned from demonstrations that go radially out to ``reach`` at t = 1 s and back) against
a conflicting posture task (task 2). One cell = one robot case × reach × method; the
methods are the strict hierarchy ``nullspace`` with ``Σ_q = I`` and ``M⁻¹`` (Table I rows
1-2), ``bayesian`` with both (row 3), ``damped`` for each of ``lambdas``, and the configured
solver (``solver=<name>``). Writes ``<out>/summary.json``, ``singularity.md`` and
``singularity.png`` (see docs/results.md, Table I).

    python -m experiments singularity                        # every case, reach, method
    python -m experiments singularity cases=[planar7]        # one robot case only
    python -m experiments singularity solver=qp              # the "config_qp" method
    python -m experiments singularity case_defs.planar3.reaches=[2.95,3.1] dt=0.001
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from experiments._app import Experiment, ExperimentConfig, Run, SolverConfig, variant_labels


@dataclass
class RobotSpec:
    name: str = "planar"  # wbc.robots.get_robot(name, **options)
    options: dict = field(default_factory=dict)  # e.g. {n_links: 3}


@dataclass
class Task2Config:
    """The task that conflicts with extension."""

    kind: str = "posture"  # posture (on `joints`, towards `q_ref`) | frame (hold `frame`)
    joints: list[str] = field(default_factory=list)
    q_ref: list[float] = field(default_factory=list)  # [rad], one per joint
    kp: float = 25.0  # [1/s^2]
    cov: float = 1600.0  # [(rad/s^2)^2] (40 rad/s^2)^2: a 0.1 rad tolerance through the
    #                      k_p = 400 s^-2 of the ProMP's priority (K_ref); the end effector's
    #                      is (0.6-11 m/s^2)^2 (its 2 mm-3 cm spread): task 2 is the looser
    frame: str = ""  # kind=frame: the frame whose start position is held
    axes: list[int] = field(default_factory=lambda: [0, 1])  # kind=frame: which axes


@dataclass
class CaseConfig:
    robot: RobotSpec = field(default_factory=RobotSpec)
    q_start: list[float] = field(default_factory=list)  # [rad] start at rest
    reaches: list[float] = field(default_factory=list)  # [m] target distance at t = 1 s
    task2: Task2Config = field(default_factory=Task2Config)


def _planar3() -> CaseConfig:
    # 3 joints, 2 + 2 task rows: nothing left to the prior; the arm is 3 m long
    return CaseConfig(
        robot=RobotSpec("planar", {"n_links": 3}),
        q_start=[1.2, -0.8, -0.8],  # end effector 2.39 m from the base
        reaches=[2.9, 2.99, 3.05],  # near, very near, beyond full extension
        task2=Task2Config(joints=["joint2", "joint3"], q_ref=[-0.8, -0.8]),
    )


def _planar7() -> CaseConfig:
    # 7 joints, 2 + 1 task rows: 4 joints left to the prior (Σ_q); the arm is 7 m long.
    # (kind=frame, frame=joint4 holds the tip of link 3 where it starts: that makes the
    # target unreachable by t = 0.35 s at any reach and both strict hierarchies fail there,
    # far from the singularity; not the comparison wanted)
    return CaseConfig(
        robot=RobotSpec("planar", {"n_links": 7}),
        q_start=[1.2, -0.3, -0.3, -0.3, -0.3, -0.3, -0.3],  # end effector 5.80 m out
        reaches=[6.9, 6.97, 6.99, 7.05],
        task2=Task2Config(joints=["joint4"], q_ref=[-0.3]),
    )


@dataclass
class DemosConfig:
    """End-effector demonstrations for the task ProMP (task space only)."""

    n_demos: int = 10
    stds: list[float] = field(default_factory=lambda: [0.002, 0.005, 0.03])  # [m] spread
    #                                       of the start, the peak (t = 1 s), the end (2 s)
    n_basis: int = 15
    cov_reg: float = 1.0e-2  # ProMP.fit's regularisation (diagonal target, the default)


@dataclass
class Task1Config:
    robust: bool = True  # Sec. III-D: the arm starts at rest, the ProMP's mean start velocity
    #                      is 2.5 cm/s (basis fit) with sd 0.5 mm/s: squared Mahalanobis
    #                      distance 2531; without it the ee misses by 0.4 m rms, strict or not


@dataclass
class PriorConfig:
    """DefaultPrior N(-kd qd, sigma^2 W), W = I or M^-1."""

    kd: float = 2.0  # [1/s]
    sigma: float = 300.0  # [rad/s^2] the weakest: variance 9e4, 56 x task 2's


@dataclass
class SingularityConfig(ExperimentConfig):
    defaults: list = field(default_factory=lambda: ["_self_", {"solver": "bayesian"}])
    solver: SolverConfig = field(default_factory=SolverConfig)  # the "config_<name>" method
    dt: float = 0.002  # [s]
    duration: float = 2.0  # [s]: out to the peak at 1 s, back by 2 s
    cases: list[str] = field(default_factory=lambda: ["planar3", "planar7"])  # of case_defs
    case_defs: dict[str, CaseConfig] = field(
        default_factory=lambda: {"planar3": _planar3(), "planar7": _planar7()}
    )
    demos: DemosConfig = field(default_factory=DemosConfig)
    task1: Task1Config = field(default_factory=Task1Config)
    prior: PriorConfig = field(default_factory=PriorConfig)
    lambdas: list[float] = field(default_factory=lambda: [1.0e-3, 1.0e-2, 1.0e-1])  # damped
    methods: dict[str, list[str]] = field(  # name: [solver, prior weighting]
        default_factory=lambda: {
            "nullspace_I": ["nullspace", "identity"],
            "nullspace_Minv": ["nullspace", "inertia"],
            "bayesian_I": ["bayesian", "identity"],
            "bayesian_Minv": ["bayesian", "inertia"],
        }
    )
    include_config_solver: bool = True  # also run cfg.solver (as method "config_<name>")
    # one cell: which case, reach [m] and method (set by `cells`)
    case: str = "planar3"
    reach: float = 2.99
    method: str = "bayesian_I"


#: The keys a cell is named by (its row in the table).
CELL_KEYS = ("case", "reach", "method")
#: Σ_ẍ = λ I of the Bayesian inverse in the Table I panel
NORM_LAMBDA = 1e-2


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    from experiments.singularity import run

    run.check_config(cfg)
    return [
        [f"case={case}", f"reach={float(reach)!r}", f"method={method}"]
        for case in cfg.cases
        for reach in cfg.case_defs[case].reaches
        for method in run.methods(cfg)
    ]


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    from experiments.singularity import run

    return run.run_cell(cfg)


def make_report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    import numpy as np

    from experiments.singularity import report as rep
    from experiments.singularity import run

    labels = variant_labels(runs, CELL_KEYS)
    table, robots = {}, {}
    for r, label in zip(runs, labels):
        c = r.config
        name = f"{c['method']} ({label})" if label else c["method"]
        table[(c["case"], float(c["reach"]), name)] = r.record
        robots.setdefault(c["case"], c["case_defs"][c["case"]]["robot"])
    norms = {}
    for case, spec in robots.items():
        robot = run.robot_of(spec["name"], spec["options"])
        norms[case] = run.pseudo_inverse_norms(robot, NORM_LAMBDA, np.geomspace(0.5, 1e-4, 60))
        norms[case]["lam"] = NORM_LAMBDA
    base = OmegaConf.to_container(cfg, resolve=True)
    summary = rep.write(out, dict(sorted(table.items())), norms, {"base": base})
    print("\n" + summary["markdown"] + "\n" + summary["weighting_markdown"])
    return [out / "summary.json", out / "singularity.md", out / "singularity.png"]


def describe(r: Run) -> str:
    c, rec = r.config, r.record
    status = rec["failure"][:90] or (
        f"peak q̈ {rec['peak_qdd']:9.1f} rad/s²  peak τ {rec['peak_tau']:8.1f} N m  "
        f"ee rms {1e3 * rec['ee_error_rms']:6.1f} mm"
    )
    return f"{c['case']} reach {c['reach']:.2f} m {c['method']:16s} {status}"


EXPERIMENT = Experiment(
    name="singularity",
    schema=SingularityConfig,
    cells=cells,
    run_cell=run_cell,
    report=make_report,
    describe=describe,
    version=1,
    not_in_key=("cases",),
    doc=__doc__,
)
