"""The closed loop: read the MuJoCo plant, step the controller, apply its torques."""

from __future__ import annotations

import functools
import json
import math
import sys
from collections.abc import Iterable
from time import perf_counter

import numpy as np

from wbc.control._controller import Controller, _with_context
from wbc.control._placo import PlacoController
from wbc.control._rollout import CHANNELS, ROLLOUT_TIMING, Rollout
from wbc.control._wholebody import WholeBodyController
from wbc.errors import InvalidInputError, SimulationError, SolverError, WbcError
from wbc.robots import Plant, Robot
from wbc.robots._args import as_step

__all__ = ["simulate"]

#: Relative tolerance for the plant's and the controller's steps being the same.
_DT_RTOL = 1e-9


def _channels(record) -> tuple[str, ...]:
    if record is None:
        return ()
    if isinstance(record, str):
        record = (record,)
    try:
        chans = tuple(str(c) for c in record)
    except TypeError as exc:
        raise InvalidInputError("record", f"expected channel names, got {record!r}") from exc
    bad = [c for c in chans if c not in CHANNELS]
    if bad:
        raise InvalidInputError("record", f"unknown channels {bad}; expected some of {CHANNELS}")
    return tuple(c for c in CHANNELS if c in chans)


def _json_safe(value):
    return json.loads(json.dumps(value, default=repr))


def simulate(
    robot_or_plant: Robot | Plant,
    controller: Controller,
    duration: float,
    *,
    q0=None,
    qd0=None,
    record: Iterable[str] | str | None = CHANNELS,
    progress: bool = False,
) -> Rollout:
    """Run ``controller`` in closed loop on the MuJoCo simulation for ``duration`` [s].

    Each tick ``k`` (time ``t_k = k dt``, ``dt = controller.dt``): read ``q, qd`` from the
    plant, ``qdd, tau, _ = controller.step(t_k, q, qd)``, record, and advance the plant one
    control step holding ``tau``. ``N = round(duration / dt)`` ticks. The torque MuJoCo
    applied (``tau`` clipped to the plant's limits) is recorded beside the command
    (``Rollout.tau_applied``, ``saturated``), with the plant's torque limits and the
    controller model's velocity limits (``Rollout.velocity_exceeded``). A
    :class:`~wbc.control.WholeBodyController`'s commanded contact forces and its ticks
    outside the friction cones are recorded too (``Rollout.forces``, ``cone_violated``).

    Parameters
    ----------
    robot_or_plant : Robot or Plant
        A :class:`wbc.robots.Robot` (a fresh plant is made with the controller's ``dt``, at
        ``robot.q_home`` at rest) or a :class:`wbc.robots.Plant` (its ``dt`` must be the
        controller's and its joints the model's; it runs from its current state).
    controller : Controller
    duration : float
        Simulated time [s], > 0.
    q0, qd0 : (nq,), (nv,), optional, keyword-only
        Reset the plant to this state first (``qd0`` None: at rest; ``q0`` None: the
        current positions).
    record : iterable of str, keyword-only
        Channels besides the state and commands (always recorded): ``"tasks"`` (task
        positions and activity), ``"contacts"`` (the contact pairs per tick), ``"timing"``
        (per-tick phase times). Default: all three.
    progress : bool, keyword-only
        Print the progress to stderr (every tenth of the run).

    Returns
    -------
    Rollout

    Raises
    ------
    SimulationError
        The torque command or the simulated state became non-finite or unstable (the
        message names the tick and the time).
    SolverError, NonFiniteError
        From :meth:`Controller.step` (a solver failure; a non-finite task term naming the
        task), with the tick and time in the message or in a note.
    InvalidInputError
        Bad arguments: another kind of object, a plant whose ``dt`` or joints do not match.
    """
    if not isinstance(controller, Controller):
        raise InvalidInputError(
            "controller", f"expected a wbc.control.Controller, got {type(controller).__name__}"
        )
    dt = controller.dt
    model = controller.model
    meta: dict = {}
    if isinstance(robot_or_plant, Robot):
        if robot_or_plant.model is not model and (
            tuple(robot_or_plant.joint_names) != tuple(model.joint_names)
            or robot_or_plant.model.is_floating != bool(getattr(model, "is_floating", False))
        ):
            raise InvalidInputError(
                "robot_or_plant", "the robot's joints are not those of the controller's model"
            )
        plant = robot_or_plant.plant(dt=dt)
        meta["robot"] = robot_or_plant.name
    elif isinstance(robot_or_plant, Plant):
        plant = robot_or_plant
        if abs(plant.dt - dt) > _DT_RTOL * dt:
            raise InvalidInputError(
                "robot_or_plant", f"the plant's dt = {plant.dt} s is not the controller's {dt} s"
            )
        if tuple(plant.joint_names) != tuple(_actuated(model)):
            raise InvalidInputError(
                "robot_or_plant",
                f"the plant's joints {plant.joint_names} are not the model's {model.joint_names}",
            )
    else:
        raise InvalidInputError(
            "robot_or_plant",
            f"expected a wbc.robots.Robot or Plant, got {type(robot_or_plant).__name__}",
        )
    duration = as_step("duration", duration)
    if not isinstance(progress, bool | np.bool_):
        raise InvalidInputError("progress", f"expected True or False, got {progress!r}")
    N = max(1, round(duration / dt))
    chans = _channels(record)
    if q0 is not None or qd0 is not None:
        plant.reset(plant.q if q0 is None else q0, qd0)

    n = plant.nv
    floating = bool(getattr(plant, "is_floating", False))
    nq, na = (plant.nq, plant.na) if floating else (n, n)
    tasks = controller.tasks
    k_tasks = len(tasks)
    times = np.arange(N) * dt
    Q = np.empty((N, nq))
    QD = np.empty((N, n))
    QDD = np.empty((N, n))
    TAU = np.empty((N, na))
    TAU_APPLIED = np.empty((N, na))
    rec_tasks = "tasks" in chans
    rec_contacts = "contacts" in chans
    rec_timing = "timing" in chans
    positions: list[np.ndarray | None] = [None] * k_tasks  # allocated at the first tick
    active = np.zeros((N, k_tasks), dtype=bool) if rec_tasks else None
    timing = np.empty((N, len(ROLLOUT_TIMING))) if rec_timing else None
    c_tick: list[int] = []
    c_geoms: list[tuple[str, str]] = []
    c_bodies: list[tuple[str, str]] = []
    c_dist: list[float] = []
    c_pos: list[np.ndarray] = []
    whole = isinstance(controller, WholeBodyController | PlacoController)
    frames = tuple(controller.contacts.frames) if whole else ()
    FORCES = np.empty((N, len(frames), 3)) if frames else None
    CONE = np.zeros(N, dtype=bool) if frames else None
    every = max(1, N // 10)
    step = controller.step
    if getattr(step, "__func__", None) in (
        Controller.step,
        WholeBodyController.step,
        PlacoController.step,
    ):
        step = functools.partial(step, check=False)  # the plant's states are finite float64

    for k in range(N):
        t = k * dt
        q = plant.q
        qd = plant.qd
        try:
            qdd, tau, sol = step(t, q, qd)
        except SolverError as exc:
            raise _with_context(exc, f"simulate: tick {k}") from exc
        except WbcError as exc:
            exc.add_note(f"simulate: at tick {k}, t = {t:.6g} s")
            raise
        if not math.isfinite(float(tau @ tau)) and not np.all(np.isfinite(tau)):
            raise SimulationError(
                f"simulate: tick {k} (t = {t:.6g} s): the torque command is not finite: {tau}"
            )
        Q[k] = q
        QD[k] = qd
        QDD[k] = qdd
        TAU[k] = tau
        if FORCES is not None:
            FORCES[k] = sol.info["forces"]
            CONE[k] = sol.info["cone_violated"]
        if rec_tasks:
            for i, task in enumerate(tasks):
                x = task.compute_position(model)
                if positions[i] is None:
                    positions[i] = np.empty((N, np.shape(x)[0]))
                positions[i][k] = x
                active[k, i] = task.is_active(t)
        if rec_contacts:
            for c in plant.contacts():
                c_tick.append(k)
                c_geoms.append((c.geom1, c.geom2))
                c_bodies.append((c.body1, c.body2))
                c_dist.append(c.distance)
                c_pos.append(c.position)
        c0 = perf_counter()
        try:
            plant.step(tau)
        except SimulationError as exc:
            raise SimulationError(f"simulate: tick {k} (t = {t:.6g} s): {exc}") from exc
        if rec_timing:
            timing[k, :4] = controller.last_timing
            timing[k, 4] = perf_counter() - c0
        TAU_APPLIED[k] = plant.tau_applied
        if progress and (k + 1) % every == 0:
            sys.stderr.write(f"simulate: {k + 1}/{N} ticks, t = {t + dt:.3f} s\n")

    meta.update(
        solver=controller.solver.name,
        solver_options=_json_safe(controller.solver.options),
        prior=repr(controller.prior),
        tasks=[repr(t) for t in tasks],
    )
    K = len(c_tick)
    qd_max = getattr(model, "qd_max", None)  # a stand-in model may have none: unknown
    if floating and qd_max is not None:
        qd_max = np.asarray(qd_max)[n - na :]  # the actuated joints
    return Rollout(
        times=times,
        q=Q,
        qd=QD,
        qdd=QDD,
        tau=TAU,
        tau_applied=TAU_APPLIED,
        tau_max=plant.tau_max,
        qd_max=None if qd_max is None else np.asarray(qd_max, dtype=float),
        joint_names=tuple(_actuated(model)),
        dt=dt,
        task_names=tuple(t.name for t in tasks),
        task_positions={t.name: p for t, p in zip(tasks, positions) if p is not None},
        task_active=active,
        contact_tick=np.array(c_tick, dtype=np.int64),
        contact_geoms=np.array(c_geoms, dtype=str).reshape(K, 2),
        contact_bodies=np.array(c_bodies, dtype=str).reshape(K, 2),
        contact_distance=np.array(c_dist, dtype=float),
        contact_position=np.array(c_pos, dtype=float).reshape(K, 3),
        timing=timing,
        recorded=chans,
        meta=meta,
        floating=floating,
        forces=FORCES,
        force_frames=frames,
        cone_violated=CONE,
    )


def _actuated(model) -> tuple[str, ...]:
    """The joints a plant drives: every joint, or a floating base's actuated ones."""
    if getattr(model, "is_floating", False):
        return tuple(model.actuated_joint_names)
    return tuple(model.joint_names)
