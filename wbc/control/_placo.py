"""PlaCo's ``DynamicsSolver`` as the peer controller: the same robot, contacts and targets,
soft priorities with weights set by hand.

What a user would pick instead of learned priorities (issue 8, docs/tasks.md "PlaCo as the
peer"): one weighted QP per tick over ``(q̈, contact wrenches)`` solved by PlaCo (eiquadprog),
its tasks PD laws towards targets that are functions of time (e.g. a primitive's mean path,
:func:`promp_target`), each with a weight chosen by hand.

The mapping from this library's objects to PlaCo's (:class:`PlacoController`):

* **robot**: PlaCo's ``RobotWrapper`` reads the same URDF text as the wbc model (the iCub's
  with the neck made fixed, as ``icub_standing`` locks it): the same joints in the same
  order, the same masses (checked); every frame PlaCo needs that the URDF lacks (the
  contact points and rectangles the wbc robot adds) is added to the text as a fixed link
  with its placement in the wbc model.
* **state**: both are Pinocchio free-flyer models: ``q`` (nq,) = base position [m], base
  quaternion ``(x, y, z, w)``, joints [rad]; ``q̇`` (nv,) = base linear and angular
  velocity in the base frame, joints. This is what :class:`~wbc.robots.FloatingPlant`
  reports (it converts MuJoCo's ``(w, x, y, z)`` and world-frame linear velocity), so the
  state goes into ``robot.state`` unchanged.
* **contacts** (a :class:`~wbc.robots.ContactSet`, the object ``WholeBodyController``
  takes): the points are grouped by the rigid body that carries them. Four points forming a
  rectangle (a sole's corners) become one PlaCo **planar contact** (``Contact6D``,
  unilateral along the rectangle's normal, its CoP inside the rectangle, ``length`` and
  ``width`` the rectangle's sides) on a frame added at the rectangle's centre; a single
  point (a hand in support) becomes a **unilateral point contact** with the ContactSet's
  normal. PlaCo cannot take the four corners as four point contacts: their 12 hard rows
  have rank 6 and its equality elimination refuses rank-deficient rows. Each contact's
  kinematic constraint is a *hard* PlaCo frame (or position) task towards its anchor with
  the ContactSet's ``kp``, ``kd`` (the anchor: where it is at the first tick, as
  ``ContactSet.hold``). Friction: PlaCo's pyramid is ``|f_x|, |f_y| ≤ μ' f_z`` in the
  contact's surface frame; ``μ' = μ cos(π/4) = μ / √2`` makes it the four-facet pyramid
  inscribed in the exact cone ``‖f_t‖ ≤ μ f_n``, as the ContactSet's own (``n_facets=4``).
  PlaCo does not bound the yaw moment of a planar contact.
* **targets** (:class:`PlacoPositionTask`, :class:`PlacoComTask`,
  :class:`PlacoPostureTask`): soft PlaCo tasks ``‖J q̈ + J̇ q̇ − ẍ_des‖²`` weighted by
  ``weight``, ``ẍ_des = ẍ_ref + kp (x_ref − x) + kd (ẋ_ref − ẋ)``, the reference
  ``(x_ref, ẋ_ref, ẍ_ref)`` a constant or a function of time.
* **torques**: ``enable_torque_limits`` with the wbc model's ``tau_max`` (or ``tau_max=``)
  per joint; PlaCo's own regulariser ``torque_cost ‖τ‖²`` (1e-3, its default). The base's
  torques are a hard zero in PlaCo; the command is the actuated part ``τ[6:]`` (na,).

The PlaCo objective, all soft terms summed (PlaCo's ``DynamicsSolver.solve``)::

    Σ_tasks weight_k ‖A_k q̈ − b_k‖² + torque_cost ‖τ_a‖²   (+ PlaCo's 1e-8 ‖x‖²)
    s.t. τ_u = 0 (floating base), contact tasks hard, f_n ≥ 0, |f_t| ≤ μ' f_n, CoP in the
         rectangles, |τ_a| ≤ tau_max,   τ = M q̈ + h − Σ J_cᵀ w_c.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from time import perf_counter
from typing import NamedTuple

import numpy as np

from wbc._validation import as_positive, as_task_list, as_vector
from wbc.control._controller import Command, Controller, _time
from wbc.errors import InvalidInputError, NonFiniteError, ShapeError, SolverError
from wbc.robots import ContactSet
from wbc.robots._pin import pin
from wbc.solvers import Solution

__all__ = [
    "PLACO_FRICTION_SCALE",
    "PlacoComTask",
    "PlacoController",
    "PlacoPositionTask",
    "PlacoPostureTask",
    "placo_urdf",
    "promp_target",
]

#: PlaCo's friction pyramid ``|f_x|, |f_y| ≤ μ' f_z`` with ``μ' = PLACO_FRICTION_SCALE μ``:
#: the square pyramid inscribed in the exact cone of ``μ`` (its vertices on the cone).
PLACO_FRICTION_SCALE = math.cos(math.pi / 4.0)

#: [m] tolerance for four points being the corners of a rectangle.
RECTANGLE_TOL = 1e-6

#: [N] a PlaCo contact force counts as outside its exact cone below this margin.
CONE_TOL = 1e-6

#: Largest torque [N m] PlaCo may command on the floating base (a hard zero in its QP) before
#: the answer is refused.
BASE_TOL = 1e-6

#: Torque limit given to PlaCo for a joint without one [N m].
_NO_LIMIT = 1e9


# ------------------------------------------------------------------------------- targets


def _check_gain(param: str, value, *, allow_zero: bool = True) -> float:
    v = as_positive(param, value, allow_zero=allow_zero)
    if not math.isfinite(v):
        raise InvalidInputError(param, f"expected a finite gain, got {v}")
    return v


class _Reference:
    """A reference ``(x, ẋ, ẍ)`` of size m: a constant, or a callable ``t -> x`` or
    ``t -> (x, ẋ, ẍ)``."""

    __slots__ = ("_const", "_fn", "m", "name")

    def __init__(self, name: str, target, m: int | None):
        self.name = name
        if callable(target):
            self._fn, self._const = target, None
            x, _, _ = self._call(0.0, m)
            self.m = x.shape[0]
        else:
            x = as_vector(f"{name}.target", target, m)
            self._fn = None
            self._const = (x.copy(), np.zeros(x.shape[0]), np.zeros(x.shape[0]))
            self.m = x.shape[0]

    @property
    def constant(self) -> bool:
        return self._fn is None

    def _call(self, t: float, m: int | None):
        out = self._fn(t)
        param = f"{self.name}.target"
        if isinstance(out, tuple | list) and len(out) == 3:
            parts = [np.asarray(v, dtype=float) for v in out]
        else:
            x = np.asarray(out, dtype=float)
            parts = [x, np.zeros(x.shape), np.zeros(x.shape)]
        size = m if m is not None else parts[0].shape[0] if parts[0].ndim == 1 else None
        for k, p in enumerate(parts):
            if p.ndim != 1 or size is None or p.shape[0] != size:
                raise ShapeError(
                    param,
                    f"the target function returned part {k} of shape {p.shape}, expected "
                    f"({size if size is not None else 'm'},): x, or (x, xd, xdd)",
                )
            if not np.isfinite(p).all():
                raise NonFiniteError(param, f"the target at t = {t:.6g} s is not finite")
        return parts

    def __call__(self, t: float):
        if self._fn is None:
            return self._const
        return self._call(t, self.m)


class _PlacoTask:
    """Base of the PlaCo targets: a name, a weight, PD gains and a reference."""

    kind = ""
    _size: int | None = None

    def __init__(self, name: str, target, *, weight: float = 1.0, kp: float = 100.0, kd=None):
        if not isinstance(name, str) or not name:
            raise InvalidInputError("name", f"expected a non-empty task name, got {name!r}")
        self.name = name
        self.weight = _check_gain("weight", weight, allow_zero=False)
        self.kp = _check_gain("kp", kp)
        self.kd = 2.0 * math.sqrt(self.kp) if kd is None else _check_gain("kd", kd)
        self._target = target
        self.reference = _Reference(name, target, self._size)

    def is_active(self, t: float) -> bool:
        """Always active (a PlaCo task here is on for the whole run)."""
        return True

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.name!r}, weight={self.weight:g}, kp={self.kp:g}, "
            f"kd={self.kd:g})"
        )


class PlacoPositionTask(_PlacoTask):
    """A frame's position [m] (world axes) towards ``target``: (3,), or a callable
    ``t [s] -> x (3,)`` or ``t -> (x, ẋ, ẍ)``; ``weight`` its soft priority, ``kp`` [1/s²],
    ``kd`` [1/s] (default critical, ``2 √kp``)."""

    kind = "position"
    _size = 3

    def __init__(self, name: str, frame: str, target, *, weight=1.0, kp=100.0, kd=None):
        if not isinstance(frame, str) or not frame:
            raise InvalidInputError("frame", f"expected a frame name, got {frame!r}")
        self.frame = frame
        super().__init__(name, target, weight=weight, kp=kp, kd=kd)

    def compute_position(self, model) -> np.ndarray:
        """The frame's position (3,) [m] in the wbc model (what ``simulate`` records)."""
        return model.frame_position(self.frame)


class PlacoComTask(_PlacoTask):
    """The centre of mass [m] towards ``target`` (3,) or a function of time (as
    :class:`PlacoPositionTask`)."""

    kind = "com"
    _size = 3

    def compute_position(self, model) -> np.ndarray:
        return model.com()


class PlacoPostureTask(_PlacoTask):
    """The actuated joints [rad] towards ``target`` (na,) or a function of time (the order of
    ``model.actuated_joint_names``)."""

    kind = "posture"

    def compute_position(self, model) -> np.ndarray:
        return np.asarray(model.q)[7:]


def promp_target(promp, *, t_start: float = 0.0) -> Callable[[float], tuple]:
    """A reference from a ProMP's **mean path**: ``t -> (μ_x, μ_ẋ, μ_ẍ)`` at the phase time
    ``t − t_start`` clamped to ``[0, promp.duration]`` (velocity and acceleration zero
    outside): what a :class:`PlacoPositionTask` tracks instead of the ProMP's stochastic
    feedback law."""
    if not callable(getattr(promp, "marginal", None)):
        raise InvalidInputError("promp", f"expected a wbc.promp.ProMP, got {type(promp).__name__}")
    t_start = float(t_start)
    if not math.isfinite(t_start):
        raise InvalidInputError("t_start", f"expected a finite time [s], got {t_start}")
    d = int(promp.n_dims)
    T = float(promp.duration)

    def target(t: float):
        tau = float(t) - t_start
        inside = 0.0 <= tau <= T
        mean, _ = promp.marginal(min(max(tau, 0.0), T), (0, 1, 2))
        x, xd, xdd = mean[:d], mean[d : 2 * d], mean[2 * d :]
        if not inside:
            xd, xdd = np.zeros(d), np.zeros(d)
        return x, xd, xdd

    return target


# ------------------------------------------------------------------------------- the URDF


def placo_urdf(robot) -> str:
    """The URDF text of a wbc floating-base robot as PlaCo must read it: ``icub_standing``'s
    (the neck joints fixed, as the wbc model locks them) or the G1's. Other robots: pass
    ``urdf=`` to :class:`PlacoController`."""
    name = getattr(robot, "name", None)
    if name == "icub_standing":
        from wbc.robots import _icub

        text = _icub._urdf_floating()[0]
        for joint in _icub.NECK_JOINTS:
            text, n = re.subn(rf'(<joint\s+name="{joint}"\s+type=")(\w+)(")', r"\1fixed\3", text)
            if n != 1:
                raise InvalidInputError("robot", f"the iCub URDF has no joint {joint!r}")
        return text
    if name == "g1":
        from wbc.robots import _builder
        from wbc.robots._floating_builder import _G1_URDF
        from wbc.robots._panda import robots_dir

        return _builder._urdf_text(robots_dir() / _G1_URDF, (), "collision", False)
    raise InvalidInputError(
        "urdf", f"no URDF known for robot {name!r}: pass the URDF text its model was built from"
    )


def _rpy(R: np.ndarray) -> np.ndarray:
    return np.asarray(pin.rpy.matrixToRpy(np.asarray(R, dtype=float)), dtype=float)


def _with_frames(text: str, frames: dict[str, tuple[str, pin.SE3]]) -> str:
    """``text`` with a fixed link per ``{name: (parent_link, placement)}``."""
    if not frames:
        return text
    add = []
    for name, (parent, M) in frames.items():
        xyz = " ".join(f"{v:.17g}" for v in M.translation)
        rpy = " ".join(f"{v:.17g}" for v in _rpy(M.rotation))
        add.append(
            f'  <link name="{name}"/>\n'
            f'  <joint name="{name}_fixed_joint" type="fixed">\n'
            f'    <parent link="{parent}"/>\n    <child link="{name}"/>\n'
            f'    <origin xyz="{xyz}" rpy="{rpy}"/>\n  </joint>\n'
        )
    k = text.rfind("</robot>")
    if k < 0:
        raise InvalidInputError("urdf", "expected a URDF text ending with </robot>")
    return text[:k] + "".join(add) + text[k:]


class _SolverInfo(NamedTuple):
    """What ``simulate`` records of a controller's solver."""

    name: str
    options: dict


class _PlanarGroup(NamedTuple):
    frame: str  # the added PlaCo frame at the rectangle's centre
    points: np.ndarray  # indices into the ContactSet
    local: np.ndarray  # (k, 3) the points in the contact frame [m]
    spread: np.ndarray  # (3k, 6): a wrench (local) -> one distribution onto the points
    length: float
    width: float


# ------------------------------------------------------------------------------- controller


class PlacoController(Controller):
    """PlaCo's ``DynamicsSolver`` on a wbc floating-base robot: state in, actuated torques
    out, behind the :class:`Controller` interface that :func:`~wbc.control.simulate` runs.

    ``step(t, q, qd)`` returns ``Command(qdd (nv,), tau (na,), solution)``;
    ``solution.info`` holds ``"wrenches"`` (k, 6) [N, N m] (one per PlaCo contact, world
    axes: force, then moment about the contact frame's origin), ``"forces"`` (nc, 3) [N]
    (the wrenches spread onto the ContactSet's points, the minimum-norm spread for a
    rectangle: the dynamics see only the wrench), ``"cone_margin"`` (k,) [N] (``μ f_n −
    ‖f_t‖`` of each contact's resultant force against the exact cone), ``"cop_margin"``
    (k,) [m] (distance of the centre of pressure inside its rectangle; inf for a point, NaN
    for an unloaded rectangle),
    ``"cone_violated"``, ``"base_torque"`` (the largest |τ| PlaCo left on the base).

    Parameters
    ----------
    robot : wbc.robots.Robot
        A floating-base robot (``robot.model`` a FloatingBaseModel), e.g.
        ``get_robot("icub_standing")``.
    tasks : sequence of PlacoPositionTask, PlacoComTask, PlacoPostureTask
        The soft tasks; unique names.
    contacts : ContactSet, keyword-only
        The active contacts (the same object :class:`WholeBodyController` takes): rigid
        rectangles of four points → planar contacts, single points → point contacts (module
        docstring); its ``kp``, ``kd`` are the contact tasks' gains.
    dt : float, keyword-only
        Control step [s] (PlaCo's ``solver.dt``).
    urdf : str, optional, keyword-only
        The URDF text the model was built from (default :func:`placo_urdf`).
    torque_limits : bool, keyword-only
        PlaCo's torque limits, from ``tau_max`` (default the model's) (default True).
    tau_max : float or (na,), optional, keyword-only
        Torque limits [N m].
    torque_cost : float, keyword-only
        PlaCo's weight of ``‖τ_a‖²`` (default 1e-3, PlaCo's own).
    mirror_model : bool, keyword-only
        Also ``update`` the wbc model with the state every tick (default True: ``simulate``
        records the tasks' positions from it). False leaves it alone (a timing of PlaCo
        alone).

    Raises
    ------
    InvalidInputError
        A fixed-base robot, a wrong object, duplicate names, bad gains or weights, contacts
        PlaCo cannot take (two points on one body, four that are not a rectangle, mixed
        friction or normals in a group, ``f_min > 0`` or a finite ``f_max``), a URDF whose
        joints or mass differ from the model's.
    UnknownNameError
        A task's frame the model does not have.
    ShapeError
        A target of the wrong size; ``tau_max`` of the wrong size.
    """

    def __init__(
        self,
        robot,
        tasks: Sequence[_PlacoTask] = (),
        *,
        contacts: ContactSet,
        dt: float,
        urdf: str | None = None,
        torque_limits: bool = True,
        tau_max=None,
        torque_cost: float = 1e-3,
        mirror_model: bool = True,
    ):
        try:
            import placo
        except ImportError as exc:  # pragma: no cover - placo is in the dev extra
            raise ImportError(
                "PlacoController needs the placo package (pip install placo)"
            ) from exc
        model = getattr(robot, "model", None)
        if model is None or not getattr(model, "is_floating", False):
            raise InvalidInputError(
                "robot", f"expected a floating-base wbc.robots.Robot, got {type(robot).__name__}"
            )
        if not isinstance(contacts, ContactSet):
            raise InvalidInputError(
                "contacts", f"expected a wbc.robots.ContactSet, got {type(contacts).__name__}"
            )
        for flag_name, flag in (("torque_limits", torque_limits), ("mirror_model", mirror_model)):
            if not isinstance(flag, bool | np.bool_):
                raise InvalidInputError(flag_name, f"expected True or False, got {flag!r}")
        tasks = as_task_list(
            "tasks",
            tasks,
            lambda t: isinstance(t, _PlacoTask),
            "a PlacoPositionTask, PlacoComTask or PlacoPostureTask",
        )
        self._model = model
        self._robot = robot
        self._prior = None
        self._tasks = tuple(tasks)
        self._limits = None
        self._dt = as_positive("dt", dt)
        if not math.isfinite(self._dt):
            raise InvalidInputError("dt", f"expected a finite step [s], got {dt}")
        self._contacts = contacts
        self._mirror = bool(mirror_model)
        nv, na = int(model.nv), int(model.na)
        self._nv, self._na = nv, na
        tmax = np.asarray(model.tau_max, dtype=float)[6:] if tau_max is None else tau_max
        try:
            tmax = np.broadcast_to(np.asarray(tmax, dtype=float), (na,)).copy()
        except ValueError as exc:
            raise ShapeError(
                "tau_max", f"expected a scalar or ({na},), got {np.shape(tau_max)}"
            ) from exc
        if np.isnan(tmax).any() or (tmax <= 0).any():
            raise InvalidInputError("tau_max", "expected torque limits > 0 [N m]")
        self._tau_max = tmax
        torque_cost = _check_gain("torque_cost", torque_cost)
        pm = model.pin_model
        for task in tasks:
            if isinstance(task, PlacoPositionTask):
                model.frame_id(task.frame)  # UnknownNameError
            if isinstance(task, PlacoPostureTask) and task.reference.m != na:
                raise ShapeError(
                    f"{task.name}.target",
                    f"expected ({na},) actuated joints, got ({task.reference.m},)",
                )

        # ---- the contacts: planar rectangles and points
        planar, points = self._contact_groups(model, contacts)
        text = placo_urdf(robot) if urdf is None else urdf
        if not isinstance(text, str):
            raise InvalidInputError("urdf", f"expected the URDF text, got {type(text).__name__}")
        link_names = set(re.findall(r'<link\s+name="([^"]+)"', text))
        extra: dict[str, tuple[str, pin.SE3]] = {}

        def ensure(frame: str, placement: pin.SE3 | None = None, parent_joint: int | None = None):
            """Add ``frame`` (a wbc frame, or a new one at ``placement`` on ``parent_joint``)
            to the URDF text unless it is a link there."""
            if placement is None:
                if frame in link_names:
                    return
                fr = pm.frames[model.frame_id(frame)]
                placement, parent_joint = fr.placement, int(fr.parentJoint)
            body = next(
                (
                    f
                    for f in pm.frames
                    if f.type == pin.FrameType.BODY
                    and int(f.parentJoint) == parent_joint
                    and f.name in link_names
                ),
                None,
            )
            if body is None:
                raise InvalidInputError("urdf", f"no link of the URDF carries frame {frame!r}")
            extra[frame] = (body.name, body.placement.inverse() * placement)

        for g in planar:
            ensure(g[0].frame, g[1], g[2])
        for i in points:
            ensure(contacts.frames[i])
        for task in tasks:
            if isinstance(task, PlacoPositionTask):
                ensure(task.frame)
        text = _with_frames(text, extra)
        try:
            pr = placo.RobotWrapper("", placo.Flags.ignore_collisions, text)
        except RuntimeError as exc:
            raise InvalidInputError("urdf", f"PlaCo cannot read the URDF: {exc}") from exc
        if list(pr.joint_names()) != list(model.actuated_joint_names):
            raise InvalidInputError(
                "urdf",
                f"PlaCo's joints {list(pr.joint_names())} are not the model's "
                f"{list(model.actuated_joint_names)}",
            )
        if abs(pr.total_mass() - model.total_mass) > 1e-9 * model.total_mass:
            raise InvalidInputError(
                "urdf",
                f"PlaCo's mass {pr.total_mass()} kg is not the model's {model.total_mass} kg",
            )
        if hasattr(pr, "compute_jacobian_time_variation"):
            pr.compute_jacobian_time_variation = True
        q0 = np.asarray(model.q, dtype=float)
        pr.state.q = q0
        pr.state.qd = np.zeros(nv)
        pr.update_kinematics()
        solver = placo.DynamicsSolver(pr)
        solver.dt = self._dt
        solver.mask_fbase(False)
        solver.enable_torque_limits(bool(torque_limits))
        solver.torque_cost = torque_cost
        for name, limit in zip(model.actuated_joint_names, tmax, strict=True):
            solver.set_torque_limit(name, float(limit) if math.isfinite(limit) else _NO_LIMIT)
        self._placo, self._pr, self._solver_obj = placo, pr, solver

        # contact tasks (hard) and contacts
        self._planar: list[_PlanarGroup] = []
        self._contact_objs = []  # (kind, placo contact, task(s), group or point index)
        kp_c, kd_c = contacts.kp, contacts.kd
        for g, _, _ in planar:
            T = pr.get_T_world_frame(g.frame)
            ft = solver.add_frame_task(g.frame, T)
            ft.configure(g.frame, "hard", 1.0, 1.0)
            for sub in (ft.position(), ft.orientation()):
                sub.kp, sub.kd = kp_c, kd_c
            c = solver.add_planar_contact(ft)
            c.length, c.width = g.length, g.width
            c.mu = PLACO_FRICTION_SCALE * contacts.contacts[int(g.points[0])].mu
            self._planar.append(g)
            self._contact_objs.append(("planar", c, ft, g))
        for i in points:
            pc = contacts.contacts[i]
            frame = pc.frame
            task = solver.add_position_task(frame, pr.get_T_world_frame(frame)[:3, 3])
            task.configure(frame, "hard", 1.0)
            task.kp, task.kd = kp_c, kd_c
            c = solver.add_unilateral_point_contact(task)
            n = np.asarray(pc.normal, dtype=float)
            t1 = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            t1 = t1 - n * float(n @ t1)
            t1 /= np.linalg.norm(t1)
            c.R_world_surface = np.column_stack((t1, np.cross(n, t1), n))
            c.mu = PLACO_FRICTION_SCALE * pc.mu
            self._contact_objs.append(("point", c, task, i))
        self._normals = np.array(
            [
                contacts.contacts[int(o[3].points[0]) if o[0] == "planar" else o[3]].normal
                for o in self._contact_objs
            ]
        )
        self._mus = np.array(
            [
                contacts.contacts[int(o[3].points[0]) if o[0] == "planar" else o[3]].mu
                for o in self._contact_objs
            ]
        )

        # the soft tasks
        self._placo_tasks = []
        for task in tasks:
            x0, _, _ = task.reference(0.0)
            if isinstance(task, PlacoPositionTask):
                pt = solver.add_position_task(task.frame, x0)
            elif isinstance(task, PlacoComTask):
                pt = solver.add_com_task(x0)
            else:
                pt = solver.add_joints_task()
                pt.set_joints(dict(zip(model.actuated_joint_names, map(float, x0), strict=True)))
            pt.configure(task.name, "soft", task.weight)
            pt.kp, pt.kd = task.kp, task.kd
            self._placo_tasks.append(pt)
        self._solver = _SolverInfo(
            "placo",
            {
                "weights": {t.name: t.weight for t in tasks},
                "torque_cost": torque_cost,
                "torque_limits": bool(torque_limits),
            },
        )
        self._anchored = False
        self.n_ticks = 0
        self.n_cone_violations = 0
        self.last_result = None
        self.last_timing = (0.0, 0.0, 0.0, 0.0)

    # ------------------------------------------------------------------ the contacts
    @staticmethod
    def _contact_groups(model, contacts: ContactSet):
        """``([(group, placement, parent_joint), ...], [point index, ...])``: the rectangles
        of four points on one body, each with the placement (in its parent joint's frame) of
        a new frame at its centre, x along its length, z its normal; and the single points."""
        pm = model.pin_model
        by_joint: dict[int, list[int]] = {}
        for i, frame in enumerate(contacts.frames):
            fr = pm.frames[model.frame_id(frame)]
            by_joint.setdefault(int(fr.parentJoint), []).append(i)
        planar, points = [], []
        for joint, idx in by_joint.items():
            if len(idx) == 1:
                c = contacts.contacts[idx[0]]
                if c.f_min > 0.0 or math.isfinite(c.f_max):
                    raise InvalidInputError(
                        "contacts",
                        f"{c.frame}: PlaCo's contacts take f_n >= 0 only (f_min = {c.f_min}, "
                        f"f_max = {c.f_max})",
                    )
                points.append(idx[0])
                continue
            frames = [contacts.frames[i] for i in idx]
            if len(idx) != 4:
                raise InvalidInputError(
                    "contacts",
                    f"{frames}: {len(idx)} points on one body; PlaCo takes a body's contact as "
                    "one point or a rectangle of four",
                )
            cs = [contacts.contacts[i] for i in idx]
            if len({(c.mu, c.normal, c.f_min, c.f_max) for c in cs}) != 1:
                raise InvalidInputError(
                    "contacts", f"{frames}: one PlaCo planar contact needs one mu and one normal"
                )
            if cs[0].f_min > 0.0 or math.isfinite(cs[0].f_max):
                raise InvalidInputError(
                    "contacts", f"{frames}: PlaCo's contacts take f_n >= 0 only (f_min, f_max)"
                )
            P = np.array([pm.frames[model.frame_id(f)].placement.translation for f in frames])
            c = P.mean(axis=0)
            _, s, Vt = np.linalg.svd(P - c)
            n_loc = Vt[2]
            joint_origin = -c  # the parent joint's origin, seen from the centre
            if float(n_loc @ joint_origin) < 0.0:
                n_loc = -n_loc  # the normal force pushes towards the body
            x_loc = Vt[0] if Vt[0][np.argmax(np.abs(Vt[0]))] > 0 else -Vt[0]  # a fixed sign
            y_loc = np.cross(n_loc, x_loc)
            R = np.column_stack((x_loc, y_loc, n_loc))
            local = (P - c) @ R  # (4, 3) in the rectangle's frame
            half = np.abs(local[:, :2]).max(axis=0)
            corners = {(a * half[0], b * half[1]) for a in (-1, 1) for b in (-1, 1)}
            ok = abs(local[:, 2]).max() < RECTANGLE_TOL and all(
                min(math.hypot(u - a, v - b) for a, b in corners) < RECTANGLE_TOL
                for u, v in local[:, :2]
            )
            if not ok or s[1] <= RECTANGLE_TOL:
                raise InvalidInputError(
                    "contacts",
                    f"{frames}: not the corners of a rectangle; PlaCo's planar contact is a "
                    "rectangle",
                )
            # one spread of a local wrench (F, M) onto the points: min ‖f‖ s.t. Σ f_i = F,
            # Σ r_i × f_i = M (rows C (6, 12))
            C = np.zeros((6, 12))
            for k, r in enumerate(local):
                C[:3, 3 * k : 3 * k + 3] = np.eye(3)
                C[3:, 3 * k : 3 * k + 3] = np.array(
                    [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]
                )
            spread = np.linalg.pinv(C)
            name = f"placo_contact_{'_'.join(frames[0].split('_')[:-2]) or joint}_{joint}"
            g = _PlanarGroup(
                frame=name,
                points=np.array(idx, dtype=np.intp),
                local=local,
                spread=spread,
                length=float(2.0 * half[0]),
                width=float(2.0 * half[1]),
            )
            planar.append((g, pin.SE3(R, c), joint))
        return planar, points

    # ------------------------------------------------------------------ attributes
    @property
    def contacts(self) -> ContactSet:
        return self._contacts

    @property
    def robot_wrapper(self):
        """PlaCo's ``RobotWrapper`` (its ``state`` is the last tick's)."""
        return self._pr

    @property
    def placo_solver(self):
        """PlaCo's ``DynamicsSolver``."""
        return self._solver_obj

    @property
    def contact_kinds(self) -> tuple[str, ...]:
        """``"planar"`` or ``"point"`` per PlaCo contact, in the order of ``"wrenches"``."""
        return tuple(o[0] for o in self._contact_objs)

    def reset(self) -> None:
        """Re-anchor the contacts at the next tick and reset the cone counts."""
        self._anchored = False
        self.n_ticks = 0
        self.n_cone_violations = 0

    def __repr__(self) -> str:
        return (
            f"PlacoController(tasks={list(self.task_names)}, contacts="
            f"{list(self.contact_kinds)}, dt={self._dt})"
        )

    def problem(self, t, q, qd):
        raise InvalidInputError(
            "problem", "PlacoController builds PlaCo's QP inside PlaCo: there is no wbc Problem"
        )

    # ------------------------------------------------------------------ the tick
    def _anchor(self) -> None:
        pr = self._pr
        anchors = self._contacts.anchors
        for kind, _, task, g in self._contact_objs:
            if kind == "planar":
                T = pr.get_T_world_frame(g.frame)
                if anchors is not None:  # the rectangle's centre at the anchors' centroid
                    T = T.copy()
                    T[:3, 3] = anchors[g.points].mean(axis=0)
                task.T_world_frame = T
            else:
                frame = self._contacts.frames[g]
                task.target_world = (
                    anchors[g] if anchors is not None else pr.get_T_world_frame(frame)[:3, 3]
                )
        self._anchored = True

    def step(self, t: float, q, qd) -> Command:
        """One tick at time ``t`` [s] and state ``q`` (nq,), ``qd`` (nv,) (Pinocchio's
        conventions: what a FloatingPlant reports): ``(qdd (nv,), tau (na,) [N m],
        solution)`` (class docstring).

        Raises
        ------
        SolverError
            PlaCo found no solution (status ``"infeasible"``), or its answer is not finite or
            leaves a torque on the base.
        ShapeError, NonFiniteError, InvalidInputError
            A bad state, or a target function's bad output.
        """
        t = _time(t)
        c0 = perf_counter()
        nv = self._nv
        q = as_vector("q", q, nv + 1)
        qd = as_vector("qd", qd, nv)
        norm = float(np.linalg.norm(q[3:7]))
        if not abs(norm - 1.0) < 1e-6:
            raise InvalidInputError(
                "q", f"the base quaternion q[3:7] must have unit norm, got {norm}"
            )
        pr = self._pr
        pr.state.q = q
        pr.state.qd = qd
        pr.update_kinematics()
        if self._mirror:
            self._model.update(q, qd)
        c1 = perf_counter()
        if not self._anchored:
            self._anchor()
        names = self._model.actuated_joint_names
        for task, pt in zip(self._tasks, self._placo_tasks, strict=True):
            ref = task.reference
            if ref.constant:
                continue
            x, xd, xdd = ref(t)
            if isinstance(task, PlacoPostureTask):
                for name, a, b, c in zip(names, x, xd, xdd, strict=True):
                    pt.set_joint(name, float(a), float(b), float(c))
            else:
                pt.target_world = x
                pt.dtarget_world = xd
                pt.ddtarget_world = xdd
        c2 = perf_counter()
        res = self._solver_obj.solve(False)
        c3 = perf_counter()
        if not res.success:
            raise SolverError(
                f"at t = {t:.6g} s: PlaCo's DynamicsSolver found no solution",
                status="infeasible",
                backend="placo",
            )
        qdd = np.array(res.qdd, dtype=float)
        tau_full = np.array(res.tau, dtype=float)
        if not (np.isfinite(qdd).all() and np.isfinite(tau_full).all()):
            raise SolverError(
                f"at t = {t:.6g} s: PlaCo returned a non-finite answer",
                status="non-finite",
                backend="placo",
            )
        base = float(np.abs(tau_full[:6]).max())
        if not base <= BASE_TOL * max(1.0, float(np.abs(tau_full).max())):
            raise SolverError(
                f"at t = {t:.6g} s: PlaCo left {base:.3g} on the unactuated base",
                status="inaccurate",
                backend="placo",
            )
        k = len(self._contact_objs)
        wrenches = np.zeros((k, 6))
        forces = np.zeros((self._contacts.nc, 3))
        cop = np.full(k, np.inf)
        for j, (kind, c, _, g) in enumerate(self._contact_objs):
            w = np.asarray(c.wrench, dtype=float).reshape(-1)
            if kind == "planar":
                R = pr.get_T_world_frame(g.frame)[:3, :3]
                wrenches[j, :3], wrenches[j, 3:] = R @ w[:3], R @ w[3:]
                forces[g.points] = (g.spread @ w).reshape(-1, 3) @ R.T
                fz = w[2]
                if fz > 0.0:
                    cx, cy = -w[4] / fz, w[3] / fz
                    cop[j] = min(0.5 * g.length - abs(cx), 0.5 * g.width - abs(cy))
                else:  # an unloaded rectangle has no centre of pressure
                    cop[j] = np.nan
            else:
                wrenches[j, :3] = w[:3]
                forces[g] = w[:3]
        F = wrenches[:, :3]
        fn = np.einsum("ij,ij->i", F, self._normals)
        ft = F - fn[:, None] * self._normals
        margin = self._mus * fn - np.sqrt(np.einsum("ij,ij->i", ft, ft))
        violated = bool((margin < -CONE_TOL).any())
        self.n_ticks += 1
        self.n_cone_violations += violated
        self.last_result = res
        info = {
            "wrenches": wrenches,
            "forces": forces,
            "cone_margin": margin,
            "cop_margin": cop,
            "cone_violated": violated,
            "base_torque": base,
            "backend": "placo",
        }
        tau = tau_full[6:]
        c4 = perf_counter()
        self.last_timing = (c1 - c0, c2 - c1, c3 - c2, c4 - c3)
        return Command(qdd, tau, Solution(qdd, None, "optimal", info))
