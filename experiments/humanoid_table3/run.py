"""One reproduction of the humanoid Table III: a primitive, a method, one object, in MuJoCo.

The object is drawn in the area from ``[seed, rep]`` (every method sees the same objects);
the library primitive is conditioned on the object's target at its end; the wall stands in
the scene; the standing iCub is simulated under torque control by a
:class:`wbc.control.WholeBodyController` (decision variable ``(q̈, f)``, the eight sole
corners as point contacts with friction pyramids, the floating-base dynamics and contact
rows as equalities). The tasks, by priority (the order matters to ``hqp`` and
``nullspace`` only):

1. ``com``: the centre of mass held where it is at the start (PD, cov ``balance.com_cov``);
2. ``avoidance`` (adapted methods only): the avoidance primitive's ProMP controller on the
   palm (robust tracking, paper Sec. III-D), *above* the library primitive;
3. ``library``: the conditioned library primitive's ProMP controller on the same palm;
4. ``posture``: the start posture of the legs, torso and left arm (weak).

``priority`` ablates the priorities of the two ProMP tasks (``avoidance`` and ``library``;
the centre of mass and the posture keep theirs), as the Panda Table III does
(:func:`wbc.promp.ablate_priorities`): ``learned`` (the controllers' own, time-varying, from
the demonstrated spread), ``time_average`` (each one's own averaged over time),
``equal`` (``c I`` for both, ``c`` the mean of the learned ones' ``tr / 3``) or ``literal``
(``Σ_u / dt``). The gains, the conditioning and the robust tracking are unchanged.

The prior is ``DefaultPrior`` ``N(−kd q̇, σ² I)``. ``before`` is the library primitive alone
(no avoidance task) under ``bayesian``; the adapted methods add the avoidance primitive and
differ only in the solver. ``damped`` cannot control a floating base: the controller refuses
it with a typed error, recorded as the cell's ``refused`` (its message says why). ``placo``
replaces the controller by :func:`build_placo` (PlaCo's soft tasks, the same order and
targets, the primitives' mean paths). A solver failure or an unstable simulation ends the
reproduction and is recorded as its ``failure`` (not scored).
"""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.humanoid_table3 import library, scene
from wbc.control import WholeBodyController, simulate
from wbc.errors import InvalidInputError, UnknownNameError, WbcError
from wbc.promp import PRIORITY_ABLATIONS, ProMP, ProMPController, ablate_priorities
from wbc.robots import ContactSet, get_robot
from wbc.solvers import available_solvers
from wbc.tasks import ComAttractor, DefaultPrior, FrameProMPTask, Posture

ROBOT = "icub_standing"
SOLES = ("l_sole", "r_sole")
BEFORE = "before"
PLACO = "placo"
PATH_STRIDE = 10  # keep every 10th tick of the palm path in the record
#: The values of ``priority`` (and of the entries of ``ablations``).
PRIORITIES = tuple(PRIORITY_ABLATIONS)
LEARNED = "learned"


def _placo_installed() -> bool:
    try:
        import placo  # noqa: F401
    except ImportError:
        return False
    return True


def methods_available() -> tuple[str, ...]:
    """``before``, every registered solver (``damped`` included: its row says why it is
    refused) and ``placo`` where PlaCo is installed."""
    return (BEFORE, *available_solvers(), *((PLACO,) if _placo_installed() else ()))


def check_config(cfg: DictConfig) -> None:
    """The domain checks the schema cannot express (typed errors naming the key)."""
    if cfg.primitive not in scene.PRIMITIVES:
        raise UnknownNameError("primitive", str(cfg.primitive), scene.PRIMITIVES)
    for p in cfg.primitives:
        if p not in scene.PRIMITIVES:
            raise UnknownNameError("primitives", str(p), scene.PRIMITIVES)
    allowed = methods_available()
    for m in (*cfg.methods, cfg.method):
        if m not in allowed:
            raise UnknownNameError("methods" if m != cfg.method else "method", str(m), allowed)
    for key, values in (("priority", [cfg.priority]), ("ablations", cfg.ablations)):
        for v in values:
            if v not in PRIORITIES:
                raise UnknownNameError(key, str(v), PRIORITIES)
    for m in cfg.ablation_methods:
        if m not in allowed or m == PLACO:
            raise UnknownNameError(
                "ablation_methods",
                str(m),
                [a for a in allowed if a != PLACO],
                "a method with ProMP tasks (placo has hand-set weights, no ProMP priorities)",
            )
    if cfg.method == PLACO and cfg.priority != LEARNED:
        raise InvalidInputError(
            "priority", "placo has hand-set weights, no ProMP priorities to ablate"
        )
    if cfg.method not in (BEFORE, PLACO) and cfg.solver.name != cfg.method:
        raise InvalidInputError(
            "solver", f"method {cfg.method!r} runs solver={cfg.method}, got {cfg.solver.name!r}"
        )
    for key in ("n_reproductions", "library.n_demos", "library.n_basis"):
        if OmegaConf.select(cfg, key) < 1:
            raise InvalidInputError(
                key, f"expected a positive integer, got {OmegaConf.select(cfg, key)}"
            )
    if cfg.rep < 0:
        raise InvalidInputError("rep", f"expected a reproduction index >= 0, got {cfg.rep}")
    for key in (
        "dt",
        "condition_cov",
        "fall_drop",
        "nullspace_rcond",
        "prior.sigma",
        "balance.com_cov",
    ):
        if not OmegaConf.select(cfg, key) > 0:
            raise InvalidInputError(
                key, f"expected a positive value, got {OmegaConf.select(cfg, key)}"
            )


@lru_cache(maxsize=2)
def robot_of(name: str = ROBOT):
    return get_robot(name)


@lru_cache(maxsize=4)
def _library(folder: str, n_demos: int, n_basis: int, seed: int) -> dict[str, ProMP]:
    from pathlib import Path

    return library.load_library(Path(folder), n_demos=n_demos, n_basis=n_basis, seed=seed)


def library_of(cfg: DictConfig) -> dict[str, ProMP]:
    lib = cfg.library
    folder = library.folder_of(cfg.out, lib.seed, lib.n_demos, lib.n_basis)
    return _library(str(folder), int(lib.n_demos), int(lib.n_basis), int(lib.seed))


def conditioned(cfg: DictConfig, prims: dict[str, ProMP]) -> tuple[np.ndarray, np.ndarray, ProMP]:
    """Reproduction ``rep``'s object (x, y) [m], target (3,) [m] and the library primitive
    conditioned on reaching that target at its end (noise ``condition_cov`` [m²])."""
    obj = scene.sample_object(np.random.default_rng([int(cfg.seed), int(cfg.rep)]))
    goal = scene.target(cfg.primitive, obj)
    lib = prims[cfg.primitive]
    return obj, goal, lib.condition(lib.duration, goal, cov=float(cfg.condition_cov) * np.eye(3))


def task_controllers(cfg: DictConfig, lib: ProMP, avoid: ProMP | None) -> dict:
    """The ProMP controllers of the palm tasks, ``{"avoidance": …, "library": …}``
    (``avoidance`` only with ``avoid``), with the cell's ``priority`` ablation applied to
    them together (:func:`wbc.promp.ablate_priorities`)."""
    pms = {} if avoid is None else {"avoidance": avoid}
    pms["library"] = lib
    ctrls = [ProMPController(pm, float(cfg.dt), robust=bool(cfg.robust)) for pm in pms.values()]
    if cfg.priority != LEARNED:
        ctrls = ablate_priorities(ctrls, str(cfg.priority))
    return dict(zip(pms, ctrls))


def build_controller(cfg: DictConfig, robot, q0: np.ndarray, lib: ProMP, avoid: ProMP | None):
    """The whole-body controller of one reproduction (module docstring); raises the
    controller's InvalidInputError for a solver it refuses (``damped``)."""
    model = robot.model
    dt = float(cfg.dt)
    model.update(q0, np.zeros(model.nv))
    c = cfg.contacts
    contacts = ContactSet.from_robot(robot, SOLES, mu=c.mu, kp=c.kp, kd=c.kd)
    b = cfg.balance
    joints = [j for j in model.actuated_joint_names if j not in scene.RIGHT_ARM]
    ref = q0[7:][[model.actuated_joint_names.index(j) for j in joints]]
    tasks = [ComAttractor("com", model.com(), kp=b.com_kp, cov=b.com_cov)]
    for name, ctrl in task_controllers(cfg, lib, avoid).items():  # avoidance above library
        tasks.append(FrameProMPTask(name, scene.EE_FRAME, ctrl))
    tasks.append(Posture("posture", ref, kp=b.posture_kp, cov=b.posture_cov, joints=joints))
    prior = DefaultPrior(kd=cfg.prior.kd, sigma=cfg.prior.sigma)
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    if cfg.solver.name == "nullspace":
        options.setdefault("rcond", float(cfg.nullspace_rcond))
    return WholeBodyController(
        model,
        prior,
        tasks,
        str(cfg.solver.name),
        contacts=contacts,
        dt=dt,
        solver_options=options,
    )


def build_placo(cfg: DictConfig, robot, q0: np.ndarray, lib: ProMP, avoid: ProMP):
    """The peer: PlaCo's DynamicsSolver on the same robot, contacts and targets, the two
    primitives' *mean paths* as position targets of the palm with hand-set weights
    (``placo.*``), the centre of mass and the start posture as in the other methods."""
    from wbc.control import (
        PlacoComTask,
        PlacoController,
        PlacoPositionTask,
        PlacoPostureTask,
        promp_target,
    )

    model = robot.model
    model.update(q0, np.zeros(model.nv))
    c, w = cfg.contacts, cfg.placo
    contacts = ContactSet.from_robot(robot, SOLES, mu=c.mu, kp=c.kp, kd=c.kd)
    tasks = [
        PlacoComTask("com", model.com(), weight=w.com, kp=cfg.balance.com_kp),
        PlacoPositionTask(
            "avoidance", scene.EE_FRAME, promp_target(avoid), weight=w.avoidance, kp=w.kp
        ),
        PlacoPositionTask("library", scene.EE_FRAME, promp_target(lib), weight=w.library, kp=w.kp),
        PlacoPostureTask("posture", q0[7:], weight=w.posture, kp=cfg.balance.posture_kp),
    ]
    return PlacoController(robot, tasks, contacts=contacts, dt=float(cfg.dt))


def _scores(roll, q0: np.ndarray, fall_drop: float) -> dict:
    """Obstacle contact and falls from a rollout's contacts and base heights."""
    geoms, bodies = roll.contact_geoms, roll.contact_bodies
    hit = np.array([scene.OBSTACLE in g for g in geoms], dtype=bool)
    hit_ticks = sorted({int(k) for k in roll.contact_tick[hit]})
    env = []
    for k, (g1, g2), (b1, b2) in zip(roll.contact_tick, geoms, bodies):
        if g1 in scene.ENVIRONMENT and b2 not in scene.SUPPORT_BODIES:
            env.append((int(k), str(b2), str(g1)))
        elif g2 in scene.ENVIRONMENT and b1 not in scene.SUPPORT_BODIES:
            env.append((int(k), str(b1), str(g2)))
    drop = float(q0[2] - roll.q[:, 2].min())
    return {
        "contact": bool(hit_ticks),
        "contact_bodies": sorted(
            {str(b) for pair, h in zip(bodies, hit) if h for b in pair} - {"world"}
        ),
        "n_contact_ticks": len(hit_ticks),
        "first_contact_s": float(roll.times[hit_ticks[0]]) if hit_ticks else None,
        "base_drop_m": drop,
        "environment_contacts": sorted({(b, g) for _, b, g in env}),
        "fell": bool(drop > fall_drop or env),
    }


def reproduce(cfg: DictConfig) -> dict:
    """The record of one reproduction (cell): see the module docstring."""
    check_config(cfg)
    robot = robot_of(ROBOT)
    q0 = scene.start_posture(robot)
    prims = library_of(cfg)
    obj, goal, lib = conditioned(cfg, prims)
    adapt = cfg.method != BEFORE
    avoid = prims[library.AVOIDANCE] if adapt else None
    record = {
        "primitive": str(cfg.primitive),
        "method": str(cfg.method),
        "solver": PLACO if cfg.method == PLACO else str(cfg.solver.name),
        # the ProMP tasks' priorities; placo has none (hand-set weights)
        "priority": None if cfg.method == PLACO else str(cfg.priority),
        "seed": int(cfg.seed),
        "rep": int(cfg.rep),
        "object": obj,
        "target": goal,
        "refused": "",
        "failure": "",
    }
    try:
        if cfg.method == PLACO:
            ctrl = build_placo(cfg, robot, q0, lib, avoid)
        else:
            ctrl = build_controller(cfg, robot, q0, lib, avoid)
    except InvalidInputError as exc:
        if exc.param != "solver":
            raise
        return {**record, "refused": f"{type(exc).__name__}: {exc}"}
    duration = lib.duration if avoid is None else min(lib.duration, avoid.duration)
    duration += float(cfg.settle)
    spec = scene.build_spec(robot, obstacle=True, primitive=cfg.primitive, obj=obj)
    plant = robot.plant(dt=float(cfg.dt), spec=spec)
    plant.reset(q0)
    t0 = time.perf_counter()
    try:
        roll = simulate(plant, ctrl, duration)
    except WbcError as exc:  # a solver that fails, a simulation that blows up: recorded
        return {
            **record,
            "failure": f"{type(exc).__name__}: {exc}"[:500],
            "wall_time_s": time.perf_counter() - t0,
        }
    path = roll.task_positions["library"]  # (N, 3) palm positions [m]
    n = roll.n_ticks
    return {
        **record,
        **_scores(roll, q0, float(cfg.fall_drop)),
        "final_position": path[-1],
        "final_error_cm": 100.0 * float(np.linalg.norm(path[-1] - goal)),
        "cone_violation_ticks": roll.n_cone_violations,
        "cone_violation_fraction": roll.n_cone_violations / n,
        **roll.limits_summary(),  # saturated_ticks, velocity_exceeded_ticks, peak ratios
        "ticks": n,
        "wall_time_s": time.perf_counter() - t0,
        "mean_solve_time_us": 1e6 * float(np.mean(roll.solve_time)),
        "path": path[::PATH_STRIDE],
        "com_path": roll.task_positions["com"][::PATH_STRIDE],
        "path_dt": PATH_STRIDE * float(cfg.dt),
        # rep 0: the configuration (floating base included) for the report's frames and
        # videos (media.py)
        **({"q_path": roll.q[::PATH_STRIDE]} if cfg.rep == 0 else {}),
    }
