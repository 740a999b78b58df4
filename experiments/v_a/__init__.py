"""Paper Sec. V-A: data-driven task-space adaptation on the 7-link planar arm.

Ten minimum-effort demonstrations (``experiments/v_a/expert.py``), a joint-space and an
end-effector ProMP, their prioritised reproduction in MuJoCo, task-space conditioning at
t = 0.66 s (no inverse kinematics), the robust against the original controller from a
perturbed start, and the priority ablations. One cell is one case (``case``, ``via``,
``prior_scale``, ``ablation``) of ``n_reproductions`` reproductions.

    python -m experiments v_a                          # every case (results/v_a)
    python -m experiments v_a solver=qp                # beside it, as its own rows
    python -m experiments v_a -m seed=0,1 n_reproductions=40
    python -m experiments v_a cell case=condition via=1 prior_scale=100.0

Report (from every run in ``out``): ``v_a.md`` (the table, one block per solver/seed/...),
``summary.json``, ``fig3.png`` (the paper's Fig. 3), ``paths.png`` (x-y plane) and
``priority.png`` (the task's share of the weight over time); see ``docs/results.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import MISSING, DictConfig

from experiments._app import Experiment, ExperimentConfig, Run, SolverConfig
from experiments.v_a import report as _report
from experiments.v_a import run as _run


@dataclass
class RobotConfig:
    name: str = MISSING  # wbc.robots.get_robot(name, **options); the robot group fills it
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class DemosConfig:
    """The minimum-effort teacher (``experiments/v_a/expert.py``)."""

    n_demos: int = 10
    duration: float = 1.0  # [s]: the paper's 1 s movement, so its t = 0.33 s and 0.66 s as is
    n_steps: int = 100  # grid intervals of the optimal-control problem (h = 10 ms)
    q_start_std: float = 0.004  # [rad] spread of the start configuration about q_home
    via_times: list[float] = field(default_factory=lambda: [0.33, 1.0])  # [s]
    # [m] end-effector x, y at via_times
    via_means: list[list[float]] = field(default_factory=lambda: [[3.8, 4.6], [2.2, 5.4]])
    # [m] low variability at t = 0.33 s, more at the end
    via_stds: list[float] = field(default_factory=lambda: [0.005, 0.08])


@dataclass
class ProMPConfig:
    n_basis: int = 15
    # ProMP.fit's regularisation of Sigma_w (docs/promp.md); 0.1, not the library's 1e-2:
    # see docs/results.md, Sec. V-A (start velocity)
    cov_reg: float = 0.1
    cov_reg_target: str = "diagonal"  # what it adds: the sample covariance's diagonal, or isotropic


@dataclass
class ConditionConfig:
    """Task-space conditioning (no inverse kinematics anywhere)."""

    time: float = 0.66  # [s]
    # [m] new via-points = task ProMP mean at `time` + offset (one condition cell each)
    offsets: list[list[float]] = field(default_factory=lambda: [[0.25, -0.25], [-0.2, 0.3]])
    std: float = 0.005  # [m] standard deviation of the conditioning observations


@dataclass
class RobustConfig:
    """Robust (Sec. III-D) against the original controller."""

    # [rad] added to the start configuration
    perturbation: list[float] = field(
        default_factory=lambda: [0.05, -0.05, 0.05, -0.05, 0.0, 0.0, 0.0]
    )


@dataclass
class VAConfig(ExperimentConfig):
    defaults: list[Any] = field(
        default_factory=lambda: ["_self_", {"robot": "planar7"}, {"solver": "bayesian"}]
    )
    robot: RobotConfig = field(default_factory=RobotConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)  # the solver group fills it
    # seed: demonstrations from seed, reproduction i's start from [seed, 1, i]
    dt: float = 0.002  # control step [s], a multiple of the planar scene's 1 ms timestep
    n_reproductions: int = 20  # MuJoCo reproductions per case (per cell)
    # sample every controller's command, N(K_t y + k_t, Sigma_u / dt), per tick
    # (ProMPController(rng=...)): the stochastic controller of Eq. 3
    noise: bool = True
    # priority model of both primitives (wbc.promp.PRIORITIES); literal: the Eq. 3
    # covariance Sigma_u / dt (the model before issue 7)
    priority: str = "spread"
    demos: DemosConfig = field(default_factory=DemosConfig)
    promp: ProMPConfig = field(default_factory=ProMPConfig)
    condition: ConditionConfig = field(default_factory=ConditionConfig)
    robust: RobustConfig = field(default_factory=RobustConfig)
    # -- the cell: which case --
    case: str = "reproduction"  # reproduction | condition | original | robust
    via: int = 0  # case=condition: which entry of condition.offsets
    # the joint prior's priority x c (K_ref x sqrt(c)): same command and noise, 1/c of its
    # weight against the task (priority spread only)
    prior_scale: float = 1.0
    ablation: str = "learned"  # learned | literal | time_average (both primitives ablated)
    # -- which cells the whole experiment runs (not in a cell's key) --
    prior_scales: list[float] = field(default_factory=lambda: [1.0, 100.0])  # per conditioning
    # extra cases with both primitives' priorities ablated (wbc.promp.ablate_priorities;
    # joint prior x 1): the reproduction and the conditionings
    ablations: list[str] = field(default_factory=lambda: ["literal", "time_average"])


#: the config keys one cell sets
CELL_KEYS = ("case", "via", "prior_scale", "ablation")
NOT_IN_KEY = ("prior_scales", "ablations")


def _cell(case: str, via: int = 0, prior_scale: float = 1.0, ablation: str = "learned"):
    return [
        f"case={case}",
        f"via={via}",
        f"prior_scale={float(prior_scale)!r}",
        f"ablation={ablation}",
    ]


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    """Reproduction, each conditioning × each of ``prior_scales``, original and robust, and
    for each of ``ablations`` the reproduction and the conditionings (joint prior × 1)."""
    _run.check(cfg)
    n_via = len(cfg.condition.offsets)
    out = [_cell("reproduction")]
    out += [_cell("condition", j, c) for j in range(n_via) for c in cfg.prior_scales]
    out += [_cell("original"), _cell("robust")]
    for mode in cfg.ablations:
        out.append(_cell("reproduction", ablation=mode))
        out += [_cell("condition", j, ablation=mode) for j in range(n_via)]
    return out


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    return _run.run_cell(cfg)


def make_report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    return _report.report(runs, Path(out), cell_keys=CELL_KEYS, not_in_key=NOT_IN_KEY)


def describe(run: Run) -> str:
    return _report.describe(run.record)


EXPERIMENT = Experiment(
    name="v_a",
    schema=VAConfig,
    cells=cells,
    run_cell=run_cell,
    report=make_report,
    describe=describe,
    version=1,
    not_in_key=NOT_IN_KEY,
    doc=__doc__,
)
