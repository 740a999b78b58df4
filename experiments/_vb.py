"""What the two Sec. V-B experiments (planar ``v_b``, iCub ``icub_v_b``) share.

- :class:`VBConfig`: the switches of both schemas (issue 7: ``priorities``, ``stochastic``,
  ``trial``, ``shares_every``) and the keys that choose the cells of the whole experiment
  (``solvers``, ``ablations``, ``trials``, ``solver_options``: not in a cell's key, a cell's
  overrides carry their effect).
- :func:`check`: the domain checks a schema cannot express (a name in a list, a positive
  value, ``dt`` dividing ``duration``), raising :mod:`wbc.errors` types naming the key.
- :func:`cells`: one cell per solver (every registered solver with a config in
  ``conf/solver/``, each in the variants the experiment asks for), then the priority
  ablations and the sampled trials with the base config's solver.
- :func:`simulate_record` and :func:`shares_along`: a run whose failure is a result, and
  each task's weight share along it.
- :func:`experiment`: the :class:`experiments._app.Experiment` of each, from its schema,
  its checks, its run and a :class:`Table` (its report's columns, labels and figures).
- The report's parts: :func:`group_rows` (every run, grouped by the config values that
  differ; the sampled trials of one config are one row), :func:`markdown`,
  :func:`summary`, :func:`styles` (a colour and marker per solver, a line style per
  variant), :func:`render_frames` (MuJoCo frames of several rows side by side) and
  :func:`videos` (an MP4 per row), both through :mod:`wbc.viz`.
"""

from __future__ import annotations

import json
import re
import textwrap
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._app import (
    ALWAYS_OUT_OF_KEY,
    CONF_DIR,
    Experiment,
    ExperimentConfig,
    RobotConfig,
    Run,
    SolverConfig,
    variant_labels,
)
from wbc._io import atomic_open, save_json
from wbc.errors import InvalidInputError, UnknownNameError, WbcError
from wbc.promp import PRIORITY_ABLATIONS
from wbc.solvers import available_solvers, weight_shares

#: Keys of :class:`VBConfig` that only choose the cells (their effect reaches a cell through
#: its overrides) or the report's figures, so they are not in a cell's key.
NOT_IN_KEY = ("solvers", "ablations", "trials", "solver_options", "frames")


@dataclass
class PriorConfig:
    """The joint-space prior N(-kd qd, sigma^2 I) over qdd (wbc.tasks.DefaultPrior)."""

    kd: float = 5.0  # [1/s]
    sigma: float = 30.0  # [rad/s^2]


@dataclass
class VBConfig(ExperimentConfig):
    """The keys both Sec. V-B schemas share (each experiment adds its own)."""

    solver: SolverConfig = field(default_factory=SolverConfig)  # from the solver group
    robot: RobotConfig = field(default_factory=RobotConfig)  # from the robot group
    duration: float = 3.0  # [s] of the demonstrations and of the run
    dt: float = 0.005  # control step [s], a multiple of the scene's 1 ms timestep
    # learned | time_average | equal | literal (wbc.promp.PRIORITY_ABLATIONS): the
    # priorities of the ProMP task controllers (the experts, the posture and the prior keep
    # theirs)
    priorities: str = "learned"
    stochastic: bool = False  # sample the ProMP commands from their Gaussians (rng: seed, trial)
    trial: int = 0  # the trial number of a sampled run (its rng seed, with seed)
    shares_every: int = 10  # ticks between two weight_shares evaluations along the run
    # -- which cells the whole experiment runs (not in a cell's key) --
    # the solver rows; []: every solver of wbc.solvers.available_solvers() that has a config
    # in experiments/conf/solver/ (a new solver reaches the table by its yaml)
    solvers: list[str] = field(default_factory=list)
    # the priority ablations, each a row with the base config's solver (solver=...)
    ablations: list[str] = field(default_factory=lambda: list(PRIORITY_ABLATIONS[1:]))
    trials: int = 5  # sampled rows (stochastic=true, trial=0..trials-1), base solver
    # extra options of a solver in every cell that runs it: {solver: {option: value}},
    # given to the cell as ++solver.options.<option>=<value>
    solver_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    frames: bool = True  # the report renders MuJoCo frames and videos of the rows (MUJOCO_GL=egl)


# ---------------------------------------------------------------------------------- checks


def check(cfg: DictConfig, robot: str, positive: Sequence[str] = ()) -> None:
    """Domain checks of a V-B config that its schema cannot express.

    Raises
    ------
    UnknownNameError
        ``robot.name`` is not ``robot``; ``solver.name`` or a key of ``solver_options`` is
        not a registered solver, an entry of ``solvers`` not one with a config group file
        (``conf/solver/<name>.yaml``); ``priorities`` or an entry of ``ablations`` is not one of
        ``wbc.promp.PRIORITY_ABLATIONS``.
    InvalidInputError
        ``duration``, ``dt`` or a key of ``positive`` is not positive; ``trial`` or
        ``trials`` negative, ``shares_every`` below 1; ``duration`` not a multiple of ``dt``.
    """
    if cfg.robot.name != robot:
        raise UnknownNameError("robot.name", str(cfg.robot.name), [robot])
    names = available_solvers()
    if cfg.solver.name not in names:
        raise UnknownNameError("solver.name", str(cfg.solver.name), names)
    grouped = [s for s in names if (CONF_DIR / "solver" / f"{s}.yaml").is_file()]
    for key, known in (("solvers", grouped), ("solver_options", names)):
        for s in cfg[key]:
            if s not in known:
                raise UnknownNameError(key, str(s), known)
    for key in ("duration", "dt", *positive):
        value = OmegaConf.select(cfg, key)
        if not value > 0:
            raise InvalidInputError(key, f"expected a positive number, got {value}")
    for key, values in (("priorities", [cfg.priorities]), ("ablations", cfg.ablations)):
        for v in values:
            if v not in PRIORITY_ABLATIONS:
                raise UnknownNameError(key, str(v), list(PRIORITY_ABLATIONS))
    for key, low in (("trial", 0), ("trials", 0), ("shares_every", 1)):
        if cfg[key] < low:
            raise InvalidInputError(key, f"expected an integer >= {low}, got {cfg[key]}")
    steps = cfg.duration / cfg.dt
    if abs(steps - round(steps)) > 1e-6:
        raise InvalidInputError("dt", f"duration {cfg.duration} s is not a multiple of dt")


# ----------------------------------------------------------------------------------- cells


def solver_names(cfg: DictConfig) -> list[str]:
    """The solver rows: ``cfg.solvers``, or every registered solver with a config group
    file (``experiments/conf/solver/<name>.yaml``, which ``solver=<name>`` chooses)."""
    if cfg.solvers:
        return list(cfg.solvers)
    return [s for s in available_solvers() if (CONF_DIR / "solver" / f"{s}.yaml").is_file()]


def _value(v: Any) -> str:
    """A value as a Hydra override writes it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    return json.dumps(v) if not isinstance(v, str) else v


def _solver_of(cfg: DictConfig, cell: Sequence[str]) -> str:
    """The solver a cell runs: its ``solver=<name>``, else the base config's."""
    chosen = [o.split("=", 1)[1] for o in cell if o.startswith("solver=")]
    return chosen[-1] if chosen else cfg.solver.name


def _with_options(cfg: DictConfig, cell: list[str]) -> list[str]:
    """``cell`` plus its solver's ``solver_options`` as ``++solver.options.<k>=<v>``."""
    solver = _solver_of(cfg, cell)
    extra = OmegaConf.to_container(cfg.solver_options, resolve=True).get(solver, {})
    return cell + [f"++solver.options.{k}={_value(v)}" for k, v in extra.items()]


def cells(
    cfg: DictConfig,
    variants: Callable[[DictConfig, str], Iterable[Sequence[str]]] = lambda cfg, s: [()],
    extra: Iterable[Sequence[str]] = (),
) -> list[list[str]]:
    """The cells of a V-B experiment: for each solver of :func:`solver_names`, one cell per
    variant (``variants(cfg, solver)``: lists of overrides, e.g. each task order); the
    ``extra`` cells of those solvers; one cell per entry of ``ablations``
    (``priorities=<mode>``) and one per sampled trial (``stochastic=true trial=<k>``), both
    with the base config's solver."""
    names = solver_names(cfg)
    out = [[f"solver={s}", *v] for s in names for v in variants(cfg, s)]
    out += [list(c) for c in extra if _solver_of(cfg, c) in names]
    out += [[f"priorities={mode}"] for mode in cfg.ablations]
    out += [["stochastic=true", f"trial={k}"] for k in range(cfg.trials)]
    return [_with_options(cfg, c) for c in out]


# ------------------------------------------------------------------------------ one cell


def solver_options(cfg: DictConfig) -> dict:
    return OmegaConf.to_container(cfg.solver.options, resolve=True) or {}


def simulate_record(robot, ctrl, cfg: DictConfig, **kw):
    """``simulate`` for ``cfg.duration`` recording the tasks and the timing: ``(rollout,
    "", wall [s])``, or ``(None, failure, wall)`` where the run fails (a failed solve or a
    blow-up is a result of the row, recorded as ``"<ErrorType>: <message>"``)."""
    from wbc.control import simulate

    t0 = time.perf_counter()
    try:
        roll = simulate(robot, ctrl, cfg.duration, record=("tasks", "timing"), **kw)
    except WbcError as exc:
        return None, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0
    return roll, "", time.perf_counter() - t0


def shares_along(ctrl, roll, every: int) -> tuple[np.ndarray, dict[str, np.ndarray], list]:
    """Every ``every`` ticks of the rollout, at its recorded states: the times (K,) [s], each
    task's (and the prior's) :func:`wbc.solvers.weight_shares` {name: (K,)}, and the
    problems (for per-direction shares)."""
    idx = np.arange(0, roll.times.shape[0], every)
    problems = [ctrl.problem(float(roll.times[k]), roll.q[k], roll.qd[k]) for k in idx]
    rows = [weight_shares(p) for p in problems]
    return roll.times[idx], {key: np.array([r[key] for r in rows]) for key in rows[0]}, problems


def describe(run: Run, label: Callable[[dict], str], metrics: Callable[[dict], str]) -> str:
    """One progress line: the cell's label (``label(config)``, the trial of a sampled run)
    and its metrics, or why it failed."""
    r, c = run.record, run.config
    what = label(c) + (f", sampled, trial {c['trial']}" if c.get("stochastic") else "")
    return f"{what}: " + (f"failed: {r['failure']}" if r["failure"] else metrics(r))


# ---------------------------------------------------------------------------------- report


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def solver_label(config: Mapping) -> str:
    """``name(option=value, ...)``: the solver and every option it ran with."""
    opts = config["solver"].get("options") or {}
    inner = ", ".join(f"{k}={_fmt(v)}" for k, v in sorted(opts.items()))
    return f"{config['solver']['name']}({inner})" if inner else str(config["solver"]["name"])


@dataclass
class Row:
    """One row of a report: a run, or the sampled trials of one config."""

    label: str  # what the row is: the experiment's label + every other differing value
    runs: list[Run]  # one, or the trials (sorted by trial)
    sampled: bool

    @property
    def config(self) -> dict:
        return self.runs[0].config

    @property
    def ok(self) -> list[dict]:
        """The records of the runs that did not fail."""
        return [r.record for r in self.runs if not r.record["failure"]]


def group_rows(
    runs: Sequence[Run],
    not_in_key: Sequence[str],
    label: Callable[[dict], str],
    shown: Sequence[str],
    order: Callable[[dict], tuple],
) -> list[Row]:
    """Every run in a row: runs whose configs differ only in ``trial`` (``stochastic``) are
    one sampled row, every other run is a row of its own (a run is never dropped). A row's
    label is ``label(config)``, then every config value that sets its runs apart from the
    others and that the label does not show (``shown``: dotted keys it covers; by
    :func:`experiments._app.variant_labels`, e.g. ``seed=1``); two rows still alike are
    told apart by the values they differ in. Sorted by those values, then
    ``order(config)``, deterministic before sampled."""
    skip = ("trial", *not_in_key)
    others = variant_labels(runs, (*shown, *skip))
    groups: dict[str, list[tuple[Run, str]]] = {}
    for run, extra in zip(runs, others, strict=True):
        key = dict(run.config)
        if run.config.get("stochastic"):
            key.pop("trial", None)
        for k in (*ALWAYS_OUT_OF_KEY, *not_in_key):
            key.pop(k, None)
        groups.setdefault(json.dumps(key, sort_keys=True, default=str), []).append((run, extra))
    rows, extras = [], {}
    for members in groups.values():
        run, extra = members[0]
        text = label(run.config) + (f", {extra}" if extra else "")
        trials = sorted((m[0] for m in members), key=lambda r: r.config.get("trial", 0))
        rows.append(Row(text, trials, bool(run.config.get("stochastic"))))
        extras[id(rows[-1])] = extra
    by_label: dict[tuple[str, bool], list[Row]] = {}
    for row in rows:
        by_label.setdefault((row.label, row.sampled), []).append(row)
    for same in by_label.values():
        if len(same) > 1:  # the label hides what tells them apart: name it
            for row, diff in zip(
                same, variant_labels([r.runs[0] for r in same], skip), strict=True
            ):
                row.label += f", {diff}" if diff else ""
    return sorted(rows, key=lambda r: (extras[id(r)], order(r.config), r.sampled))


def mean_sd(values: Iterable[float], scale: float = 1.0, nd: int = 2) -> str:
    v = scale * np.asarray(list(values), dtype=float)
    return f"{v.mean():.{nd}f} ± {v.std():.{nd}f}"


def markdown(
    rows: Sequence[Row],
    header: Sequence[str],
    one: Callable[[dict], list[str]],
    many: Callable[[list[dict]], list[str]],
) -> str:
    """The table: a line per row; ``one(record)`` the cells of a run, ``many(records)`` those
    of a sampled row (mean ± sd over its runs that did not fail); a failed run says why."""
    n = len(header)
    lines = ["| run | " + " | ".join(header) + " |", "|---" * (n + 1) + "|"]
    for row in rows:
        if row.sampled:
            ok = row.ok
            name = f"{row.label}, sampled ({len(ok)} of {len(row.runs)} runs, mean ± sd)"
            if not ok:
                why = row.runs[0].record["failure"]
                lines.append(f"| {name} | all failed: {why} |" + " |" * (n - 1))
                continue
            lines.append(f"| {name} | " + " | ".join(many(ok)) + " |")
        elif row.runs[0].record["failure"]:
            lines.append(
                f"| {row.label} | failed: {row.runs[0].record['failure']} |" + " |" * (n - 1)
            )
        else:
            lines.append(f"| {row.label} | " + " | ".join(one(row.runs[0].record)) + " |")
    return "\n".join(lines) + "\n"


def summary(
    rows: Sequence[Row],
    drop: Sequence[str],
    table: str,
    series: Callable[[dict], dict],
) -> dict:
    """``summary.json``'s content: every row with every run (its folder, overrides, config,
    its record less the time series named in ``drop``, and ``series(record)``: what of them
    to keep, e.g. every 10th sample), the table."""
    return {
        "rows": [
            {
                "label": row.label,
                "sampled": row.sampled,
                "n_runs": len(row.runs),
                "n_failed": len(row.runs) - len(row.ok),
                "runs": [
                    {
                        "folder": r.folder.name,
                        "overrides": list(r.overrides),
                        "config": r.config,
                        "result": {k: v for k, v in r.record.items() if k not in drop},
                        "series": series(r.record),
                    }
                    for r in row.runs
                ],
            }
            for row in rows
        ],
        "markdown": table,
    }


def series(r: dict, every10: Sequence[str], kept: Sequence[str] = ()) -> dict:
    """What ``summary.json`` keeps of a run's time series: ``times`` and every entry
    ``{name: (N,)}`` of ``every10`` every 10th tick, the shares and ``kept`` whole."""
    if r["failure"]:
        return {}
    out = {"times": r["times"][::10], "share_times": r["share_times"], "shares": r["shares"]}
    out.update({k: {h: v[::10] for h, v in r[k].items()} for k in every10})
    return out | {k: r[k] for k in kept}


def write_text(path: Path, text: str) -> Path:
    with atomic_open(path, "w") as f:
        f.write(text)
    return path


class Table(ABC):
    """What a V-B experiment's report is made of (:func:`experiment` builds the report):
    the class attributes and methods an experiment's subclass supplies."""

    shown: tuple[str, ...]  # dotted config keys the label shows (the rest: key=value)
    header: tuple[str, ...]  # the table's columns after "run"
    drop: tuple[str, ...]  # record entries left out of summary.json's results (series)
    every10: tuple[str, ...]  # of those, {name: series} entries summary.json keeps every 10th
    #                           tick of (with times; share_times and shares are kept whole)
    kept: tuple[str, ...] = ()  # and those it keeps whole
    summary_version = 3

    @abstractmethod
    def title(self, cfg: DictConfig) -> str:
        """The .md file's heading (markdown), from the base config."""

    @abstractmethod
    def label(self, config: dict) -> str:
        """A row's name from its config."""

    @abstractmethod
    def order(self, config: dict) -> tuple:
        """The rows' order, from their configs."""

    @abstractmethod
    def one(self, r: dict) -> list[str]:
        """A run's cells in the table."""

    @abstractmethod
    def many(self, rs: list[dict]) -> list[str]:
        """A sampled row's cells (mean ± sd over its runs that did not fail)."""

    @abstractmethod
    def metrics(self, r: dict) -> str:
        """A finished cell's progress line."""

    @abstractmethod
    def figures(self, cfg: DictConfig, det: list[Row], base: list[Row], out: Path) -> list[Path]:
        """The figures from the deterministic rows that ran (``det``) and those of them with
        the base config's solver (``base``)."""


def experiment(
    name: str,
    schema: type,
    check_fn: Callable[[DictConfig], None],
    run_fn: Callable[[DictConfig], dict],
    table: Table,
    *,
    variants: Callable[[DictConfig, str], Iterable[Sequence[str]]] = lambda cfg, s: [()],
    extra: Callable[[DictConfig], Iterable[Sequence[str]]] = lambda cfg: (),
    not_in_key: tuple[str, ...] = (),
    doc: str = "",
    version: int = 1,
) -> Experiment:
    """The :class:`experiments._app.Experiment` of a V-B experiment: its cells
    (:func:`cells` after ``check_fn``), a cell's run (``run_fn``), the progress line and the
    report (``<out>/<name>.md``, ``summary.json``, the figures) from ``table``."""
    keys = (*NOT_IN_KEY, *not_in_key)

    def cells_fn(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
        check_fn(cfg)
        return cells(cfg, variants, extra(cfg))

    def report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
        rows = group_rows(runs, keys, table.label, table.shown, table.order)
        text = markdown(rows, table.header, table.one, table.many)
        out = Path(out)
        doc_ = summary(rows, table.drop, text, lambda r: series(r, table.every10, table.kept))
        kind = f"wbc.experiments.{name}.summary"
        written = [save_json(out / "summary.json", doc_, kind=kind, version=table.summary_version)]
        written.append(write_text(out / f"{name}.md", table.title(cfg) + text))
        det = [row for row in rows if row.ok and not row.sampled]
        if det:
            base = [row for row in det if row.config["solver"]["name"] == cfg.solver.name]
            written += table.figures(cfg, det, base or det, out)
        print("\n" + text)
        return [Path(p) for p in written]

    return Experiment(
        name=name,
        schema=schema,
        cells=cells_fn,
        run_cell=lambda cfg, folder: run_fn(cfg),
        report=report,
        describe=lambda run: describe(run, table.label, table.metrics),
        version=version,
        not_in_key=keys,
        doc=doc,
    )


# --------------------------------------------------------------------------------- figures

MARKERS = "osD^vP*Xh<>p"
LINESTYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (8, 3)))


def styles(
    rows: Sequence[Row], solver: Callable[[Row], str], variant: Callable[[Row], str]
) -> dict:
    """A matplotlib style per row label: the solver gives the colour and the marker, the
    variant (priorities, task order, limits) the line style (with one solver, the variant
    the colour and marker too); rows that share both (another
    seed, another option) a darker shade; markers are offset along the line so that rows
    drawn on top of each other (``qp`` on ``bayesian``) all stay visible."""
    import matplotlib.colors as mcolors

    solvers = list(dict.fromkeys(solver(r) for r in rows))
    variants = list(dict.fromkeys(variant(r) for r in rows))
    if len(solvers) == 1:  # one solver: the variants get the colours (and markers)
        solver, solvers = variant, variants
    palette = [mcolors.to_rgb(f"C{i}") for i in range(10)]
    seen: dict[tuple[str, str], int] = {}
    out = {}
    for i, row in enumerate(rows):
        s, v = solver(row), variant(row)
        k = seen.get((s, v), 0)
        seen[(s, v)] = k + 1
        base = np.array(palette[solvers.index(s) % len(palette)])
        color = tuple(base * (0.65**k))
        out[row.label] = {
            "color": color,
            "ls": LINESTYLES[variants.index(v) % len(LINESTYLES)],
            "marker": MARKERS[solvers.index(s) % len(MARKERS)],
            "markevery": (0.03 + 0.9 * (i / max(len(rows), 1)) / 10, 0.1),
            "ms": 5,
            "lw": 1.6,
        }
    return out


def replay(plant, record: dict):
    """A record's joint path ``q`` (N, n) at its ``times`` (N,) [s] as a
    :class:`wbc.control.Rollout` for :func:`wbc.viz.render_rollout` (velocities,
    accelerations and torques zero: a rendering needs only the positions)."""
    from wbc.control import Rollout

    q, t = np.asarray(record["q"], dtype=float), np.asarray(record["times"], dtype=float)
    z = np.zeros_like(q)
    dt = float(t[1] - t[0]) if t.shape[0] > 1 else 0.0
    return Rollout(times=t, q=q, qd=z, qdd=z, tau=z, joint_names=plant.joint_names, dt=dt)


def _marked_plant(robot, n: int, size: float, cross: bool):
    """The robot's plant with ``n`` markers (a mocap body each, drawn, no contacts; placed
    by :func:`_place`): spheres of radius ``size`` [m], or cross-hairs of half-width
    ``size`` in the world x-y plane."""
    import mujoco

    spec = robot.mj_spec()
    spec.compiler.discardvisual = False  # it would drop the markers (no contacts)
    bars = ([size, 0.004, 0.001], [0.004, size, 0.001]) if cross else [[size] * 3]
    kind = mujoco.mjtGeom.mjGEOM_BOX if cross else mujoco.mjtGeom.mjGEOM_SPHERE
    for j in range(n):
        body = spec.worldbody.add_body(name=f"vb_mark{j}", mocap=True)
        for part in bars:
            body.add_geom(type=kind, size=part, contype=0, conaffinity=0)
    plant = robot.plant(spec=spec)
    ids = [
        mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, f"vb_mark{j}") for j in range(n)
    ]
    return plant, ids


def _place(plant, bodies: Sequence[int], marks) -> None:
    """Put each marker ``(position (3,) [m], rgba (4,))`` of ``marks`` on its body: the next
    ``plant.reset`` (as :func:`wbc.viz.render_rollout` does per frame) moves it there."""
    m = plant.model
    for bid, (p, rgba) in zip(bodies, marks, strict=True):
        m.body_pos[bid] = p
        m.geom_rgba[m.geom_bodyid == bid] = rgba


Marks = Callable[[float], list[tuple[Sequence[float], Sequence[float]]]]


def _render(plant, bodies, record: dict, times, camera, markers: Marks, size) -> list:
    """Frames (H, W, 3) uint8 of a record's joint path at ``times`` [s]
    (:func:`wbc.viz.render_rollout`), the camera and the markers of each time."""
    from wbc.viz import render_rollout

    roll = replay(plant, record)
    w, h = size
    out = []
    for t in times:
        _place(plant, bodies, markers(float(t)))
        cam = camera(float(t))
        out.append(render_rollout(plant, roll, [t], camera=cam, width=w, height=h)[0])
    return out


def render_frames(
    robot,
    rows: Sequence[Row],
    times: Sequence[float],
    path: Path,
    *,
    camera: Callable[[float], Any],
    markers: Marks,
    marker_size: float = 0.02,
    cross: bool = False,
    size: tuple[int, int] = (300, 250),
    title: str = "",
) -> Path:
    """MuJoCo renderings of several rows side by side (:func:`wbc.viz.render_rollout`,
    :func:`wbc.viz.frames_grid`): a row of the figure per report row (its first run's joint
    path ``record["q"]``), a column per time [s]. ``camera(t)``: the camera at time ``t``
    (a :class:`wbc.viz.Camera`, or a camera name of the model); ``markers(t)``: markers
    ``(position [m], rgba)`` drawn at time ``t`` (targets, a primitive's mean), spheres of
    radius ``marker_size`` [m] or, with ``cross``, cross-hairs of that half-width."""
    from wbc.viz import frames_grid

    plant, bodies = _marked_plant(robot, len(markers(float(times[0]))), marker_size, cross)
    grid = {}
    for row in rows:
        frames = _render(plant, bodies, row.runs[0].record, times, camera, markers, size)
        grid[textwrap.fill(row.label, 24)] = frames
    plant.close()
    titles = [f"t = {t:.2f} s" for t in times]
    return frames_grid(grid, path, titles=titles, suptitle=title or None, cell_width=3.0)


def _slug(text: str) -> str:
    return re.sub(r"[^\w.=+-]+", "_", text).strip("_")


def videos(
    robot,
    rows: Sequence[Row],
    folder: Path,
    *,
    camera: Any,
    markers: list[tuple[Sequence[float], Sequence[float]]],
    marker_size: float = 0.02,
    fps: float = 10.0,
    size: tuple[int, int] = (320, 240),
) -> list[Path]:
    """An MP4 per row (:func:`wbc.viz.save_video`), ``<folder>/<row label>.mp4``: its first
    run's joint path at ``fps`` frames per simulated second (:func:`wbc.viz.render_rollout`),
    from ``camera`` (a :class:`wbc.viz.Camera` or a camera name), the ``markers``
    ``(position [m], rgba)`` drawn as spheres of radius ``marker_size`` [m]."""
    from wbc.viz import render_rollout, save_video

    plant, bodies = _marked_plant(robot, len(markers), marker_size, False)
    _place(plant, bodies, markers)
    w, h = size
    out = []
    for row in rows:
        roll = replay(plant, row.runs[0].record)
        frames = render_rollout(plant, roll, fps=fps, camera=camera, width=w, height=h)
        out.append(save_video(frames, Path(folder) / f"{_slug(row.label)}.mp4", fps=fps))
    plant.close()
    return out
