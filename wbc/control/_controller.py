"""The controller of one tick: tasks → Problem → solver → joint torques (math.md §4, §7)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from time import perf_counter
from typing import NamedTuple

import numpy as np

from wbc._validation import as_task_list
from wbc.errors import InvalidInputError, NonFiniteError, NotPSDError, SolverError
from wbc.robots._args import as_step
from wbc.solvers import Limits, Problem, Solution, Solver, get_solver, joint_limits, torque_limits
from wbc.tasks import Prior, Task

__all__ = ["TIMING_FIELDS", "Command", "Controller", "RobotLimits"]

#: The phases of :attr:`Controller.last_timing`, in order.
TIMING_FIELDS = ("update", "terms", "solve", "dynamics")

#: Relative tolerance for two control steps ``dt`` being the same.
_DT_RTOL = 1e-9


class Command(NamedTuple):
    """What :meth:`Controller.step` returns (a tuple: ``qdd, tau, solution = ...``)."""

    qdd: np.ndarray  # (n,) commanded joint accelerations [rad/s²]
    tau: np.ndarray  # (n,) joint torques [N m], M qdd + h
    solution: Solution  # the solver's full answer (cov, info)


@dataclass(frozen=True)
class RobotLimits:
    """Limits from the robot model, built each tick: a ``limits`` callable for
    :class:`Controller` (``solver="qp"`` only).

    With the model's ``q_min``, ``q_max`` [rad], ``qd_max`` [rad/s] and ``tau_max`` [N m]
    (each ``inf`` where the model has none, and then dropped), over one control step ``dt``:
    ``position`` / ``velocity`` bound ``q̈`` so that the next step stays within the limits
    (:func:`wbc.solvers.joint_limits`); ``torque`` requires
    ``−tau_max ≤ M q̈ + h ≤ tau_max`` (:func:`wbc.solvers.torque_limits`).

    Parameters
    ----------
    position, velocity, torque : bool
        Which limits to impose.
    tau_max : float or (n,), optional
        Torque bounds [N m] instead of the model's.
    qdd_max : float or (n,), optional
        An extra bound ``|q̈| ≤ qdd_max`` [rad/s²].
    """

    position: bool = True
    velocity: bool = True
    torque: bool = True
    tau_max: float | Sequence[float] | np.ndarray | None = None
    qdd_max: float | Sequence[float] | np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "torque"):
            value = getattr(self, name)
            if not isinstance(value, bool | np.bool_):  # "no" would switch the limit on
                raise InvalidInputError(name, f"expected True or False, got {value!r}")

    def __call__(self, model, t: float, dt: float) -> Limits:
        """The limits (on ``q̈``) at the state of the model's last ``update``."""
        lim = Limits()
        if self.position or self.velocity or self.qdd_max is not None:
            lim = joint_limits(
                model.q,
                model.qd,
                dt,
                q_min=model.q_min if self.position else None,
                q_max=model.q_max if self.position else None,
                qd_max=model.qd_max if self.velocity else None,
                qdd_max=self.qdd_max,
            )
        if self.torque:
            tmax = model.tau_max if self.tau_max is None else self.tau_max
            tmax = np.broadcast_to(np.asarray(tmax, dtype=float), (model.nv,))
            if np.isfinite(tmax).any():  # a model without torque limits has none to add
                lim = lim & torque_limits(
                    model.mass_matrix(), model.nonlinear_effects(), -tmax, tmax
                )
        return lim


def _controller_dt(obj) -> float | None:
    c = getattr(obj, "controller", None)
    dt = getattr(c, "dt", None)
    return float(dt) if isinstance(dt, float | int) else None


def _time(t) -> float:
    """The tick's time as a float [s]; ``NonFiniteError("t")`` for NaN or ±inf."""
    t = float(t)
    if not math.isfinite(t):
        raise NonFiniteError("t", f"expected a finite time [s], got {t}")
    return t


def _at_time(exc: InvalidInputError, t: float) -> InvalidInputError:
    """A copy of an input error (same type and ``param``) whose message says the time."""
    detail = str(exc)[len(exc.param) + 2 :]
    try:
        return type(exc)(exc.param, f"at t = {t:.6g} s: {detail}")
    except TypeError:  # a subclass with another signature (UnknownNameError)
        return exc


def _with_context(exc: SolverError, where: str) -> SolverError:
    """A copy of a solver error (same type) whose message starts with ``where``."""
    msg = f"{where}: {exc}"
    try:
        new = type(exc)(msg, problem=exc.problem, status=exc.status, backend=exc.backend)
    except TypeError:  # a subclass with another signature
        new = SolverError(msg, problem=exc.problem, status=exc.status, backend=exc.backend)
    new.__dict__.update(vars(exc))  # every field, e.g. SolverTimeoutError's elapsed [s]
    return new


class Controller:
    """Task-priority control of one robot: every tick, prior + tasks → solver → torques.

    ``step(t, q, qd)`` updates the model, builds the prior and the terms of the tasks active
    at ``t`` (in the given order, first = highest priority), solves the
    :class:`~wbc.solvers.Problem` and maps the accelerations to torques by inverse dynamics,
    ``tau = M(q) q̈ + h(q, q̇)`` (paper Appendix, math.md §7), with the controller's model.

    Parameters
    ----------
    model : RobotModel
        The controller's robot model (Pinocchio); it is ``update``-d by every step.
    prior : Prior
        E.g. :class:`~wbc.tasks.JointPrior` or :class:`~wbc.tasks.DefaultPrior`.
    tasks : sequence of Task
        Unique names; ordered by priority (the order matters to ``nullspace`` only).
    solver : Solver or str
        A solver, or a name for :func:`wbc.solvers.get_solver` (default ``"bayesian"``).
    limits : Limits, or callable ``(model, t, dt) -> Limits``, optional
        Inequality limits on ``q̈``, e.g. :class:`RobotLimits`; only a solver that supports
        limits (``qp``) takes them, the others refuse them here.
    dt : float, optional, keyword-only
        Control step [s]. Default: the ``dt`` of the ProMP controllers of the prior and the
        tasks (which must agree); required when there is none. A ``dt`` that differs from a
        ProMP controller's warns (its gains are then computed off its grid, every tick).
    solver_options : dict, optional, keyword-only
        Options of the solver when it is given by name.

    Raises
    ------
    InvalidInputError
        Bad prior, task, solver, limits or dt (``param`` names it); duplicate task names;
        limits for a solver that cannot enforce them.
    UnknownNameError, ShapeError
        From binding the tasks to the model (an unknown frame, a ProMP of another size).
    """

    def __init__(
        self,
        model,
        prior: Prior,
        tasks: Sequence[Task] = (),
        solver: Solver | str = "bayesian",
        limits: Limits | Callable | None = None,
        *,
        dt: float | None = None,
        solver_options: dict | None = None,
    ):
        if not callable(getattr(model, "update", None)):
            raise InvalidInputError(
                "model", f"expected a wbc.robots.RobotModel, got {type(model).__name__}"
            )
        if getattr(model, "is_floating", False) and type(self).step is Controller.step:
            raise InvalidInputError(
                "model",
                "a floating base: this controller's torques M q̈ + h would command the "
                "unactuated base; floating-base control needs the contact forces "
                "(wbc.robots.ContactSet rows over (q̈, f)) and a controller whose step maps "
                "them to the actuated torques",
            )
        self._model = model
        if not callable(getattr(prior, "compute_prior", None)):
            raise InvalidInputError(
                "prior", f"expected a wbc.tasks.Prior, got {type(prior).__name__}"
            )
        tasks = as_task_list(
            "tasks",
            tasks,
            lambda t: isinstance(t, Task) or callable(getattr(t, "compute_term", None)),
            "a wbc.tasks.Task",
        )
        if hasattr(prior, "bind"):
            prior.bind(model)
        for task in tasks:
            if hasattr(task, "bind"):
                task.bind(model)
        self._prior = prior
        self._tasks = tuple(tasks)

        if isinstance(solver, str):
            solver = get_solver(solver, **(solver_options or {}))
        elif isinstance(solver, Solver):
            if solver_options:
                raise InvalidInputError(
                    "solver_options", "options are for a solver given by name; got a Solver"
                )
        else:
            raise InvalidInputError(
                "solver", f"expected a Solver or a solver name, got {type(solver).__name__}"
            )
        self._solver = solver

        if limits is not None:
            if not (isinstance(limits, Limits) or callable(limits)):
                raise InvalidInputError(
                    "limits", f"expected Limits or a callable, got {type(limits).__name__}"
                )
            if not solver.supports_limits:
                raise InvalidInputError(
                    "limits",
                    f"solver {solver.name!r} cannot enforce limits; use solver 'qp' or drop them",
                )
        self._limits = limits

        promp_dts = {d for d in map(_controller_dt, (prior, *tasks)) if d is not None}
        if dt is None:
            if not promp_dts:
                raise InvalidInputError(
                    "dt", "no ProMP controller to take the control step from; pass dt [s]"
                )
            if max(promp_dts) - min(promp_dts) > _DT_RTOL * max(promp_dts):
                raise InvalidInputError(
                    "dt", f"the ProMP controllers have different steps {sorted(promp_dts)}"
                )
            dt = min(promp_dts)
        dt = as_step("dt", dt)
        off = [d for d in promp_dts if abs(d - dt) > _DT_RTOL * dt]
        if off:
            warnings.warn(
                f"Controller dt = {dt} s differs from a ProMP controller's dt {off}: its gains "
                "are computed off its grid every tick (slow)",
                UserWarning,
                stacklevel=2,
            )
        self._dt = dt
        self.last_timing: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    # ------------------------------------------------------------------ attributes
    @property
    def model(self):
        """The controller's robot model."""
        return self._model

    @property
    def prior(self) -> Prior:
        return self._prior

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The tasks, by priority."""
        return self._tasks

    @property
    def task_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self._tasks)

    @property
    def solver(self) -> Solver:
        return self._solver

    @property
    def limits(self):
        return self._limits

    @property
    def dt(self) -> float:
        """Control step [s]."""
        return self._dt

    @property
    def timing(self) -> dict[str, float]:
        """Seconds spent in each phase of the last :meth:`step` (:data:`TIMING_FIELDS`)."""
        return dict(zip(TIMING_FIELDS, self.last_timing))

    def __repr__(self) -> str:
        return (
            f"Controller(prior={self._prior!r}, tasks={list(self.task_names)}, "
            f"solver={self._solver.name!r}, dt={self._dt})"
        )

    # ------------------------------------------------------------------ the tick
    def _build(self, t: float) -> Problem:
        model = self._model
        prior = self._prior.compute_prior(model, t)
        terms = [task.compute_term(model, t) for task in self._tasks if task.is_active(t)]
        limits = self._limits
        if limits is not None and not isinstance(limits, Limits):
            limits = limits(model, t, self._dt)
        # checked like any Problem (the prior, the terms and their Gaussians were checked
        # when they were built): a mis-shaped or non-finite part raises a typed error
        return Problem(prior, terms, limits)

    def problem(self, t: float, q, qd) -> Problem:
        """Update the model with ``(q, qd)`` and build the Problem of time ``t`` [s] (no solve)."""
        self._model.update(q, qd)
        return self._build(_time(t))

    def _diagnose(self, problem: Problem, t: float) -> None:
        """Raise NonFiniteError naming the first non-finite part of ``problem``, if any."""
        where = f"at t = {t:.6g} s"
        parts = [("prior.mean", problem.prior.mean), ("prior.cov", problem.prior.cov)]
        for term in problem.tasks:
            parts += [
                (f"{term.name}.J", term.J),
                (f"{term.name}.bias", term.bias),
                (f"{term.name}.target.mean", term.target.mean),
                (f"{term.name}.target.cov", term.target.cov),
            ]
        for name, arr in parts:
            if not np.all(np.isfinite(arr)):
                raise NonFiniteError(name, f"contains NaN or inf {where}")

    def step(self, t: float, q, qd) -> Command:
        """One control tick at time ``t`` [s] and measured state ``q`` (n,) [rad], ``qd`` (n,)
        [rad/s]: ``(qdd (n,) [rad/s²], tau (n,) [N m], solution)``.

        Everything is checked on the way: the state by
        :meth:`RobotModel.update <wbc.robots.RobotModel.update>`, the prior, the terms and
        the Problem by their constructors, the answer by the solver.

        Raises
        ------
        NonFiniteError
            The time, the state, or a part of the problem (naming the task and field), is not
            finite.
        SolverError
            The solver failed (the message starts with the time; same type as the solver's,
            e.g. ``InfeasibleError``, with ``problem``, ``status`` and ``backend``).
        """
        t = _time(t)
        c0 = perf_counter()
        model = self._model
        model.update(q, qd)
        c1 = perf_counter()
        try:
            problem = self._build(t)
        except InvalidInputError as exc:  # a part of the problem, named by its constructor
            raise _at_time(exc, t) from exc
        c2 = perf_counter()
        try:
            sol = self._solver.solve(problem)
        except SolverError as exc:
            self._diagnose(problem, t)
            raise _with_context(exc, f"at t = {t:.6g} s") from exc
        except NotPSDError as exc:  # qp inverts the covariances
            raise _at_time(exc, t) from exc
        qdd = sol.qdd
        if not math.isfinite(sum(qdd.tolist())) and not np.isfinite(qdd).all():
            self._diagnose(problem, t)
            raise SolverError(
                f"at t = {t:.6g} s: solver {self._solver.name!r} returned a non-finite qdd",
                problem=problem,
                status="non-finite",
            )
        c3 = perf_counter()
        # (n,) M qdd + h, from the model's own arrays (no copies: the result is fresh)
        tau = model._M.dot(qdd) + model._h
        c4 = perf_counter()
        self.last_timing = (c1 - c0, c2 - c1, c3 - c2, c4 - c3)
        return Command(qdd, tau, sol)
