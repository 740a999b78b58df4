"""Which covariance should a ProMP task hand to the solver? The 1-D measurement behind the
default priority model (docs/math.md §3.2).

Two primitives on one point: ``A`` demonstrated precisely (sd 1 mm) at 0.3 s and loosely
(5 cm) at the end, ``B`` the reverse, with means 3 cm apart at 0.3 s and 10 cm at the end.
For each grid point (regularisation target, ``cov_reg``, priority model; one cell each): the
ratio of the loose to the precise primitive's covariance at each precise time (the precise
one should weigh far more), and the closed-loop errors of a point mass under the configured
solver's combination (``bayesian`` by default) against the precise primitive's mean there,
with and without robust tracking.

    python -m experiments priority_models                  # the grid (results/priority_models)
    python -m experiments priority_models solver=qp        # beside it, as its own rows
    python -m experiments priority_models cell cov_reg=1e-3 priority=command

Report (from every run in ``out``): ``priority_models.md``, ``summary.json`` and
``priority_models.png`` (the closed-loop paths of every model against both primitives).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._app import Experiment, ExperimentConfig, Run, SolverConfig
from experiments._groups import group_runs
from experiments._plots import pyplot, save_figure
from wbc._io import atomic_open, save_json
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.promp import PRIORITIES, PRIORITY_ABLATIONS, ProMP, ProMPController, ablate_priorities
from wbc.solvers import Gaussian, Problem, TaskTerm, available_solvers, get_solver

T_PRECISE = {"A": 0.3, "B": 1.0}  # [s] where each primitive was demonstrated precisely
SLOPE = {"A": 0.1, "B": 0.2}  # [m/s] each primitive's mean is slope × t
TIMES = np.linspace(0.0, 1.0, 201)  # [s] the demonstrations' sample times
DT = 1e-3  # [s] the default control step
#: the priority models of the grid: the controller's own, then the ablations of both
MODELS = (*PRIORITIES, *(m for m in PRIORITY_ABLATIONS if m not in ("learned", "literal")))
COV_REG_TARGETS = ("diagonal", "isotropic")
SUMMARY_KIND = "wbc.experiments.priority_models"
SUMMARY_VERSION = 2
STRIDE = 10  # control steps between the closed-loop samples kept in a record


@dataclass
class PriorityModelsConfig(ExperimentConfig):
    defaults: list[Any] = field(default_factory=lambda: ["_self_", {"solver": "bayesian"}])
    solver: SolverConfig = field(default_factory=SolverConfig)  # what combines A and B
    # seed: the demonstrations of A, then B, are drawn from one generator seeded with it
    n_demos: int = 10  # demonstrations per primitive
    n_basis: int = 15  # ProMP basis functions
    dt: float = DT  # [s] control step of the point mass (and of the controllers)
    sigma_prior: float = 30.0  # [m/s²] sd of the solver's prior N(0, σ²) on the acceleration
    # -- the cell: one grid point --
    cov_reg_target: str = "diagonal"  # ProMP.fit's ridge target: diagonal | isotropic
    cov_reg: float = 1e-2  # ProMP.fit's ridge
    # spread | command | literal (ProMPController priority=) | time_average | equal
    # (wbc.promp.ablate_priorities of both primitives' spread)
    priority: str = "spread"
    # -- the grid (not in a cell's key) --
    cov_reg_targets: list[str] = field(default_factory=lambda: list(COV_REG_TARGETS))
    cov_regs: list[float] = field(default_factory=lambda: [1e-2, 1e-4])
    priorities: list[str] = field(default_factory=lambda: list(MODELS))


CELL_KEYS = ("cov_reg_target", "cov_reg", "priority")
NOT_IN_KEY = ("cov_reg_targets", "cov_regs", "priorities")


def demonstrations(name: str, rng: np.random.Generator, n: int = 10):
    """``n`` demonstrations of primitive ``name``: (times (201,) [s], positions (201, 1) [m])."""
    sd = 0.001 + 0.049 * ((TIMES - T_PRECISE[name]) / 0.7) ** 2
    out = []
    for _ in range(n):
        a, c = rng.standard_normal(2)
        shape = (a + 0.5 * c * np.cos(2 * np.pi * TIMES)) / np.sqrt(1.25)
        out.append((TIMES, (SLOPE[name] * TIMES + sd * shape)[:, None]))
    return out


def closed_loop(
    controllers: dict, sigma_prior: float = 30.0, *, dt: float = DT, solver=None
) -> np.ndarray:
    """x(t) (round(1 / dt) + 1,) [m] of a point mass from x = 0, xd = 0.15 m/s under the
    combination of ``controllers`` ({name: ProMPController}) by ``solver`` (default
    ``bayesian``), prior N(0, σ²) on xdd [m/s²]."""
    solver = get_solver("bayesian") if solver is None else solver
    x, xd = 0.0, 0.15
    xs = [x]
    prior = Gaussian(np.zeros(1), np.array([[sigma_prior**2]]))
    for j in range(round(1.0 / dt)):
        y = np.array([x, xd])
        tasks = [
            TaskTerm(k, np.ones((1, 1)), np.zeros(1), c.acceleration(j * dt, y))
            for k, c in controllers.items()
        ]
        qdd = float(solver.solve(Problem(prior, tasks)).qdd[0])
        x += dt * xd + 0.5 * dt * dt * qdd
        xd += dt * qdd
        xs.append(x)
    return np.array(xs)


def check(cfg: DictConfig) -> None:
    """Domain checks the schema cannot express (typed errors naming the key)."""
    if cfg.solver.name not in available_solvers():
        raise UnknownNameError("solver.name", cfg.solver.name, available_solvers())
    for key, known in (("cov_reg_target", COV_REG_TARGETS), ("priority", MODELS)):
        if OmegaConf.select(cfg, key) not in known:
            raise UnknownNameError(key, OmegaConf.select(cfg, key), known)
    for key, values, known in (
        ("cov_reg_targets", cfg.cov_reg_targets, COV_REG_TARGETS),
        ("priorities", cfg.priorities, MODELS),
    ):
        for i, v in enumerate(values):
            if v not in known:
                raise UnknownNameError(f"{key}[{i}]", v, known)
    for key, v in [("cov_reg", cfg.cov_reg)] + [
        (f"cov_regs[{i}]", c) for i, c in enumerate(cfg.cov_regs)
    ]:
        if not v > 0:
            raise InvalidInputError(key, f"expected a positive ridge, got {v}")
    for key in ("dt", "sigma_prior"):
        if not cfg[key] > 0:
            raise InvalidInputError(key, f"expected a positive number, got {cfg[key]}")
    if not 0 < cfg.dt <= 0.1 or abs(round(0.3 / cfg.dt) * cfg.dt - 0.3) > 1e-9:
        raise InvalidInputError("dt", f"expected a step that divides 0.3 s, got {cfg.dt}")
    if cfg.n_demos < 2:
        raise InvalidInputError("n_demos", "a distribution needs at least 2 demonstrations")


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    """Every (target, ridge, model) of the grid."""
    check(cfg)
    return [
        [f"cov_reg_target={t}", f"cov_reg={float(r)!r}", f"priority={m}"]
        for t in cfg.cov_reg_targets
        for r in cfg.cov_regs
        for m in cfg.priorities
    ]


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    """The covariance ratios at the precise times and the closed-loop errors [cm], robust
    tracking on and off; the closed-loop paths every :data:`STRIDE` steps."""
    check(cfg)
    rng = np.random.default_rng(cfg.seed)
    pms = {
        k: ProMP.fit(
            demonstrations(k, rng, cfg.n_demos),
            cfg.n_basis,
            cov_reg=cfg.cov_reg,
            cov_reg_target=cfg.cov_reg_target,
        )
        for k in ("A", "B")
    }
    solver = get_solver(cfg.solver.name, **(OmegaConf.to_container(cfg.solver.options) or {}))
    k03 = round(T_PRECISE["A"] / cfg.dt)
    rec: dict = {"times": cfg.dt * np.arange(round(1.0 / cfg.dt) + 1)[::STRIDE]}
    for robust in (True, False):
        base = [
            ProMPController(pms[k], cfg.dt, robust=robust, priority="spread") for k in ("A", "B")
        ]
        if cfg.priority in PRIORITIES:
            ctrls = [c.with_priority(cfg.priority) for c in base]
        else:
            ctrls = ablate_priorities(base, cfg.priority)
        c = dict(zip(("A", "B"), ctrls))
        xs = closed_loop(c, cfg.sigma_prior, dt=cfg.dt, solver=solver)
        tag = "robust" if robust else "plain"
        rec[f"err_A_0.3_cm_{tag}"] = 100 * abs(xs[k03] - SLOPE["A"] * T_PRECISE["A"])
        rec[f"err_B_end_cm_{tag}"] = 100 * abs(xs[-1] - SLOPE["B"])
        rec[f"x_{tag}"] = xs[::STRIDE]
    rec["ratio_at_0.3"] = float(c["B"].priority_cov(0.3)[0, 0] / c["A"].priority_cov(0.3)[0, 0])
    rec["ratio_at_end"] = float(c["A"].priority_cov(0.99)[0, 0] / c["B"].priority_cov(0.99)[0, 0])
    return rec


def describe(run: Run) -> str:
    c, r = run.config, run.record
    return (
        f"{c['cov_reg_target']:>9} {c['cov_reg']:7.0e} {c['priority']:>12}  ratio@0.3s "
        f"{r['ratio_at_0.3']:9.3g} ratio@end {r['ratio_at_end']:9.3g}  err A@0.3 "
        f"{r['err_A_0.3_cm_robust']:5.2f} / {r['err_A_0.3_cm_plain']:5.2f} cm  err B@end "
        f"{r['err_B_end_cm_robust']:5.2f} / {r['err_B_end_cm_plain']:5.2f} cm (robust / plain)"
    )


def _order(run: Run) -> tuple:
    c = run.config
    t = c["cov_reg_target"]
    return (
        COV_REG_TARGETS.index(t) if t in COV_REG_TARGETS else 9,
        -c["cov_reg"],
        MODELS.index(c["priority"]) if c["priority"] in MODELS else 9,
    )


def _row(label: str, run: Run) -> dict:
    c, r = run.config, run.record
    keys = ("ratio_at_0.3", "ratio_at_end", "err_A_0.3_cm_robust", "err_B_end_cm_robust")
    keys += ("err_A_0.3_cm_plain", "err_B_end_cm_plain")
    return {
        "method": label,
        **{k: c[k] for k in CELL_KEYS},
        **{k: r[k] for k in keys},
        "folder": str(run.folder),
    }


def markdown(rows: list[dict]) -> str:
    lines = [
        "ratio: the loose primitive's priority covariance over the precise one's at the "
        "precise time (large: the precise one weighs more); errors: the closed loop's distance "
        "to the precise primitive's mean there [cm], robust tracking / plain.",
        "",
        "| method | cov_reg_target | cov_reg | priority | ratio at 0.3 s | ratio at end "
        "| err A at 0.3 s [cm] | err B at end [cm] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['cov_reg_target']} | {r['cov_reg']:.0e} | {r['priority']} "
            f"| {r['ratio_at_0.3']:.3g} | {r['ratio_at_end']:.3g} "
            f"| {r['err_A_0.3_cm_robust']:.2f} / {r['err_A_0.3_cm_plain']:.2f} "
            f"| {r['err_B_end_cm_robust']:.2f} / {r['err_B_end_cm_plain']:.2f} |"
        )
    return "\n".join(lines) + "\n"


MODEL_COLORS = dict(zip(MODELS, ("tab:blue", "tab:orange", "tab:purple", "tab:green", "0.4")))


def plot(groups, path: Path) -> None:
    """One row per group (solver, seed, ...), one panel per (target, ridge): the closed-loop
    x(t) − 0.15 t of every priority model (colour; solid: robust tracking, dashed: plain)
    against the two primitives' means (black), their precise points marked."""
    plt = pyplot()

    panels = sorted(
        {(r.config["cov_reg_target"], r.config["cov_reg"]) for g in groups for r in g.runs},
        key=lambda p: (COV_REG_TARGETS.index(p[0]) if p[0] in COV_REG_TARGETS else 9, -p[1]),
    )
    fig, axes = plt.subplots(
        len(groups), len(panels), figsize=(4.2 * len(panels), 3.6 * len(groups)), squeeze=False
    )
    for gi, g in enumerate(groups):
        for pi, (target, reg) in enumerate(panels):
            ax = axes[gi, pi]
            for name, ls in (("A", "-"), ("B", "--")):
                ax.plot(TIMES, 100 * (SLOPE[name] - 0.15) * TIMES, "k", ls=ls, lw=0.8,
                        label=f"mean of {name}")  # fmt: skip
                tp = T_PRECISE[name]
                ax.plot(tp, 100 * (SLOPE[name] - 0.15) * tp, "ks", mfc="none", ms=8)
            for run in sorted(g.runs, key=_order):
                c = run.config
                if (c["cov_reg_target"], c["cov_reg"]) != (target, reg):
                    continue
                t = np.asarray(run.record["times"])
                col = MODEL_COLORS.get(c["priority"], "k")
                for tag, ls in (("robust", "-"), ("plain", ":")):
                    x = np.asarray(run.record[f"x_{tag}"])
                    ax.plot(t, 100 * (x - 0.15 * t), color=col, ls=ls, lw=1.4,
                            label=f"{c['priority']} ({tag})")  # fmt: skip
            ax.set_title(f"{g.label}: {target}, cov_reg = {reg:g}", fontsize=9)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("x − 0.15 t [cm]")
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)


def report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    out = Path(out)
    groups = group_runs(runs, CELL_KEYS, NOT_IN_KEY)
    rows = [_row(g.label, r) for g in groups for r in sorted(g.runs, key=_order)]
    table = markdown(rows)
    written = [
        save_json(
            out / "summary.json",
            {
                "rows": rows,
                "groups": [{"label": g.label, "values": g.values} for g in groups],
                "markdown": table,
            },
            kind=SUMMARY_KIND,
            version=SUMMARY_VERSION,
        )
    ]
    with atomic_open(out / "priority_models.md", "w") as f:
        f.write("# Which covariance a ProMP task hands on (docs/math.md §3.2)\n\n" + table)
    plot(groups, out / "priority_models.png")
    written += [out / "priority_models.md", out / "priority_models.png"]
    print(table)
    return written


EXPERIMENT = Experiment(
    name="priority_models",
    schema=PriorityModelsConfig,
    cells=cells,
    run_cell=run_cell,
    report=report,
    describe=describe,
    version=1,
    not_in_key=NOT_IN_KEY,
    doc=__doc__,
)
