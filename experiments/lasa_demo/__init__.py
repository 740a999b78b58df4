"""LASA demonstration: ProMPs learned from human handwriting, reproduced by their controller.

For each shape of the LASA handwriting data set (7 human demonstrations, 2-D positions [mm];
one cell each): fit a ProMP, run ``n_rollouts`` closed-loop rollouts of the stochastic
feedback controller (math.md §3) on the double integrator, and compare the reproduced
distribution with the learned one and with the demonstrations. No solver is involved (the
double integrator is driven by the controller alone).

    python -m experiments lasa_demo                              # default shapes, 500 rollouts
    python -m experiments lasa_demo shapes=[Angle,GShape] n_rollouts=2000 dt=5e-4
    python -m experiments lasa_demo cell shape=Sine

Report (from every run in ``out``; runs with another ``dt``, ``n_basis``, seed, ... as their
own rows and columns): ``lasa.md``, ``summary.json`` and ``lasa.png``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from experiments._app import Experiment, ExperimentConfig, Run
from experiments._groups import group_runs
from experiments._plots import pyplot, save_figure
from wbc._io import atomic_open, save_json
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.promp import ProMP, ProMPController, rollout
from wbc.promp.lasa import available_shapes, load_shape

DEFAULT_SHAPES = ("Angle", "CShape", "GShape", "Sshape")
SUMMARY_KIND = "wbc.experiments.lasa_demo"
SUMMARY_VERSION = 2
N_CURVE = 250  # samples kept of each curve of a record (the figure's)
N_SAMPLES = 10  # rollouts kept whole (the figure's thin lines)


@dataclass
class LasaConfig(ExperimentConfig):
    # seed: shape s rolls out from the generator seeded with [seed, its index in the data set]
    n_rollouts: int = 500  # closed-loop rollouts per shape
    dt: float = 1e-3  # control step [s]
    n_basis: int = 20  # basis functions per dimension
    # -- the cell --
    shape: str = "Angle"  # a LASA shape (wbc.promp.lasa.available_shapes())
    # -- the shapes the whole experiment runs (not in a cell's key) --
    shapes: list[str] = field(default_factory=lambda: list(DEFAULT_SHAPES))


CELL_KEYS = ("shape",)
NOT_IN_KEY = ("shapes",)
METRICS = ("mean_error_mm", "mean_error_in_sd", "sd_ratio_min", "sd_ratio_max", "demo_within_2sd")


def check(cfg: DictConfig) -> None:
    known = available_shapes()
    for key, name in [("shape", cfg.shape)] + [
        (f"shapes[{i}]", s) for i, s in enumerate(cfg.shapes)
    ]:
        if name not in known:
            raise UnknownNameError(key, name, known)
    if cfg.n_rollouts < 2:
        raise InvalidInputError("n_rollouts", "a spread needs at least 2 rollouts")
    if not cfg.dt > 0:
        raise InvalidInputError("dt", f"expected a positive step [s], got {cfg.dt}")


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    check(cfg)
    return [[f"shape={s}"] for s in cfg.shapes]


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    """Fit, roll out, and compare; the metrics and the figure's curves (every
    ``T // N_CURVE``-th sample)."""
    check(cfg)
    demos = load_shape(cfg.shape)
    pm = ProMP.fit(demos, n_basis=cfg.n_basis)
    ctrl = ProMPController(pm, cfg.dt)
    rng = np.random.default_rng([cfg.seed, available_shapes().index(cfg.shape)])
    times, Y = rollout(ctrl, cfg.n_rollouts, rng)
    d = pm.n_dims
    mu, cov = pm.mean(times), pm.cov(times)  # (T, 2d), (T, 2d, 2d)
    sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))[:, :d]  # (T, d) position sd [mm]
    rep_mean = Y[:, :, :d].mean(axis=0)  # (T, d)
    rep_sd = Y[:, :, :d].std(axis=0, ddof=1)
    # demonstrations resampled on the same phase grid
    z = times / pm.duration
    demo_pos = np.stack(
        [
            np.column_stack([np.interp(z, (t - t[0]) / (t[-1] - t[0]), x[:, i]) for i in range(d)])
            for t, x in demos
        ]
    )  # (7, T, d)
    inside = np.abs(demo_pos - rep_mean) <= 2.0 * rep_sd
    k = slice(None, None, max(1, len(times) // N_CURVE))
    return {
        "shape": cfg.shape,
        "n_demos": len(demos),
        "duration_s": pm.duration,
        "mean_error_mm": float(np.max(np.linalg.norm(rep_mean - mu[:, :d], axis=1))),
        "mean_error_in_sd": float(np.max(np.abs(rep_mean - mu[:, :d]) / sd)),
        "sd_ratio_min": float(np.min(rep_sd / sd)),
        "sd_ratio_max": float(np.max(rep_sd / sd)),
        "demo_within_2sd": float(inside.mean()),
        "final_error_mm": float(np.linalg.norm(rep_mean[-1] - demo_pos[:, -1].mean(axis=0))),
        "curves": {
            "times": times[k],
            "mean": mu[k, :d],
            "sd": sd[k],
            "rep_mean": rep_mean[k],
            "rep_sd": rep_sd[k],
            "demos": demo_pos[:, k],
            "samples": Y[:N_SAMPLES, k, :d],
        },
    }


def describe(run: Run) -> str:
    r = run.record
    return f"{r['shape']:>10}: " + "  ".join(f"{m} {r[m]:.3f}" for m in METRICS)


def _runs_in_order(groups) -> list[tuple[str, Run]]:
    known = available_shapes()
    return [
        (g.label, r)
        for g in groups
        for r in sorted(g.runs, key=lambda r: known.index(r.record["shape"]))
    ]


def markdown(rows: list[tuple[str, Run]], multi: bool) -> str:
    cols = ("shape", *METRICS, "final_error_mm")
    head = ("run",) * multi + cols + ("rollouts", "dt [s]")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, run in rows:
        r = run.record
        vals = [r["shape"]] + [f"{r[c]:.3f}" for c in cols[1:]]
        vals += [str(run.config["n_rollouts"]), f"{run.config['dt']:g}"]
        lines.append("| " + " | ".join([label] * multi + vals) + " |")
    lines += [
        "",
        "mean_error_in_sd: largest distance of the reproduced mean from the ProMP mean, in "
        "ProMP standard deviations; sd_ratio: reproduced / learned standard deviation (1 = "
        "exact); demo_within_2sd: share of demonstration samples inside the reproduced ±2σ "
        "band.",
    ]
    return "\n".join(lines) + "\n"


def plot(rows: list[tuple[str, Run]], multi: bool, path: Path) -> None:
    """One column per run (shape, and the run's group when there are several): the x-y
    paths (demonstrations grey, rollouts blue, ProMP mean dashed, reproduced mean red), and
    x(t), y(t) with the learned ±2σ band and the reproduced ±2σ."""
    plt = pyplot()

    fig, axes = plt.subplots(3, len(rows), figsize=(4 * len(rows), 10), squeeze=False)
    for col, (label, run) in enumerate(rows):
        c = {k: np.asarray(v) for k, v in run.record["curves"].items()}
        times, mu, sd, rm, rsd = c["times"], c["mean"], c["sd"], c["rep_mean"], c["rep_sd"]
        ax = axes[0, col]
        for x in c["demos"]:
            ax.plot(x[:, 0], x[:, 1], color="0.6", lw=1)
        for x in c["samples"]:
            ax.plot(x[:, 0], x[:, 1], color="tab:blue", lw=0.5, alpha=0.5)
        ax.plot(mu[:, 0], mu[:, 1], "k--", lw=1.5, label="ProMP mean")
        ax.plot(rm[:, 0], rm[:, 1], color="tab:red", lw=1.5, label="reproduced mean")
        ax.set_title(run.record["shape"] + (f" ({label})" if multi else ""), fontsize=9)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_aspect("equal", adjustable="datalim")
        for i, name in enumerate(("x", "y")):
            ax = axes[1 + i, col]
            ax.fill_between(times, mu[:, i] - 2 * sd[:, i], mu[:, i] + 2 * sd[:, i],
                            color="0.8", label="learned ±2σ")  # fmt: skip
            for x in c["demos"]:
                ax.plot(times, x[:, i], color="0.45", lw=0.8)
            ax.plot(times, rm[:, i], color="tab:red", lw=1.5, label="reproduced mean")
            for s, lab in ((-2, None), (2, "reproduced ±2σ")):
                ax.plot(times, rm[:, i] + s * rsd[:, i], color="tab:red", lw=0.8, ls=":",
                        label=lab)  # fmt: skip
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{name} [mm]")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 0].legend(loc="best", fontsize=8)
    fig.suptitle("LASA: demonstrations (grey), learned ProMP and its controller's reproduction")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    out = Path(out)
    groups = group_runs(runs, CELL_KEYS, NOT_IN_KEY, solver=False)
    rows = _runs_in_order(groups)
    multi = len(groups) > 1
    table = markdown(rows, multi)
    summary = {
        "rows": [
            {
                "run": label,
                "folder": str(run.folder),
                "n_rollouts": run.config["n_rollouts"],
                "dt": run.config["dt"],
                "n_basis": run.config["n_basis"],
                "seed": run.config["seed"],
                **{k: v for k, v in run.record.items() if k != "curves"},
            }
            for label, run in rows
        ],
        "markdown": table,
    }
    written = [save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)]
    with atomic_open(out / "lasa.md", "w") as f:
        f.write("# ProMPs from human handwriting (LASA)\n\n" + table)
    plot(rows, multi, out / "lasa.png")
    written += [out / "lasa.md", out / "lasa.png"]
    print(table)
    return written


EXPERIMENT = Experiment(
    name="lasa_demo",
    schema=LasaConfig,
    cells=cells,
    run_cell=run_cell,
    report=report,
    describe=describe,
    version=1,
    not_in_key=NOT_IN_KEY,
    doc=__doc__,
)
