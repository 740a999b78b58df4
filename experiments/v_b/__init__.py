"""Paper Sec. V-B: a hip primitive combined with two expert attractors (13-DoF planar robot).

The robot tracks a hip primitive (learned from hip paths demonstrated at a constant height
of 2.5 m) while two expert attractors (high gain, covariance 1e-3) hold the hands at
(-2, 6) and (2, 6) m (:mod:`experiments.v_b.run`).

    python -m experiments v_b                       # every cell, then the report
    python -m experiments v_b solvers=[bayesian,qp] trials=2 duration=1.5
    python -m experiments v_b cell solver=damped priorities=equal      # one cell
    python -m experiments v_b report                # rebuild the report from results/v_b

Cells: every solver (``solvers``; default every registered one with a config in
``conf/solver/``), the priority ablations (``ablations``) and ``trials`` sampled runs
(``stochastic=true``, ``trial=k``), both with the base config's solver (``solver=...``).
Report (``<out>/``): ``v_b.md`` (the table: a row per run, the sampled trials of a config
as mean ± sd, runs that differ in other values, e.g. ``seed``, as rows of their own),
``summary.json``, ``errors.png`` (the task errors over time), ``shares.png`` (how much the
hip yields per direction, each task's weight share, the demonstrated spread),
``robot.png`` (the robot at a few times per solver, and every row's hip path against the
primitive, as the paper's Fig. 5) and ``frames.png`` (MuJoCo frames of the solvers side by
side, close on the hip, the primitive's mean marked).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig

from experiments import _vb
from experiments.v_b import run
from experiments.v_b.figures import plot_all
from wbc.promp import PRIORITY_ABLATIONS
from wbc.solvers import available_solvers

KEYS = ("hip", "hip_height", "left_hand", "right_hand")
#: Record entries that are time series: in summary.json only every 10th sample of some.
SERIES = ("q", "errors", "times", "shares", "share_times", "hip_sd", "hip_direction_share")
SERIES += ("hip_path", "hip_mean", "hip_std")


@dataclass
class HipConfig:
    """The hip primitive, learned from ``n_demos`` demonstrated hip paths."""

    n_demos: int = 10
    n_basis: int = 12
    cov_reg: float = 1.0e-2  # ProMP.fit ridge on the weight covariance (relative)
    height: float = 2.5  # [m] demonstrated hip height
    x_start: float = -0.75  # [m] hip x at t = 0 (mean)
    x_end: float = 0.75  # [m] hip x at the end (mean)
    sigma_end: float = 0.05  # [m] std of the start / end x of a demonstration
    sigma_mid: float = 0.10  # [m] std of the mid-time via-point in x
    sigma_height: float = 0.01  # [m] std of the demonstrated height at the knots


@dataclass
class HandsConfig:
    """The expert attractors (wbc.tasks.Attractor)."""

    left_target: list[float] = field(default_factory=lambda: [-2.0, 6.0])  # [m]
    right_target: list[float] = field(default_factory=lambda: [2.0, 6.0])  # [m]
    kp: float = 400.0  # [1/s^2] ("high gain"; kd = 2 sqrt(kp))
    cov: float = 1.0e-3  # [m^2/s^4], as the paper


@dataclass
class VBPlanarConfig(_vb.VBConfig):
    """Sec. V-B on the 13-DoF planar robot; ``seed`` draws the demonstrations."""

    defaults: list[Any] = field(
        default_factory=lambda: ["_self_", {"robot": "planar_two_arm"}, {"solver": "bayesian"}]
    )
    hip: HipConfig = field(default_factory=HipConfig)
    hands: HandsConfig = field(default_factory=HandsConfig)
    # sigma = 300 rad/s^2: wide enough for the learned priorities (kp = 400 s^-2 scale) to
    # carry the tasks; with 10 the hip loses to the damping (docs/results.md)
    prior: _vb.PriorConfig = field(default_factory=lambda: _vb.PriorConfig(kd=5.0, sigma=300.0))


class Table(_vb.Table):
    """The report: its columns, row labels and order, figures."""

    drop = SERIES
    every10 = ("errors",)
    kept = ("hip_sd", "hip_direction_share")

    def metrics(self, r: dict) -> str:
        f = r["final_error"]
        return (
            f"final errors: hip {1e3 * f['hip']:.2f} mm, left hand {1e3 * f['left_hand']:.2f} mm, "
            f"right hand {1e3 * f['right_hand']:.2f} mm"
        )

    def label(self, config: dict) -> str:
        """``solver(options), priorities``."""
        return f"{_vb.solver_label(config)}, {config['priorities']}"

    shown = ("solver", "priorities", "stochastic")

    def order(self, config: dict) -> tuple:
        names = available_solvers()
        s = config["solver"]["name"]
        return (
            names.index(s) if s in names else len(names),
            s,
            PRIORITY_ABLATIONS.index(config["priorities"]),
        )

    header = (
        "hip to the primitive mean: final / max [cm]",
        "hip height: final / max [cm]",
        "left hand: final / max [cm]",
        "right hand: final / max [cm]",
        "solve [µs]",
        "saturated ticks",
    )

    def one(self, r: dict) -> list[str]:
        cols = [f"{100 * r['final_error'][k]:.2f} / {100 * r['max_error'][k]:.2f}" for k in KEYS]
        return cols + [f"{r['mean_solve_time_us']:.0f}", str(r["limits"]["saturated_ticks"])]

    def many(self, rs: list[dict]) -> list[str]:
        cols = [
            f"{_vb.mean_sd((r['final_error'][k] for r in rs), 100)} / "
            f"{_vb.mean_sd((r['max_error'][k] for r in rs), 100)}"
            for k in KEYS
        ]
        solve = sum(r["mean_solve_time_us"] for r in rs) / len(rs)
        return cols + [f"{solve:.0f}", str(sum(r["limits"]["saturated_ticks"] for r in rs))]

    def title(self, cfg: DictConfig) -> str:
        return "# Sec. V-B: hip primitive + two expert attractors (13-DoF planar)\n\n"

    figures = staticmethod(plot_all)  # (cfg, det, base, out): every figure


EXPERIMENT = _vb.experiment("v_b", VBPlanarConfig, run.check, run.run, Table(), doc=__doc__)
