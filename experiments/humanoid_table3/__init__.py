"""Paper Table III on the standing humanoid: adapting a primitive library to an obstacle by
prioritisation, with the floating base, the feet in contact and balance.

The iCub stands on the floor (``icub_standing``) before the V-D table. Three library
primitives of the right palm (``bottle``, ``peg``, ``button``: reach from the lowered arm
at the side to a target above an object in a 4 cm × 4 cm area in front of the chest), each
generalised over the area by conditioning on its target, were demonstrated without the
obstacle; a thin wall on the table stands in their way. One avoidance primitive,
demonstrated without the targets (precise over the wall, loose at its end), is combined
with each by prioritisation, without retraining (``scene.py``, ``library.py``, ``run.py``).

One cell = one primitive × method × reproduction (``rep``: the object is drawn from
``[seed, rep]``). Methods: ``before`` (the library primitive alone, ``bayesian``) and each
registered solver with both primitives (``bayesian``, ``qp``, ``hqp``, ``nullspace``; the
order of the tasks for the strict ones: centre of mass, avoidance, library, posture);
``damped`` is refused by the whole-body controller on a floating base and its row says so;
``placo`` (where PlaCo is installed) is the peer: PlaCo's DynamicsSolver
(``wbc.control.PlacoController``) on the same robot, contacts and plant, the two primitives'
mean paths as palm targets with hand-set weights (``placo.*``). The priority ablation: each
method of ``ablation_methods`` (``bayesian``) also runs with each of ``ablations``
(``priority=time_average|equal|literal``, :func:`wbc.promp.ablate_priorities` on the two
ProMP tasks; same scene, objects and metrics), one row each beside the learned one.
docs/results.md has the tables.
Writes ``<out>/summary.json``, ``humanoid_table3.md`` and ``humanoid_table3.png`` (the palm
paths seen from the side and from above, the wall drawn).

    python -m experiments humanoid_table3                       # every cell, the report
    python -m experiments humanoid_table3 n_reproductions=3     # fewer per cell
    python -m experiments humanoid_table3 primitives=[peg] methods=[before,bayesian]
    python -m experiments humanoid_table3 methods=[bayesian]    # learned + the ablations
    python -m experiments humanoid_table3 methods=[bayesian] ablations=[]  # learned only
    python -m experiments humanoid_table3 cell primitive=peg method=qp solver=qp rep=0
    python -m experiments humanoid_table3 report
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from experiments._app import Experiment, ExperimentConfig, Run, SolverConfig, variant_labels


@dataclass
class LibraryConfig:
    """The demonstrations and ProMPs of the four primitives (``library.py``)."""

    seed: int = 0  # primitive i is demonstrated from the generator [seed, i]
    n_demos: int = 10  # demonstrations per primitive
    n_basis: int = 12  # Gaussian basis functions per dimension


@dataclass
class ContactsConfig:
    """The eight sole corners as point contacts (``ContactSet.from_robot``)."""

    mu: float = 0.8  # friction coefficient of the linearised cones
    kp: float = 100.0  # [1/s^2] stabilisation of the contact rows
    kd: float = 20.0  # [1/s]


@dataclass
class BalanceConfig:
    """The standing tasks (as examples/standing_humanoid.py)."""

    com_kp: float = 100.0  # [1/s^2] centre of mass held where it starts
    com_cov: float = 1.0e-2  # [(m/s^2)^2]
    posture_kp: float = 100.0  # [1/s^2] legs, torso and left arm held at the start posture
    posture_cov: float = 1.0  # [(rad/s^2)^2] weak


@dataclass
class PriorConfig:
    """DefaultPrior N(-kd qd, sigma^2 I) over all nv accelerations."""

    kd: float = 0.0  # [1/s]
    sigma: float = 10.0  # [rad/s^2]


@dataclass
class PlacoConfig:
    """The peer (method ``placo``): PlaCo's DynamicsSolver, soft tasks with weights set by
    hand. The centre of mass and the posture get the precisions (1 / cov) of the other
    methods' tasks; the two palm targets (the primitives' mean paths) one weight each, equal
    by default: PlaCo has no time-varying priority, so one constant ratio is all a user can
    set (a ratio is one override, e.g. placo.avoidance=1000; each its own row)."""

    com: float = 100.0  # = 1 / balance.com_cov
    posture: float = 1.0  # = 1 / balance.posture_cov (every actuated joint: PlaCo's posture)
    avoidance: float = 100.0  # the avoidance primitive's mean path
    library: float = 100.0  # the conditioned library primitive's mean path
    kp: float = 100.0  # [1/s^2] of the two palm tasks (kd critical)


@dataclass
class HumanoidTable3Config(ExperimentConfig):
    defaults: list = field(default_factory=lambda: ["_self_", {"solver": "bayesian"}])
    solver: SolverConfig = field(default_factory=SolverConfig)  # set per cell by `method`
    primitives: list[str] = field(default_factory=lambda: ["bottle", "peg", "button"])
    methods: list[str] = field(default_factory=list)  # empty: before + every solver
    # the priority ablations (priority=...), each a row of every method of ablation_methods
    # that is also in methods (the learned priorities are that method's main row)
    ablations: list[str] = field(default_factory=lambda: ["time_average", "equal", "literal"])
    # the methods run with each of ablations (placo has no ProMP priorities: refused)
    ablation_methods: list[str] = field(default_factory=lambda: ["bayesian"])
    n_reproductions: int = 10  # per primitive and method
    # the report's MuJoCo frames (frames_bottle.png) and videos (videos/) of rep 0 of each
    # method, priority learned
    media: bool = True
    dt: float = 0.004  # [s] control step
    settle: float = 0.2  # [s] simulated after the primitives end, before the final error
    condition_cov: float = 1.0e-6  # [m^2] noise of the conditioning on the target (1 mm sd)
    robust: bool = True  # the ProMP controllers' robust tracking (paper Sec. III-D)
    # the priorities of the two ProMP tasks (avoidance, library; the centre of mass and the
    # posture keep theirs): learned (the controllers' own, time-varying, from the
    # demonstrated spread) | time_average | equal | literal (Sigma_u/dt):
    # wbc.promp.PRIORITY_ABLATIONS, applied by wbc.promp.ablate_priorities
    priority: str = "learned"
    fall_drop: float = 0.10  # [m] a fall: the base this far below its start height (or any
    #                          body but the soles touching the floor or the table)
    library: LibraryConfig = field(default_factory=LibraryConfig)
    contacts: ContactsConfig = field(default_factory=ContactsConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    prior: PriorConfig = field(default_factory=PriorConfig)
    placo: PlacoConfig = field(default_factory=PlacoConfig)
    nullspace_rcond: float = 1.0e-5  # the nullspace solver's rank threshold here (its default
    #   1e-12 keeps the rounding-level remainder of the library task in the null space of the
    #   avoidance task, same frame and rows, and amplifies it: MuJoCo unstable at 0.64 s;
    #   1e-8: torques 23x their limits, the hand on the table; 1e-5: stable)
    # one cell (set by `cells`)
    primitive: str = "bottle"
    method: str = "bayesian"  # before | a solver name (its solver group is chosen with it)
    rep: int = 0  # which reproduction: the object is drawn from [seed, rep]


#: The keys a cell is named by (its row in the table: primitive, method, priority; rep
#: within it).
CELL_KEYS = ("primitive", "method", "priority", "rep")
#: Keys that say which cells were asked for, not how one was made (not in a cell's key):
#: never a variant label.
NOT_IN_KEY = ("n_reproductions", "primitives", "methods", "ablations", "ablation_methods", "media")
#: The primitive whose reproductions the report renders (media).
MEDIA_PRIMITIVE = "bottle"
#: A method the whole-body controller refuses is one cell per primitive, not one per rep.
REFUSED_ONCE = ("damped",)


def methods_of(cfg: DictConfig) -> list[str]:
    from experiments.humanoid_table3 import run

    return list(cfg.methods) or list(run.methods_available())


def cells(cfg: DictConfig, done: list[Run]) -> list[list[str]]:
    from experiments.humanoid_table3 import run

    run.check_config(cfg)
    out = []
    for prim in cfg.primitives:
        for method in methods_of(cfg):
            # before: the library alone under bayesian; placo uses no wbc solver (the base
            # config's stays in its key, unused)
            solver = {run.BEFORE: ["solver=bayesian"], run.PLACO: []}.get(
                method, [f"solver={method}"]
            )
            reps = 1 if method in REFUSED_ONCE else cfg.n_reproductions
            for rep in range(reps):
                out.append([f"primitive={prim}", f"method={method}", *solver, f"rep={rep}"])
            if method in cfg.ablation_methods:  # the priority ablation's rows
                for a in cfg.ablations:
                    for rep in range(reps):
                        out.append(
                            [
                                f"primitive={prim}",
                                f"method={method}",
                                *solver,
                                f"priority={a}",
                                f"rep={rep}",
                            ]
                        )
    return out


def prepare(cfg: DictConfig) -> None:
    """Learn the library once (atomically, in ``<out>/library``) before the cells load it."""
    from experiments.humanoid_table3 import library

    lib = cfg.library
    folder = library.folder_of(cfg.out, lib.seed, lib.n_demos, lib.n_basis)
    library.build_library(folder, n_demos=lib.n_demos, n_basis=lib.n_basis, seed=lib.seed)


def run_cell(cfg: DictConfig, folder: Path) -> dict:
    from experiments.humanoid_table3 import run

    return run.reproduce(cfg)


def make_report(cfg: DictConfig, runs: list[Run], out: Path) -> list[Path]:
    from experiments.humanoid_table3 import report as rep

    by_method: dict[str, list[Run]] = {}
    for r in runs:
        by_method.setdefault(r.config["method"], []).append(r)
    groups: dict[tuple[str, str, str | None], list[dict]] = {}
    for method, rs in by_method.items():
        # what sets a run apart from the others of its method (seed, backend, λ, ...)
        for r, label in zip(rs, variant_labels(rs, CELL_KEYS + NOT_IN_KEY)):
            name = f"{method} ({label})" if label else method
            key = (r.config["primitive"], name, r.record.get("priority"))
            groups.setdefault(key, []).append(r.record)
    base = OmegaConf.to_container(cfg, resolve=True)
    summary = rep.write(out, groups, {"base": base})
    print("\n" + summary["markdown"])
    written = [
        out / "summary.json",
        out / "humanoid_table3.md",
        out / "humanoid_table3.png",
        *([out / rep.ABLATION_FIGURE] if summary["ablation_markdown"] else []),
    ]
    if cfg.media:
        from experiments.humanoid_table3 import media, run

        shown = {
            name: min(recs, key=lambda r: r["rep"])
            for (prim, name, priority), recs in groups.items()
            if prim == MEDIA_PRIMITIVE
            and priority in (None, "learned")
            and any("q_path" in r for r in recs)
        }
        order = list(run.methods_available())  # before, the solvers as registered, placo

        def rank(name: str) -> tuple[int, str]:
            head = name.split()[0]
            return (order.index(head) if head in order else len(order), name)

        shown = {k: shown[k] for k in sorted(shown, key=rank) if "q_path" in shown[k]}
        written += media.write_media(run.robot_of(run.ROBOT), shown, MEDIA_PRIMITIVE, out)
    return written


def describe(r: Run) -> str:
    c, rec = r.config, r.record
    status = (rec["refused"] or rec["failure"])[:100] or (
        f"contact={rec['contact']!s:5s} error={rec['final_error_cm']:6.2f} cm "
        f"fell={rec['fell']!s:5s} cone={100 * rec['cone_violation_fraction']:4.1f}%"
    )
    method = c["method"] + (
        "" if c.get("priority", "learned") == "learned" else f"/{c['priority']}"
    )
    return f"{c['primitive']:6s} {method:22s} rep {c['rep']:2d}  {status}"


EXPERIMENT = Experiment(
    name="humanoid_table3",
    schema=HumanoidTable3Config,
    cells=cells,
    run_cell=run_cell,
    report=make_report,
    describe=describe,
    prepare=prepare,
    version=2,  # 2: the priority (ablation) in the config and the record
    not_in_key=NOT_IN_KEY,
    doc=__doc__,
)
