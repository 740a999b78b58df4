"""One reproduction of the standing V-D: the right hand reaches an object, the left hand's
learned contact primitive puts it on the table, where it becomes a support contact.

The teacher demonstrates one arm at a time, in task space: 10 smooth paths per support
location for the left hand's contact point (:data:`~experiments.v_d.scene.
LEFT_CONTACT_FRAME`, from its home position over a via-point above the location, then down
onto the table, ``demos.press`` below its top), 10 per object for the right palm; their end
points scattered by ``demos.target_noise``. One ProMP per task
(:class:`~wbc.promp.ProMP`). A reproduction runs the whole-body controller
(:class:`~wbc.control.WholeBodyController`, ``x = (q̈, f)``) with the two hand ProMP tasks
(the combination was never demonstrated), a posture task and the feet's eight sole corners
as contacts. The left hand's contact point is a ninth contact, inactive until MuJoCo reports
the hand touching the table; then it is switched on (:meth:`WholeBodyController.set_active`)
and anchored where it touched. Without support the left arm has no task (it rests).

Metrics of a reproduction (:func:`reproduce`): a fall (the base more than ``fall_drop`` below
its standing height, or a body other than the soles and the supporting hand touching floor or
table), the hands' final errors, the hand's contact with the table at the end, the support
force through the hand (MuJoCo's, and the commanded one), the centre of mass's smallest
signed margin to the feet's support polygon and to the whole support polygon (feet and hand),
the ticks whose commanded forces leave the friction cones.
"""

from __future__ import annotations

import math

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.v_d import scene
from experiments.v_d.limits import LimitDamper, damper_limits
from wbc.control import WholeBodyController
from wbc.demonstrations import smooth_path
from wbc.errors import InvalidInputError, WbcError
from wbc.promp import DEFAULT_PRIORITY_GAINS, ProMP, ProMPController
from wbc.robots import ContactSet, PointContact, _icub_standing
from wbc.solvers import get_solver
from wbc.tasks import DefaultPrior, FrameProMPTask, OrientationAttractor, Posture

SAMPLE_RATE = 100.0  # [Hz] of the demonstrations
TRACE_STRIDE = 10  # keep every 10th tick of the traces in the record
FEET = tuple(f for s in _icub_standing.SOLES for f in _icub_standing.corner_frames(s))
HAND = tuple(scene.SUPPORT_POINTS)  # the left hand's candidate support points
#: The robot's joints of the upper body (perturbed at the start of a reproduction).
UPPER = ("torso", "shoulder", "elbow", "wrist")
#: The joints the posture task holds stiffly (``posture.leg_cov``).
STIFF = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle", "torso_yaw", "torso_roll", "wrist")
#: The left arm's posture without support [rad]: raised, the hand before the chest, clear of
#: the table when the torso leans (at home it would come down onto the table).
LEFT_REST = {"l_shoulder_pitch": -1.4, "l_shoulder_roll": 0.6, "l_elbow": 1.8}


def check(cfg: DictConfig) -> None:
    """Domain checks a schema cannot express (typed errors naming the key)."""
    scene.check_names(str(cfg.contact), str(cfg.object))
    if cfg.force_sigma < 0:
        raise InvalidInputError("force_sigma", f"expected >= 0 [N], got {cfg.force_sigma}")
    for key in ("dt", "duration_left", "duration_right", "settle", "fall_drop", "mu"):
        if not float(cfg[key]) > 0:
            raise InvalidInputError(key, f"expected a positive value, got {cfg[key]}")
    if cfg.limits.form not in ("damper", "one_step"):
        raise InvalidInputError(
            "limits.form", f"expected 'damper' or 'one_step', got {cfg.limits.form!r}"
        )
    if cfg.n_reproductions < 1:
        raise InvalidInputError("n_reproductions", f"expected >= 1, got {cfg.n_reproductions}")
    if cfg.rep < 0:
        raise InvalidInputError("rep", f"expected >= 0, got {cfg.rep}")


# ---------------------------------------------------------------------------- geometry


def convex_hull(points) -> np.ndarray:
    """Vertices (k, 2) of the convex hull of ``points`` (n, 2), counter-clockwise
    (Andrew's monotone chain; collinear points dropped)."""
    P = sorted(map(tuple, np.asarray(points, dtype=float)))
    if len(P) <= 2:
        return np.array(P)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in P:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(P):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(p, points) -> float:
    """Signed distance [m] of the point ``p`` (2,) to the convex hull of ``points`` (n, 2),
    n ≥ 3: positive inside (the distance to the nearest edge), negative outside (minus the
    distance to the hull)."""
    V = convex_hull(points)
    p = np.asarray(p, dtype=float)
    A, B = V, np.roll(V, -1, axis=0)
    E = B - A
    L = np.linalg.norm(E, axis=1)
    # inward normal of a counter-clockwise edge: (−e_y, e_x) / |e|
    inside = (E[:, 0] * (p[1] - A[:, 1]) - E[:, 1] * (p[0] - A[:, 0])) / L
    if np.all(inside >= 0.0):
        return float(inside.min())
    s = np.clip(np.einsum("ij,ij->i", p - A, E) / L**2, 0.0, 1.0)
    d = np.linalg.norm(A + s[:, None] * E - p, axis=1)
    return -float(d.min())


# ---------------------------------------------------------------------------- primitives


def demonstrations(cfg: DictConfig, which: str, name: str, start: np.ndarray) -> list:
    """``demos.n_demos`` single-arm task-space demonstrations ``(t (T,), x (T, 3))`` [s, m]:
    ``which`` = ``"left"`` (from ``start`` over a via-point ``demos.approach_height`` above the
    support location ``name`` at ``demos.approach_at`` of the duration, then down to
    ``demos.press`` below the table top) or ``"right"`` (from ``start`` over a raised mid-way
    via-point to the object ``name``). Seeded by ``(demos.seed, which, name)``."""
    d = cfg.demos
    left = which == "left"
    names = list(scene.CONTACTS if left else scene.OBJECTS)
    rng = np.random.default_rng([d.seed, int(left), names.index(name)])
    if left:
        target = scene.contact_location(name) - [0.0, 0.0, d.press]
        duration = cfg.duration_left
    else:
        target = scene.object_target(name)
        duration = cfg.duration_right
    out = []
    for _ in range(d.n_demos):
        T = duration * rng.uniform(0.95, 1.05)
        t = np.linspace(0.0, T, round(T * SAMPLE_RATE) + 1)
        home = start + rng.normal(0.0, d.start_noise, 3)
        goal = target + rng.normal(0.0, d.target_noise, 3)
        if left:
            via = goal + rng.normal(0.0, 0.5 * d.via_noise, 3)
            via[2] = goal[2] + d.approach_height
            t_via = d.approach_at * T
        else:
            via = 0.5 * (home + goal) + rng.normal(0.0, d.via_noise, 3)
            via[2] = max(home[2], goal[2]) + 0.03
            t_via = 0.5 * T
        x, _, _ = smooth_path([0.0, t_via, T], np.array([home, via, goal]), t)
        out.append((t, x))
    return out


def primitive(cfg: DictConfig, which: str, name: str, start: np.ndarray) -> ProMP:
    """The ProMP of one task, learned from :func:`demonstrations`."""
    return ProMP.fit(demonstrations(cfg, which, name, start), n_basis=cfg.demos.n_basis)


# ---------------------------------------------------------------------------- reproduction


def start_state(cfg: DictConfig, robot) -> np.ndarray:
    """``q_home`` with the upper body's joints perturbed by N(0, init_noise²), seeded by
    ``(seed, rep)``; the legs at home (the soles flat)."""
    model = robot.model
    rng = np.random.default_rng([cfg.seed, cfg.rep])
    q = robot.q_home.copy()
    names = model.actuated_joint_names
    upper = np.array([any(u in n for u in UPPER) for n in names])
    q[7:][upper] += rng.normal(0.0, cfg.init_noise, int(upper.sum()))
    return np.clip(q, model.q_min, model.q_max)


def controller(cfg: DictConfig, robot, q0: np.ndarray, state: dict | None = None):
    """``(controller, prims)``: the whole-body controller of a reproduction (the feet's eight
    corners active, the left hand's support point inactive), and its ProMPs by task. The
    left hand's task is active while ``state["touched"][0]`` is false (once the hand is
    down, the contact holds it)."""
    state = {"touched": [False]} if state is None else state
    model = robot.model
    model.update(q0, np.zeros(model.nv))
    dt = cfg.dt
    gains = tuple(cfg.priority_scale * np.asarray(DEFAULT_PRIORITY_GAINS))
    prims = {"right": primitive(cfg, "right", cfg.object, model.frame_position(scene.RIGHT))}
    tasks = [
        FrameProMPTask(
            "right",
            scene.RIGHT,
            ProMPController(prims["right"], dt, robust=cfg.robust, priority_gains=gains),
        )
    ]
    if cfg.support:
        start = model.frame_position(scene.LEFT_CONTACT_FRAME)
        prims["left"] = primitive(cfg, "left", cfg.contact, start)
        left = ProMPController(prims["left"], dt, robust=cfg.robust, priority_gains=gains)
        touched = state["touched"]
        tasks.insert(
            0,
            FrameProMPTask("left", scene.LEFT_CONTACT_FRAME, left, active=lambda t: not touched[0]),
        )
    if cfg.support:  # once down, the hand keeps the orientation it touched with
        grip = state.setdefault("grip", [np.eye(3)])
        tasks.append(
            OrientationAttractor(
                "hold",
                "l_hand",
                lambda t: grip[0],
                kp=cfg.hold.kp,
                cov=cfg.hold.cov,
                active=lambda t: touched[0],
            )
        )
    names = model.actuated_joint_names
    if cfg.support:
        stiff = STIFF + (("l_elbow",) if cfg.posture.stiff_left_elbow else ())
    else:
        stiff = STIFF + ("l_shoulder", "l_elbow", "l_wrist")
    if cfg.posture.free_hips:
        stiff = tuple(j for j in stiff if j != "hip_pitch")
    legs = np.array([any(j in n for j in stiff) for n in names])
    cov = np.where(legs, cfg.posture.leg_cov, cfg.posture.upper_cov)
    kp = np.where(legs, cfg.posture.kp, cfg.posture.upper_kp)
    q_ref = robot.q_home[7:].copy()
    if not cfg.support:  # the left arm is raised, clear of the table
        for name, value in LEFT_REST.items():
            q_ref[names.index(name)] = value
    tasks.append(Posture("posture", q_ref, kp=kp, cov=cov))
    if cfg.balance.on and (cfg.support or cfg.balance.unsupported):
        from experiments.v_d.balance import SupportBalance

        where = state.setdefault("support", [None])

        def polygon(m):
            pts = [m.frame_position(f)[:2] for f in FEET]
            if where[0] is not None:
                pts.append(m.frame_position(where[0])[:2])
            return np.array(pts)

        b = cfg.balance
        tasks.append(SupportBalance("balance", polygon, kp=b.kp, cov=b.cov, margin=b.margin))
    contacts = ContactSet(
        [PointContact(f, cfg.mu) for f in (*FEET, *HAND)],
        kp=cfg.contact_kp,
        kd=2.0 * math.sqrt(cfg.contact_kp),
    )
    options = OmegaConf.to_container(cfg.solver.options, resolve=True) or {}
    damper = cfg.joint_limits and cfg.limits.form == "damper"
    free = np.array([any(j in n for j in cfg.limits.free) for n in names])
    limits = None
    if damper and get_solver(cfg.solver.name, **options).supports_limits:
        nu = int(model.n_base)
        limits = damper_limits(
            model.nv + contacts.nf,
            nu,
            horizon=cfg.limits.horizon,
            margin=cfg.limits.margin,
            free=free,
        )
    elif damper and cfg.limits.soft:  # a solver without inequalities: the dampers as a task
        keep = np.flatnonzero(~free)
        tasks.append(
            LimitDamper(
                "limits",
                [names[i] for i in keep],
                np.asarray(model.q_min)[7:][keep],
                np.asarray(model.q_max)[7:][keep],
                np.asarray(model.qd_max)[6:][keep],
                dt=dt,
                horizon=cfg.limits.horizon,
                margin=cfg.limits.margin,
                cov=cfg.limits.soft_cov,
            )
        )
    ctrl = WholeBodyController(
        model,
        DefaultPrior(kd=cfg.prior.kd, sigma=cfg.prior.sigma),
        tasks,
        cfg.solver.name,
        contacts=contacts,
        dt=dt,
        active=FEET,
        solver_options=options,
        force_sigma=cfg.force_sigma if cfg.force_sigma > 0 else None,
        joint_limits=bool(cfg.joint_limits and not damper),
        limits=limits,
    )
    return ctrl, prims


def _touching(plant) -> list[tuple[str, str, np.ndarray]]:
    """``(robot body, "floor" | "table", force on the robot (3,) [N], position (3,) [m],
    environment geom)`` of every contact of the robot with the floor or the table (its pads
    included)."""
    out = []
    for c, (_, _, f) in zip(plant.contacts(), plant.contact_forces(), strict=True):
        e1, e2 = scene.environment(c.geom1), scene.environment(c.geom2)
        if e1 and not e2:
            out.append((c.body2, e1, f, c.position, c.geom1))  # f: world on robot
        elif e2 and not e1:
            out.append((c.body1, e2, -f, c.position, c.geom2))
    return out


def reproduce(cfg: DictConfig) -> dict:
    """Reproduction ``cfg.rep`` of the cell ``(contact, object, support, solver)``; returns
    its record (metrics, and traces every ``TRACE_STRIDE`` ticks)."""
    check(cfg)
    robot = scene.robot((str(cfg.contact),) if cfg.support else ())
    model = robot.model
    q0 = start_state(cfg, robot)
    state = {"touched": [False]}
    ctrl, prims = controller(cfg, robot, q0, state)
    plant = robot.plant(dt=cfg.dt)
    plant.reset(q0)
    dt = cfg.dt
    duration = max(p.duration for p in prims.values()) + cfg.settle
    N = round(duration / dt)
    z0 = float(q0[2])
    goal_r = scene.object_target(cfg.object)
    goal_l = scene.contact_location(cfg.contact) if cfg.support else None
    hand_i = [ctrl.contacts.frames.index(f) for f in HAND]
    allowed = {(b, "floor") for b in scene.SOLE_BODIES}  # (robot body, environment geom)
    if cfg.support:
        allowed.add((scene.HAND_BODY, "table"))
    fall, fall_reason, failure = None, "", ""
    switched_at = None
    support = None
    rows = []  # per tick: t, com x y, feet margin, support margin, hand force cmd, MuJoCo, ...
    cone = 0
    n_ticks = 0
    hand_contact = False
    stop_at = N
    k = 0
    for k in range(N):
        t = k * dt
        try:
            _, tau, sol = ctrl.step(t, plant.q, plant.qd)
        except WbcError as exc:
            failure = f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}"
            break
        n_ticks += 1
        cone += bool(sol.info["cone_violated"])
        com = model.com()
        feet = np.array([model.frame_position(f)[:2] for f in FEET])
        hand = model.frame_position(support or scene.LEFT_CONTACT_FRAME)
        m_feet = polygon_margin(com[:2], feet)
        m_all = polygon_margin(com[:2], np.vstack((feet, hand[:2]))) if hand_contact else m_feet
        f_cmd = float(sol.info["forces"][hand_i, 2].sum())
        try:
            plant.step(tau)
        except WbcError as exc:
            failure = f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}"
            break
        touching = _touching(plant)
        on_table = [(f, x) for b, g, f, x, _ in touching if b == scene.HAND_BODY and g == "table"]
        hand_contact = bool(on_table)
        f_hand = sum(float(f[2]) for f, _ in on_table)
        if cfg.support and switched_at is None and hand_contact:
            # the support contact: the candidate point nearest to where the hand touched
            # (the mean of MuJoCo's contact points)
            model.update(plant.q, plant.qd)
            where = np.mean([x for _, x in on_table], axis=0)
            d = [np.linalg.norm(model.frame_position(f) - where) for f in HAND]
            support = HAND[int(np.argmin(d))]
            state.setdefault("support", [None])[0] = support
            state["grip"][0] = model.frame_rotation("l_hand")
            ctrl.set_active((*FEET, support))
            state["touched"][0] = True
            switched_at = t + dt
        base_z = float(plant.q[2])
        if fall is None:
            others = sorted({f"{b}|{e}" for b, g, _, _, e in touching if (b, g) not in allowed})
            if z0 - base_z > cfg.fall_drop:
                fall, fall_reason = t + dt, f"base dropped {100 * (z0 - base_z):.1f} cm"
            elif others:
                fall, fall_reason = t + dt, "touched: " + ", ".join(others)
            if fall is not None:
                stop_at = min(N, k + 1 + round(cfg.after_fall / dt))
        rows.append((t, com[0], com[1], m_feet, m_all, f_cmd, f_hand, base_z, hand_contact))
        if k + 1 >= stop_at:
            break
    model.update(plant.q, plant.qd)
    x_r = model.frame_position(scene.RIGHT)
    x_l = model.frame_position(scene.LEFT_CONTACT_FRAME)
    R = np.array(rows, dtype=float).reshape(-1, 9)
    tail = R[:, 0] >= R[-1, 0] - cfg.force_window if len(R) else np.zeros(0, dtype=bool)
    ends = len(R) == N and not failure
    outside = np.flatnonzero(R[:, 3] < 0.0)
    exit_k = int(outside[0]) if outside.size else None
    held = bool(R[-1, 8]) if len(R) else False
    # the joints at (within 0.01 rad of) or beyond a limit at the end: the left wrist's
    # mechanical stops carry part of the support load (limits.free)
    names = model.actuated_joint_names
    qa = np.asarray(plant.q)[7:]
    lo, hi = np.asarray(model.q_min)[7:], np.asarray(model.q_max)[7:]
    at_stop = [n for n, q, a, b in zip(names, qa, lo, hi, strict=True) if min(q - a, b - q) < 0.01]
    return {
        "contact": str(cfg.contact) if cfg.support else "none",
        "object": str(cfg.object),
        "support": bool(cfg.support),
        "solver": str(cfg.solver.name),
        "rep": int(cfg.rep),
        "failure": failure,
        "completed": bool(ends),
        "fall": fall is not None or bool(failure),
        "fall_time_s": fall,
        "fall_reason": fall_reason or (f"controller failed: {failure}" if failure else ""),
        "switched_at_s": switched_at,
        "support_point": support,
        "simulated_s": float(len(R) * dt),
        "right_error_cm": 100.0 * float(np.linalg.norm(x_r - goal_r)),
        "left_error_cm": 100.0 * float(np.linalg.norm(x_l - goal_l)) if cfg.support else None,
        "contact_at_end": bool(cfg.support and held and ends),
        "support_force_n": float(R[tail, 6].mean()) if cfg.support and len(R) else 0.0,
        "support_force_cmd_n": float(R[tail, 5].mean()) if cfg.support and len(R) else 0.0,
        "com_margin_feet_min_cm": 100.0 * float(R[:, 3].min()) if len(R) else None,
        "com_margin_support_min_cm": 100.0 * float(R[:, 4].min()) if len(R) else None,
        "base_drop_max_cm": 100.0 * float(z0 - R[:, 7].min()) if len(R) else None,
        # when the centre of mass first left the feet's polygon, and where (the mechanism
        # of a fall: before it, or after the feet lost their hold)
        "com_exit_s": float(R[exit_k, 0]) if exit_k is not None else None,
        "com_exit_xy": R[exit_k, 1:3] if exit_k is not None else None,
        "cone_violation_pct": 100.0 * cone / max(n_ticks, 1),
        "joints_at_stop": at_stop,
        "n_ticks": n_ticks,
        "trace": {
            "t": R[::TRACE_STRIDE, 0],
            "com_xy": R[::TRACE_STRIDE, 1:3],
            "margin_feet": R[::TRACE_STRIDE, 3],
            "margin_support": R[::TRACE_STRIDE, 4],
            "force_cmd": R[::TRACE_STRIDE, 5],
            "force_mujoco": R[::TRACE_STRIDE, 6],
            "base_z": R[::TRACE_STRIDE, 7],
        },
    }


def default_config(**overrides) -> DictConfig:
    """The configuration of :class:`~experiments.v_d.StandingParams` with the base
    keys the app adds (``seed``, ``solver``, ``out``) and ``overrides`` (dotted keys), for
    calling :func:`reproduce` directly."""
    from experiments.v_d.params import StandingParams

    cfg = OmegaConf.structured(StandingParams)
    OmegaConf.set_struct(cfg, False)
    cfg.experiment, cfg.out, cfg.seed = "v_d", "results/v_d", 0
    cfg.solver = {"name": "bayesian", "options": {"form": "one_step"}}
    for key, value in overrides.items():
        OmegaConf.update(cfg, key, value, merge=True)
    return cfg
