"""Whole-body control of a floating-base robot in contact: one Problem over ``x = (q̈, f)``.

Every tick (math of ``wbc.robots._contacts``; docs/tasks.md "Whole-body control"):

* the prior over ``x``: the joint prior over ``q̈`` (nv,) and, independent of it, a prior
  over the contact forces ``f`` (3 nc,): ``N(f_static, σ_f² I)``, ``f_static`` the robot's
  weight shared equally between the nc contact points (each ``m |g| / nc`` against gravity;
  zero on a fixed base, whose base carries the weight);
* the tasks: each task's term ``ẍ = J q̈ + bias`` with ``J`` (m, nv) padded by zero columns for
  ``f`` (m, nx);
* the equalities ``A x = b``: the floating-base dynamics rows ``[M_u, −J_{c,u}ᵀ] x = −h_u``
  and the stabilised contact rows ``[J_c, 0] x = −J̇_c q̇ − kp e − kd ė``, the latter reduced to
  full row rank (the four corners of a rigid sole give 12 rows of rank 6: their summed and
  moment rows, the normal equations of their least-squares solution; other points by an SVD;
  :meth:`WholeBodyController._equalities`), every row scaled to unit norm;
* the inequalities ``G x ≤ h``: the friction pyramids and unilateral normal forces, the
  actuated torque limits ``|τ(x)| ≤ tau_max``, and any user limits over ``x``.

How the rows reach the solver depends on what it supports: a solver with limits (``qp``,
``hqp``) gets ``Limits(G, h, A, b)``; a solver with equalities only (``bayesian`` with its
equality support: it declares ``supports_equalities``, or solves a one-row probe problem
right) gets ``Limits(A, b)``; any other solver (``nullspace``) gets the equalities as
the first two tasks, ``dynamics`` and ``contacts``, of unit rows with the variance
:data:`EQUALITY_VARIANCE` (1e-10): near-exact (the residual is ≈ 1e-12 of a row's scale,
and every answer is checked), and ``nullspace`` puts them at the top of its hierarchy.
Not zero: at rest the contact rows have a zero right-hand side and q̈ ≈ 0, so their rows
have no scale for ``bayesian``'s backward-error check to measure rounding against, and it
refuses the answer. Where the inequalities are dropped, every tick checks the
forces against the exact friction cones (``ContactSet.cone_margin``) and counts the ticks
where some force leaves its cone. ``damped`` is refused: it regularises the task means and
cannot hold the dynamics rows. Every answer's equality residual is checked.

The torques are ``τ = tau_A x + tau_b = [M_a, −J_{c,a}ᵀ] x + h_a`` (na,), the actuated joints
only: what a :class:`~wbc.robots.FloatingPlant` takes.

Contact switching (:meth:`WholeBodyController.set_active`): every contact of the set keeps
its 3 variables in ``x`` (the size of the problem and of the recorded forces never change),
but only the active ones have contact rows, friction rows, a share of the weight in the force
prior (its mean, and its default σ_f) and a say in the cone counts; an inactive contact's
force is held at zero by the equality rows ``f_c = 0``. A contact that becomes active is
anchored where its point is at the next tick (where the set has ``kp > 0``). With every
contact active (the default) the problem is exactly the one without switching.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from time import perf_counter

import numpy as np

from wbc._validation import as_positive
from wbc.control._controller import Command, Controller, _time, _with_context
from wbc.errors import (
    InvalidInputError,
    NotPSDError,
    ShapeError,
    SolverError,
    UnknownNameError,
)
from wbc.robots import ContactSet, WholeBodyRows
from wbc.robots._pin import pin
from wbc.solvers import Gaussian, Limits, Problem, Solver, TaskTerm, _kernels, joint_limits
from wbc.tasks import Prior, Task

__all__ = ["CONE_TOL", "EQUALITY_TOL", "EQUALITY_VARIANCE", "WholeBodyController"]

#: Largest relative residual of the equality rows accepted from a solver: per row,
#: ``|A_i x − b_i| / (‖A_i‖ ‖x‖ + |b_i|)``.
EQUALITY_TOL = 1e-6

#: Singular values of ``J_c`` below this fraction of the largest are its null directions (the
#: rows of the contact points of one rigid body are dependent: rank 6 for 3+ points).
RANK_RTOL = 1e-9

#: A force counts as outside its friction cone where ``cone_margin < -CONE_TOL`` [N] (the
#: rounding of a solver's answer on the cone's boundary is not a violation).
CONE_TOL = 1e-6

#: Variance of the equality rows handed to a solver as terms (``"terms"`` mode), on rows
#: scaled to unit norm: the rows then hold to ≈ 1e-12 of their scale (measured on the iCub
#: and the G1 standing) while ``bayesian``'s checks accept the answers at rest (module
#: docstring).
EQUALITY_VARIANCE = 1e-10

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_NO_ANCHORS = np.zeros((0, 3))
_NO_ROWS = np.zeros(0, dtype=np.int64)

#: The entries of ``[r]×`` in the order of ``_prepare_reduction``'s cells: −z, y, z, −x, −y, x.
_SKEW_AXES = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGNS = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0])

#: How the rows are handed to a solver (``WholeBodyController.mode``).
MODES = ("limits", "equalities", "terms")

#: Solvers that cannot hold equality rows at all.
_REFUSED = {
    "damped": "it regularises the task means with λI and cannot hold the floating-base "
    "dynamics and contact rows; use 'qp', 'bayesian' or 'nullspace'",
}


def _mode_of(solver: Solver) -> str:
    """``"limits"`` for a solver with limits; ``"equalities"`` for one that declares
    ``supports_equalities``, or, where it declares nothing, that solves a probe problem with
    one equality row (``x ~ N(0, 1)``, ``x = 0.5``) to the right answer; else ``"terms"``."""
    if solver.supports_limits:
        return "limits"
    declared = getattr(solver, "supports_equalities", None)
    if declared is not None:
        return "equalities" if declared else "terms"
    probe = Problem(
        Gaussian(np.zeros(1), np.eye(1)), (), Limits(A=np.ones((1, 1)), b=np.full(1, 0.5))
    )
    try:
        x = solver.solve(probe).qdd
    except (InvalidInputError, SolverError):
        return "terms"
    return "equalities" if abs(float(np.asarray(x).reshape(-1)[0]) - 0.5) < 1e-9 else "terms"


class WholeBodyController(Controller):
    """Prior + tasks + contacts → one Problem over ``x = (q̈, f)`` → actuated torques.

    ``step(t, q, qd)`` returns a :class:`~wbc.control.Command` ``(qdd (nv,), tau (na,),
    solution)``: ``solution.qdd`` is the solver's whole ``x`` (nx,), ``solution.info`` adds
    ``"forces"`` (nc, 3) [N] (world-axes forces on the robot at the contact points, the order
    of ``contacts.frames``), ``"cone_margin"`` (nc,) [N], ``"cone_violated"`` (bool),
    ``"equality_residual"`` and ``"mode"``. :func:`wbc.control.simulate` runs it unchanged
    (the plant takes the na torques) and records the forces (``Rollout.forces``).

    Parameters
    ----------
    model : FloatingBaseModel (or a fixed-base RobotModel: then nu = 0)
        The controller's model; ``update``-d every tick.
    prior : Prior
        Over ``q̈`` (nv,), e.g. :class:`~wbc.tasks.DefaultPrior`.
    tasks : sequence of Task
        Terms over ``q̈`` (J with nv columns), padded here with zeros for ``f``.
    solver : Solver or str
        Default ``"qp"``. ``"damped"`` is refused (module docstring).
    contacts : ContactSet, keyword-only
        The active contacts (required). With ``contacts.kp > 0`` and no anchors given, the
        first tick anchors them where the points are (``contacts.hold(model)``: the set is
        changed), and the first tick after :meth:`reset` anchors them again.
    dt : float, keyword-only
        Control step [s] (required unless a ProMP controller sets it, as for
        :class:`Controller`).
    limits : Limits over x (nx,), or callable ``(model, t, dt) -> Limits``, optional
        Extra inequalities (and equalities) over ``x``; only for a solver with limits.
    torque_limits : bool, keyword-only
        Add ``−tau_max ≤ τ(x) ≤ tau_max`` for the actuated joints with finite limits
        (default True; only where the solver takes inequalities).
    joint_limits : bool, keyword-only
        Bound the actuated joints' q̈ so that their positions and velocities stay within the
        model's limits over the next step (:func:`wbc.solvers.joint_limits`: ``q_min``,
        ``q_max``, ``qd_max``; only where the solver takes inequalities). Default False.
    tau_max : float or (na,), optional, keyword-only
        Torque limits [N m] instead of the model's.
    force_sigma : float, optional, keyword-only
        σ_f [N] of the force prior; default ``m |g| / nc`` (one contact's share of the
        weight, nc the active contacts; also on a fixed base, where the prior's mean is
        zero).
    solver_options : dict, optional, keyword-only
        For a solver given by name.
    active : sequence of str, optional, keyword-only
        The contact frames active at the start (:meth:`set_active`); None: all of them.
    """

    def __init__(
        self,
        model,
        prior: Prior,
        tasks: Sequence[Task] = (),
        solver: Solver | str = "qp",
        limits: Limits | Callable | None = None,
        *,
        contacts: ContactSet,
        dt: float | None = None,
        torque_limits: bool = True,
        joint_limits: bool = False,
        tau_max=None,
        force_sigma: float | None = None,
        solver_options: dict | None = None,
        active: Sequence[str] | None = None,
    ):
        if isinstance(solver, str) and solver in _REFUSED:
            raise InvalidInputError(
                "solver", f"{solver!r} cannot control a floating base: " + _REFUSED[solver]
            )
        if isinstance(solver, Solver) and solver.name in _REFUSED:
            raise InvalidInputError(
                "solver",
                f"{solver.name!r} cannot control a floating base: " + _REFUSED[solver.name],
            )
        if not isinstance(contacts, ContactSet):
            raise InvalidInputError(
                "contacts", f"expected a wbc.robots.ContactSet, got {type(contacts).__name__}"
            )
        for name, flag in (("torque_limits", torque_limits), ("joint_limits", joint_limits)):
            if not isinstance(flag, bool | np.bool_):
                raise InvalidInputError(name, f"expected True or False, got {flag!r}")
        # The base class checks the model, prior, tasks, solver and dt; the limits over x are
        # kept here (the base class would check them against a solver over q̈).
        super().__init__(model, prior, tasks, solver, None, dt=dt, solver_options=solver_options)
        solver = self._solver
        self._mode = _mode_of(solver)
        if limits is not None:
            if not (isinstance(limits, Limits) or callable(limits)):
                raise InvalidInputError(
                    "limits", f"expected Limits or a callable, got {type(limits).__name__}"
                )
            if self._mode != "limits":
                raise InvalidInputError(
                    "limits",
                    f"solver {solver.name!r} cannot enforce inequality limits; use 'qp' or "
                    "drop them",
                )
        self._limits = limits
        self._contacts = contacts
        nv = int(model.nv)
        self._nv = nv
        self._nu = int(model.n_base) if getattr(model, "is_floating", False) else 0
        self._na = nv - self._nu
        nc, nf = contacts.nc, contacts.nf
        self._nx = nv + nf
        weight = float(model.total_mass) * float(np.linalg.norm(model.gravity))
        self._weight = weight
        self._up = -np.asarray(model.gravity, dtype=float) / np.linalg.norm(model.gravity)
        self._sigma_given = force_sigma is not None
        if force_sigma is None:
            force_sigma = weight / nc
        self.force_sigma = as_positive("force_sigma", force_sigma)
        self._f_var = np.full(nf, self.force_sigma**2)  # the force prior's variances (nf,)
        self._torque_limits = bool(torque_limits)
        self._joint_limits = bool(joint_limits)
        nu = self._nu
        self._q_lim = (
            np.asarray(model.q_min)[nu + 1 if nu else 0 :],
            np.asarray(model.q_max)[nu + 1 if nu else 0 :],
            np.asarray(model.qd_max)[nu:],
        )
        tmax = np.asarray(model.tau_max, dtype=float)[self._nu :] if tau_max is None else tau_max
        try:
            tmax = np.broadcast_to(np.asarray(tmax, dtype=float), (self._na,)).copy()
        except ValueError as exc:
            raise ShapeError(
                "tau_max", f"expected a scalar or ({self._na},), got {np.shape(tau_max)}"
            ) from exc
        if np.isnan(tmax).any() or (tmax < 0).any():
            raise InvalidInputError("tau_max", "expected torque limits >= 0 [N m]")
        self._tau_max = tmax
        self._tau_rows = np.flatnonzero(np.isfinite(tmax))
        # the friction/normal-force rows of ContactSet.friction_rows, by contact
        counts = [contacts.n_facets + 1 + math.isfinite(c.f_max) for c in contacts.contacts]
        self._g_owner = np.repeat(np.arange(nc), counts)
        self._normals = np.array([c.normal for c in contacts.contacts], dtype=float)  # (nc, 3)
        self._mu = np.array([c.mu for c in contacts.contacts], dtype=float)  # (nc,)
        self._auto_anchor = contacts.anchors is None
        self._anchored = False
        self._to_anchor = np.zeros(nc, dtype=bool)
        self._active = np.ones(nc, dtype=bool)
        self._apply_active(contacts.frames if active is None else active, param="active")
        self._positions = self._rows_now = None
        self._prepare_rows()
        self.last_rows = None
        self.last_forces = np.zeros((nc, 3))
        self.n_ticks = 0
        self.n_cone_violations = 0
        self.last_rows_time = 0.0

    # ------------------------------------------------------------------ attributes
    @property
    def contacts(self) -> ContactSet:
        return self._contacts

    @property
    def mode(self) -> str:
        """How the rows reach the solver: ``"limits"``, ``"equalities"`` or ``"terms"``."""
        return self._mode

    @property
    def nx(self) -> int:
        """Size of ``x = (q̈, f)``: nv + 3 nc."""
        return self._nx

    @property
    def f_static(self) -> np.ndarray:
        """The force prior's mean (nf,) [N]: the weight shared equally between the active
        contacts (zero on a fixed base and for inactive contacts)."""
        return self._f_static.copy()

    @property
    def active(self) -> tuple[str, ...]:
        """The active contact frames, in the order of ``contacts.frames``."""
        return tuple(f for f, a in zip(self._contacts.frames, self._active) if a)

    def set_active(self, frames: Sequence[str]) -> None:
        """Make exactly ``frames`` (a subset of ``contacts.frames``, at least one) the active
        contacts from the next tick on (module docstring). A contact that becomes active is
        anchored where its point is at that tick (where ``contacts.kp > 0``); one that stays
        active keeps its anchor.

        Raises
        ------
        UnknownNameError
            A frame that is not one of the contacts.
        InvalidInputError
            No frame, or not a sequence of names.
        """
        self._apply_active(frames, param="frames")

    def _apply_active(self, frames, *, param: str) -> None:
        known = self._contacts.frames
        if isinstance(frames, str) or not all(isinstance(f, str) for f in frames):
            raise InvalidInputError(param, f"expected a sequence of contact frames, got {frames!r}")
        for f in frames:
            if f not in known:
                raise UnknownNameError(param, f, list(known))
        mask = np.array([f in set(frames) for f in known])
        if not mask.any():
            raise InvalidInputError(param, "expected at least one active contact")
        self._to_anchor |= mask & ~self._active
        self._active = mask
        n_on = int(mask.sum())
        share = self._weight / n_on if self._nu else 0.0  # a fixed base carries the weight
        self._f_static = (mask[:, None] * (share * self._up)).reshape(-1)  # (nf,)
        if not self._sigma_given:  # one active contact's share of the weight
            self.force_sigma = self._weight / n_on
            self._f_var = np.full(self._contacts.nf, self.force_sigma**2)
        self._off = np.flatnonzero(~mask)
        self._g_rows = np.flatnonzero(mask[self._g_owner])
        self._groups_cache = self._groups(self._model)
        self._prepare_reduction()

    def reset(self) -> None:
        """Re-anchor the contacts at the next tick (where no anchors were given) and
        reset the cone counts."""
        self._anchored = False
        self.n_ticks = 0
        self.n_cone_violations = 0

    def __repr__(self) -> str:
        return (
            f"WholeBodyController(prior={self._prior!r}, tasks={list(self.task_names)}, "
            f"solver={self._solver.name!r}, contacts={list(self._contacts.frames)}, "
            f"dt={self._dt})"
        )

    # ------------------------------------------------------------------ the problem
    def _groups(self, model) -> list[tuple[str, np.ndarray]]:
        """The active contact points grouped by the rigid body that carries them (their Pinocchio
        parent joint): ``("body", indices)`` for three or more non-collinear points, whose
        3 k rows have rank 6; ``("svd", indices)`` for the others (one point: its 3 rows;
        two: rank 5), reduced by an SVD every tick."""
        pm = getattr(model, "pin_model", None)
        frames = self._contacts.frames
        on = np.flatnonzero(self._active)
        if pm is None:  # a stand-in model: one SVD of all the rows
            return [("svd", on)]
        by_joint: dict[int, list[int]] = {}
        for i in on:
            frame = frames[i]
            fr = pm.frames[model.frame_id(frame)]
            by_joint.setdefault(int(fr.parentJoint), []).append(i)
        groups = []
        for idx in by_joint.values():
            local = np.array(
                [pm.frames[model.frame_id(frames[i])].placement.translation for i in idx]
            )  # positions in the parent joint's frame: constant
            span = local[1:] - local[0]
            rigid = len(idx) >= 3 and np.linalg.matrix_rank(span, tol=1e-6) >= 2
            groups.append(("body" if rigid else "svd", np.array(idx, dtype=np.intp)))
        return groups

    def _prepare_reduction(self) -> None:
        """The constant parts of the reduction of the contact rows (:meth:`_equalities`):
        ``T`` (6 G, nf) with ``T J_c`` the summed and moment rows of the G rigid bodies."""
        body = [idx for kind, idx in self._groups_cache if kind == "body"]
        self._svd_groups = [idx for kind, idx in self._groups_cache if kind == "svd"]
        nf = self._contacts.nf
        T = np.zeros((6 * len(body), nf))
        pts, avg_rows, skew = [], [], []
        # [r]× = [[0, −z, y], [z, 0, −x], [−y, x, 0]]: flat positions in T of −z, y, z, −x, −y, x
        for g, idx in enumerate(body):
            for i in idx:
                T[6 * g : 6 * g + 3, 3 * i : 3 * i + 3] = np.eye(3)
                r0, c0 = 6 * g + 3, 3 * i
                cells = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
                skew += [(r0 + a) * nf + c0 + b for a, b in cells]
                pts.append(int(i))
                avg_rows.append(g)
        self._T = T
        self._body_points = tuple(self._contacts.frames[i] for i in pts)
        self._body_index = np.array(pts, dtype=np.intp)
        G = len(body)
        avg = np.zeros((G, len(pts)))
        for j, g in enumerate(avg_rows):
            avg[g, j] = 1.0
        avg /= np.maximum(avg.sum(axis=1, keepdims=True), 1.0)
        self._centroid = avg[avg_rows] if pts else np.zeros((0, 0))  # (k, k): p → its centroid
        self._skew = np.array(skew, dtype=np.intp)
        self._body_group = np.array(avg_rows, dtype=np.int64)  # (k,): each point's body
        self._n_body = G

    def _prepare_rows(self) -> None:
        """The constant parts of :meth:`_rows`: the contact points grouped by the Pinocchio
        joint that carries them (their positions in its frame), the friction rows ``[0,
        G_f]`` and ``h``; ``self._by_joint`` is None for a model without Pinocchio.

        With a Pinocchio model the contact rows are computed from these (one Jacobian per
        joint, transported to the points), not by :meth:`ContactSet.rows`: a ``ContactSet``
        subclass that overrides ``rows`` is not called then (its ``friction_rows`` are)."""
        model, contacts = self._model, self._contacts
        pm = getattr(model, "pin_model", None)
        self._by_joint = None
        if pm is None or getattr(model, "pin_data", None) is None:
            return
        frames = [pm.frames[model.frame_id(f)] for f in contacts.frames]
        parents = [int(fr.parentJoint) for fr in frames]
        joints = tuple(dict.fromkeys(parents))
        grp = np.array([joints.index(j) for j in parents], dtype=np.int64)
        local = np.array([fr.placement.translation for fr in frames], dtype=float)  # (nc, 3)
        G_f, h = contacts.friction_rows()
        G = np.zeros((G_f.shape[0], self._nx))
        G[:, self._nv :] = G_f
        G.setflags(write=False)
        h.setflags(write=False)
        self._by_joint = (joints, grp, np.ascontiguousarray(local), G, h)

    def _rows(self, model) -> WholeBodyRows:
        """``contacts.rows(model)`` (:class:`~wbc.robots.WholeBodyRows`), computed from the
        Jacobian, velocity and acceleration of the joint that carries each contact point (one
        Pinocchio read of each per joint instead of a Jacobian and an acceleration per point;
        the points are rigidly attached: ``J_i = J_lin − [r_i]× J_ang``, the drift
        ``a + α × r_i + ω × (v + ω × r_i)``; :func:`wbc.solvers._kernels._wb_contact_rows`),
        or ``contacts.rows`` itself for a model without Pinocchio."""
        contacts = self._contacts
        if self._by_joint is None:
            return contacts.rows(model)
        joints, grp, local, G, h = self._by_joint
        pm, pd = model.pin_model, model.pin_data
        nv, nu = self._nv, self._nu
        ng = len(joints)
        J6 = np.empty((ng, 6, nv))
        VA = np.empty((ng, 12))
        R = np.empty((ng, 3, 3))
        O = np.empty((ng, 3))
        for g, j in enumerate(joints):
            J6[g] = pin.getJointJacobian(pm, pd, j, _LWA)
            VA[g, :6] = pin.getVelocity(pm, pd, j, _LWA).vector
            VA[g, 6:] = pin.getAcceleration(pm, pd, j, _LWA).vector
            M = pd.oMi[j]
            R[g] = M.rotation
            O[g] = M.translation
        kp = float(contacts.kp)
        anchors = contacts.anchors if kp > 0.0 else None
        anchored = anchors is not None
        J, drift, P, target = _kernels.wb_contact_rows(
            J6,
            VA,
            R,
            O,
            grp,
            local,
            np.ascontiguousarray(model.qd, dtype=float),
            float(contacts.kd),
            kp,
            np.ascontiguousarray(anchors, dtype=float) if anchored else _NO_ANCHORS,
            anchored,
        )
        self._positions = P
        MJ = np.empty((nv, self._nx))  # [M, −J_cᵀ]: its first nu rows are A_dyn, the rest tau_A
        MJ[:, :nv] = model.mass_matrix()
        np.negative(J.T, out=MJ[:, nv:])
        hq = model.nonlinear_effects()
        return WholeBodyRows(
            nv=nv,
            nu=nu,
            nf=contacts.nf,
            A_dyn=MJ[:nu],
            b_dyn=-hq[:nu],
            b_contact=target,
            G=G,
            h=h.copy(),
            tau_A=MJ[nu:],
            tau_b=hq[nu:],
            J=J,
            drift=drift,
            frames=contacts.frames,
            positions=P if anchored else None,
        )

    def _equalities(self, rows) -> tuple[np.ndarray, np.ndarray]:
        """``(A (nu + r, nx), b)``: the dynamics rows, and the contact rows reduced to their
        least-squares equivalent of full row rank r.

        For the k ≥ 3 points of one rigid body, ``J_g = C_g J_6`` with ``J_6`` the body's
        (6, nv) Jacobian at the points' centroid ``c`` and ``C_g = [I, −[r_i]×]`` (3 k, 6),
        ``r_i = p_i − c``: the rows ``C_gᵀ J_g q̈ = C_gᵀ b_g`` (the summed rows ``Σ J_i`` and
        the moment rows ``Σ r_i × J_i``, 6 of them) are the normal equations of the least-
        squares solution of ``J_g q̈ = b_g``, exact where the rows are consistent. Other
        points are reduced by an SVD of their rows (rank ``RANK_RTOL``). Inactive contacts
        have no contact rows but three rows ``f_c = 0`` each, last. Every row is then scaled to
        unit norm.
        """
        nv, nu = self._nv, self._nu
        n6 = self._T.shape[0]  # 6 rows per rigid body
        if self._svd_groups:
            parts_A, parts_b = [rows.A_dyn[:, :nv]], [rows.b_dyn]
            if n6:
                T = self._moment_map(rows)
                parts_A.append(T @ rows.J)
                parts_b.append(T @ rows.b_contact)
            for idx in self._svd_groups:
                rsel = (3 * idx[:, None] + np.arange(3)).ravel()
                Jg, bg = rows.J[rsel], rows.b_contact[rsel]
                U, sv, Vt = np.linalg.svd(Jg, full_matrices=False)
                k = int(np.count_nonzero(sv > RANK_RTOL * sv[0])) if sv.size and sv[0] > 0 else 0
                parts_A.append(sv[:k, None] * Vt[:k])
                parts_b.append(U[:, :k].T @ bg)
            b = np.concatenate(parts_b)
            A = np.zeros((b.shape[0], self._nx))
            A[:, :nv] = np.concatenate(parts_A)
            A[:nu, nv:] = rows.A_dyn[:, nv:]
        elif not self._off.size:  # rigid bodies only (the soles), all active: one kernel
            P = rows.positions
            if P is None:
                P = self._positions if rows is self._rows_now else None
            if P is None:
                P = self._contacts.positions(self._model)
            A, b, unit = _kernels.wb_equalities(
                np.ascontiguousarray(rows.A_dyn),
                np.ascontiguousarray(rows.b_dyn),
                np.ascontiguousarray(rows.J),
                np.ascontiguousarray(rows.b_contact),
                np.ascontiguousarray(P, dtype=float),
                self._body_index.astype(np.int64, copy=False),
                self._body_group,
                self._n_body,
                self._nx,
            )
            self._A_norm = unit  # the scaled rows' norms: 1 (0 for a zero row)
            return A, b
        else:  # rigid bodies only (the soles): the rows written in place
            A = np.zeros((nu + n6, self._nx))
            b = np.empty(nu + n6)
            A[:nu] = rows.A_dyn
            b[:nu] = rows.b_dyn
            if n6:
                T = self._moment_map(rows)
                A[nu:, :nv] = T @ rows.J
                b[nu:] = T @ rows.b_contact
        n_off = 3 * self._off.size
        if n_off:  # the inactive contacts' forces: f_c = 0
            Z = np.zeros((n_off, self._nx))
            cols = nv + (3 * self._off[:, None] + np.arange(3)).ravel()
            Z[np.arange(n_off), cols] = 1.0
            A = np.vstack((A, Z))
            b = np.concatenate((b, np.zeros(n_off)))
        # unit rows: the dynamics rows are in [N], the contact rows in [m/s²] and the moment
        # rows in [m²/s²]; scaled alike, a near-exact term is as well conditioned as the
        # geometry allows (the solution set is the same)
        norms = np.sqrt(np.einsum("ij,ij->i", A, A))
        unit = norms > 0.0
        norms[~unit] = 1.0
        self._A_norm = unit.astype(float)  # the scaled rows' norms: 1 (0 for a zero row)
        A /= norms[:, None]
        b /= norms
        return A, b

    def _moment_map(self, rows) -> np.ndarray:
        """``T`` (6 G, nf) at this tick: the summed and moment rows of the rigid bodies,
        ``r_i = p_i − c`` from the points' positions (those the rows used, else read)."""
        P = rows.positions
        if P is None:
            P = self._contacts.positions(self._model)
        P = P[self._body_index]  # (k, 3)
        R = P - self._centroid @ P  # r_i = p_i − c
        T = self._T.copy()
        # [r]× = [[0, −z, y], [z, 0, −x], [−y, x, 0]]: −z, y, z, −x, −y, x at self._skew
        T.flat[self._skew] = (R[:, _SKEW_AXES] * _SKEW_SIGNS).ravel()
        return T

    def _build(self, t: float) -> Problem:
        model = self._model
        g = self._prior.compute_prior(model, t)
        nv, nx = self._nv, self._nx
        if not isinstance(g, Gaussian):
            raise InvalidInputError(
                "prior", f"compute_prior returned {type(g).__name__}, expected a Gaussian"
            )
        # N((μ_q, f_static), [Σ_q, 0; 0, σ_f² I]): one compiled pass (Gaussian.join_diagonal)
        prior = g.join_diagonal(self._f_static, self._f_var, name="prior")
        # the terms over q̈ (nv columns); the Problem pads them with zeros for f as it stacks
        # them (pad=True: no padded copies)
        terms = [task.compute_term(model, t) for task in self._tasks if task.is_active(t)]
        for term in terms:
            if not (isinstance(term, TaskTerm) and term.J.shape[1] == nv):
                raise ShapeError(
                    "tasks",
                    f"a term over q̈ ({nv} columns) expected, got {term!r} from compute_term",
                )
        c1 = perf_counter()
        contacts = self._contacts
        if not self._anchored:
            if self._auto_anchor and contacts.kp > 0.0:
                contacts.hold(model)
            self._anchored = True
            self._to_anchor[:] = False
        elif self._to_anchor.any():  # newly active contacts: anchored where they are
            if contacts.kp > 0.0 and contacts.anchors is not None:
                anchors = contacts.anchors
                for i in np.flatnonzero(self._to_anchor):
                    anchors[i] = model.frame_position(contacts.frames[i])
                contacts.hold(model, anchors)
            self._to_anchor[:] = False
        rows = self._rows_now = self._rows(model)
        A, b = self._equalities(rows)
        self.last_rows = rows
        self._A, self._b = A, b
        self.last_rows_time = perf_counter() - c1
        if self._mode == "terms":
            nu = self._nu
            eps = EQUALITY_VARIANCE
            eq = []
            for name, lo, hi in (("dynamics", 0, nu), ("contacts", nu, A.shape[0])):
                if hi > lo:
                    target = Gaussian(b[lo:hi], eps * np.eye(hi - lo), name=name)
                    eq.append(TaskTerm(name, A[lo:hi], np.zeros(hi - lo), target))
            problem = Problem(prior, eq + terms, pad=True)
        elif self._mode == "equalities":
            problem = Problem(prior, terms, Limits(A=A, b=b), pad=True)
        else:
            g = self._g_rows
            ng = g.size
            nt = self._tau_rows.size if self._torque_limits else 0
            G_all = np.empty((ng + 2 * nt, nx))  # [friction; τ(x) <= tau_max; −τ(x) <= tau_max]
            h_all = np.empty(ng + 2 * nt)
            code = _kernels.wb_inequalities(
                rows.G,
                rows.h,
                g,
                rows.tau_A,
                rows.tau_b,
                self._tau_rows if nt else _NO_ROWS,
                self._tau_max,
                G_all,
                h_all,
            )
            if code:  # pragma: no cover - the controller's own arrays always fit
                raise ShapeError("rows", "the friction or torque rows do not fit x = (q̈, f)")
            lo = hi = None
            if self._joint_limits:
                nu, nq0 = self._nu, self._nu + 1 if self._nu else 0
                jl = joint_limits(
                    model.q[nq0:],
                    model.qd[nu:],
                    self._dt,
                    q_min=self._q_lim[0],
                    q_max=self._q_lim[1],
                    qd_max=self._q_lim[2],
                )
                lo, hi = np.full(nx, -np.inf), np.full(nx, np.inf)
                lo[nu:nv], hi[nu:nv] = jl.qdd_min, jl.qdd_max
            lim = Limits(qdd_min=lo, qdd_max=hi, G=G_all, h=h_all, A=A, b=b)
            user = self._limits
            if user is not None and not isinstance(user, Limits):
                user = user(model, t, self._dt)
            if user is not None:
                if user.n is not None and user.n != nx:
                    raise ShapeError(
                        "limits", f"the limits are for {user.n} variables, x = (q̈, f) has {nx}"
                    )
                lim = lim & user
            problem = Problem(prior, terms, lim, pad=True)
        b_all, mu = problem.b, problem.mu_q
        if not math.isfinite(sum(b_all.tolist()) + sum(mu.tolist())):
            self._diagnose(problem, t)
        return problem

    def problem(self, t: float, q, qd) -> Problem:
        """Update the model with ``(q (nq,), qd (nv,))`` and build the Problem over
        ``x = (q̈, f)`` of time ``t`` [s] (no solve)."""
        self._model.update(q, qd)
        return self._build(_time(t))

    # ------------------------------------------------------------------ the tick
    def step(self, t: float, q, qd) -> Command:
        """One tick at time ``t`` [s] and state ``q`` (nq,), ``qd`` (nv,):
        ``(qdd (nv,) [rad/s², m/s²], tau (na,) [N m], solution)`` (class docstring).

        Raises
        ------
        SolverError
            The solver failed, or its answer violates the equality rows beyond
            :data:`EQUALITY_TOL` (status ``"inaccurate"``).
        NonFiniteError
            The state or a part of the problem is not finite.
        """
        t = _time(t)
        c0 = perf_counter()
        model = self._model
        model.update(q, qd)
        c1 = perf_counter()
        try:
            problem = self._build(t)
        except SolverError as exc:  # joint_limits: a state no acceleration brings back
            raise _with_context(exc, f"at t = {t:.6g} s") from exc
        c2 = perf_counter()
        try:
            sol = self._solver.solve(problem)
        except SolverError as exc:
            self._diagnose(problem, t)
            raise _with_context(exc, f"at t = {t:.6g} s") from exc
        except NotPSDError as exc:
            self._diagnose(problem, t)
            detail = str(exc)[len(exc.param) + 2 :]
            raise NotPSDError(exc.param, f"at t = {t:.6g} s: {detail}") from exc
        c3 = perf_counter()
        x = np.ascontiguousarray(sol.qdd, dtype=float)
        rows = self.last_rows
        # per row |A_i x − b_i| / (‖A_i‖ ‖x‖ + |b_i|), ‖A_i‖ = 1 or 0; τ = tau_A x + tau_b;
        # the exact cone margins μ f_n − ‖f_t‖ (ContactSet.cone_margin): one kernel
        worst, tau, margin = _kernels.wb_tick_checks(
            self._A,
            self._b,
            self._A_norm,
            x,
            np.ascontiguousarray(rows.tau_A),
            np.ascontiguousarray(rows.tau_b),
            self._normals,
            self._mu,
            self._nv,
        )
        if not worst <= EQUALITY_TOL:
            raise SolverError(
                f"at t = {t:.6g} s: solver {self._solver.name!r} returned an x = (q̈, f) that "
                f"violates the dynamics/contact rows by {worst:.3g} of a row's scale "
                f"(tolerance {EQUALITY_TOL:g})",
                problem=problem,
                status="inaccurate",
            )
        nv = self._nv
        f = x[nv:].reshape(-1, 3)
        violated = bool((margin[self._active] < -CONE_TOL).any())
        self.n_ticks += 1
        self.n_cone_violations += violated
        self.last_forces = f
        sol.info.update(
            forces=f,
            cone_margin=margin,
            cone_violated=violated,
            equality_residual=worst,
            mode=self._mode,
        )
        c4 = perf_counter()
        self.last_timing = (c1 - c0, c2 - c1, c3 - c2, c4 - c3)
        return Command(x[:nv], tau, sol)
