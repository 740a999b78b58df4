"""Contact rows of a floating-base robot, as plain matrices over ``x = (q̈, f)``.

For a set of active point contacts ``c = 1..nc`` (a foot as its four sole corners, a hand as
one point) with world forces ``f_c`` (3,) [N] the environment exerts on the robot at the
contact point, the dynamics of the robot are

    M q̈ + h = Sᵀ τ + J_cᵀ f,        f = (f_1, …, f_nc) (3 nc,),

with ``J_c`` (3 nc, nv) the stacked translational Jacobians of the contact points (world axes).
Split into the unactuated rows ``u`` (the floating base's first 6) and the actuated rows
``a``, and with the decision variable ``x = (q̈ (nv,), f (3 nc,))`` (nx = nv + 3 nc):

* floating-base dynamics (6 rows):  ``[M_u, −J_{c,u}ᵀ] x = −h_u``;
* contact constraints (3 nc rows): ``[J_c, 0] x = −J̇_c q̇ − K_p e − K_d ė``: the contact points
  do not accelerate, stabilised towards their anchors (``e = p − p_anchor``, ``ė = J_c q̇``);
* friction (a pyramid of ``k`` facets inscribed in each cone ``‖f_t‖ ≤ μ f_n``) and unilateral
  normal forces ``f_n ≥ f_min`` (and ``f_n ≤ f_max`` where given): ``G x ≤ h``;
* torques: ``τ = [M_a, −J_{c,a}ᵀ] x + h_a`` (na,).

:class:`ContactSet` builds these at the state of a :class:`~wbc.robots.RobotModel`'s last
``update`` as a :class:`WholeBodyRows`; the solvers see matrices only. A fixed-base model has
no unactuated rows (0 rows of dynamics; every joint actuated).
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wbc._validation import as_vector
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError
from wbc.robots._pin import pin

#: Pinocchio's world-aligned frame (the axes of every contact row).
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

__all__ = ["ContactSet", "PointContact", "WholeBodyRows", "friction_pyramid"]


def _real(param: str, value) -> float:
    """A finite real number given as a number (not a bool or a string)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(param, f"expected a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or v == -math.inf:
        raise InvalidInputError(param, f"expected a number, got {v}")
    return v


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (t1, t2) with (t1, t2, n) right-handed and orthonormal."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = a - n * float(n @ a)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def friction_pyramid(normal, mu: float, n_facets: int = 4) -> np.ndarray:
    """Rows ``C`` (n_facets, 3) of the friction pyramid inscribed in the cone
    ``‖f_t‖ ≤ mu f_n`` (``f_n = normal · f``): ``C f ≤ 0``.

    Facet ``i`` has the outward tangential direction ``d_i = cos θ_i t1 + sin θ_i t2``,
    ``θ_i = 2 π i / n_facets``; its row is ``d_i − mu cos(π / n_facets) normal``, so the
    pyramid is the regular polygon with its vertices on the cone: every force in it lies in
    the cone, and every force within the cone of ``mu cos(π / n_facets)`` lies in it.
    """
    n = np.asarray(as_vector("normal", normal, 3), dtype=float)
    norm = float(np.linalg.norm(n))
    if not norm > 0.0:
        raise InvalidInputError("normal", "expected a non-zero normal")
    mu = _real("mu", mu)
    if not mu > 0.0:
        raise InvalidInputError("mu", f"expected a friction coefficient > 0, got {mu}")
    if isinstance(n_facets, bool) or not isinstance(n_facets, numbers.Integral) or n_facets < 3:
        raise InvalidInputError("n_facets", f"expected an integer >= 3, got {n_facets!r}")
    n = n / norm
    t1, t2 = _tangents(n)
    theta = 2.0 * math.pi * np.arange(n_facets) / n_facets
    d = np.cos(theta)[:, None] * t1 + np.sin(theta)[:, None] * t2
    return d - mu * math.cos(math.pi / n_facets) * n


@dataclass(frozen=True)
class PointContact:
    """A point contact: a frame of the robot touching a surface.

    Parameters
    ----------
    frame
        The contact point: a frame of the robot model (e.g. a sole corner).
    mu
        Friction coefficient (> 0) of the surface.
    normal
        Unit normal (3,) of the surface in world axes, pointing towards the robot (the
        direction of the normal force on the robot); default up.
    f_min, f_max
        Bounds [N] of the normal force ``normal · f``: ``f_min ≥ 0`` (unilateral), ``f_max``
        ``inf`` for none.
    """

    frame: str
    mu: float = 0.7
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    f_min: float = 0.0
    f_max: float = math.inf

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise InvalidInputError("frame", f"expected a frame name, got {self.frame!r}")
        mu = _real("mu", self.mu)
        if not (math.isfinite(mu) and mu > 0.0):
            raise InvalidInputError("mu", f"expected a finite friction coefficient > 0, got {mu}")
        n = np.asarray(as_vector("normal", self.normal, 3), dtype=float)
        norm = float(np.linalg.norm(n))
        if not norm > 0.0:
            raise InvalidInputError("normal", "expected a non-zero normal")
        f_min, f_max = _real("f_min", self.f_min), _real("f_max", self.f_max)
        if not (math.isfinite(f_min) and f_min >= 0.0):
            raise InvalidInputError("f_min", f"expected a finite force >= 0 [N], got {f_min}")
        if not f_max > f_min:
            raise InvalidInputError("f_max", f"expected f_max > f_min = {f_min} [N], got {f_max}")
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "normal", tuple(float(v) for v in n / norm))
        object.__setattr__(self, "f_min", f_min)
        object.__setattr__(self, "f_max", f_max)


@dataclass(frozen=True, eq=False)
class WholeBodyRows:
    """The rows of a floating-base whole-body problem over ``x = (q̈, f)``, at one state.

    Sizes: ``nv`` (velocity), ``nu`` (unactuated: 6 for a floating base, 0 for a fixed
    one), ``na = nv − nu`` (actuated), ``nc`` contacts, ``nf = 3 nc``, ``nx = nv + nf``.
    ``f`` stacks the contacts' world forces on the robot, contact ``c`` at ``x[nv + 3c : nv +
    3c + 3]`` [N].

    Attributes
    ----------
    A_dyn (nu, nx), b_dyn (nu,)
        Floating-base dynamics ``M_u q̈ − J_{c,u}ᵀ f = −h_u`` [N, N m].
    A_contact (nf, nx), b_contact (nf,)
        Contact constraints ``J_c q̈ = −J̇_c q̇ − K_p e − K_d ė`` [m/s²].
    A_eq (nu + nf, nx), b_eq (nu + nf,)
        Both, stacked (dynamics first).
    G (ng, nx), h (ng,)
        Friction pyramids and normal-force bounds, ``G x ≤ h``: per contact ``k`` facet
        rows (``h = 0``), one row ``−f_n ≤ −f_min``, and ``f_n ≤ f_max`` where finite.
    tau_A (na, nx), tau_b (na,)
        Torques ``τ = tau_A x + tau_b`` [N m]: ``[M_a, −J_{c,a}ᵀ]``, ``h_a``.
    J (nf, nv), drift (nf,)
        The contact Jacobian ``J_c`` and ``J̇_c q̇`` [m/s²].
    frames
        The contact frames, in the order of ``f``.
    positions (nc, 3) or None
        The contact points' positions [m] where the rows used them (the anchors' term), else
        None (:meth:`ContactSet.positions` computes them).
    """

    nv: int
    nu: int
    nf: int
    A_dyn: np.ndarray
    b_dyn: np.ndarray
    b_contact: np.ndarray
    G: np.ndarray
    h: np.ndarray
    tau_A: np.ndarray
    tau_b: np.ndarray
    J: np.ndarray
    drift: np.ndarray
    frames: tuple[str, ...]
    positions: np.ndarray | None = None

    # A_contact, A_eq and b_eq are made on first access (a control tick reads J and the
    # right-hand sides; the stacked matrices are for inspection and tests).
    @functools.cached_property
    def A_contact(self) -> np.ndarray:
        """``[J_c, 0]`` (nf, nx)."""
        A = np.zeros((self.nf, self.nv + self.nf))
        A[:, : self.nv] = self.J
        return A

    @functools.cached_property
    def A_eq(self) -> np.ndarray:
        """``[A_dyn; A_contact]`` (nu + nf, nx)."""
        return np.vstack((self.A_dyn, self.A_contact))

    @functools.cached_property
    def b_eq(self) -> np.ndarray:
        """``[b_dyn; b_contact]`` (nu + nf,)."""
        return np.concatenate((self.b_dyn, self.b_contact))

    @property
    def nx(self) -> int:
        """Size of ``x = (q̈, f)``."""
        return self.nv + self.nf

    @property
    def na(self) -> int:
        """Number of actuated joints (size of ``τ``)."""
        return self.nv - self.nu

    @property
    def nc(self) -> int:
        """Number of point contacts."""
        return self.nf // 3

    def torque_limits(self, tau_max) -> tuple[np.ndarray, np.ndarray]:
        """``(G (2 na, nx), h (2 na,))`` with ``G x ≤ h`` iff ``−tau_max ≤ τ(x) ≤ tau_max``
        (``tau_max`` [N m] a scalar or (na,); ``inf`` entries give rows ``0 ≤ inf``: drop
        them where a solver needs finite bounds)."""
        t = np.broadcast_to(np.asarray(tau_max, dtype=float), (self.na,))
        if np.isnan(t).any() or (t < 0).any():
            raise InvalidInputError("tau_max", "expected torque limits >= 0 [N m]")
        return (
            np.vstack((self.tau_A, -self.tau_A)),
            np.concatenate((t - self.tau_b, t + self.tau_b)),
        )

    @property
    def tau_map(self) -> tuple[np.ndarray, np.ndarray]:
        """``(tau_A, tau_b)``: ``τ = tau_A x + tau_b``."""
        return self.tau_A, self.tau_b

    def _x(self, x) -> np.ndarray:
        return np.asarray(as_vector("x", x, self.nx), dtype=float)

    def split(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(q̈ (nv,), f (nc, 3))`` of ``x`` (nx,)."""
        x = self._x(x)
        return x[: self.nv], x[self.nv :].reshape(-1, 3)

    def torques(self, x) -> np.ndarray:
        """The actuated torques ``τ`` (na,) [N m] of ``x``."""
        return self.tau_A @ self._x(x) + self.tau_b


class ContactSet:
    """The active contacts of a robot, and the rows they give at the current state.

    Parameters
    ----------
    contacts
        The point contacts (distinct frames).
    n_facets : int, keyword-only
        Facets of each friction pyramid (≥ 3).
    kp, kd : float, keyword-only
        Stabilisation gains [1/s²], [1/s] (≥ 0) of the contact constraint:
        ``J_c q̈ + J̇_c q̇ = −kp (p − p_anchor) − kd J_c q̇``. The position term needs
        anchors (:meth:`hold`); without them it is zero.

    Example::

        contacts = ContactSet.from_robot(robot, ("l_sole", "r_sole"), mu=0.8)
        model.update(q, qd)
        contacts.hold(model)                 # anchors: the points where they are now
        rows = contacts.rows(model)          # WholeBodyRows over x = (q̈, f)
    """

    def __init__(
        self,
        contacts: Sequence[PointContact],
        *,
        n_facets: int = 4,
        kp: float = 0.0,
        kd: float = 0.0,
    ):
        contacts = tuple(contacts)
        if not contacts or not all(isinstance(c, PointContact) for c in contacts):
            raise InvalidInputError("contacts", "expected a non-empty sequence of PointContact")
        frames = [c.frame for c in contacts]
        if len(set(frames)) != len(frames):
            raise InvalidInputError("contacts", f"expected distinct frames, got {frames}")
        if isinstance(n_facets, bool) or not isinstance(n_facets, int) or n_facets < 3:
            raise InvalidInputError("n_facets", f"expected an integer >= 3, got {n_facets!r}")
        for name, gain in (("kp", kp), ("kd", kd)):
            if not (math.isfinite(_real(name, gain)) and float(gain) >= 0.0):
                raise InvalidInputError(name, f"expected a finite gain >= 0, got {gain!r}")
        self._contacts = contacts
        self._frames = tuple(frames)
        self.n_facets = n_facets
        self.kp, self.kd = float(kp), float(kd)
        self._anchors: np.ndarray | None = None
        # The friction and normal-force rows on f are constant (world normals).
        nc = len(contacts)
        rows, rhs = [], []
        for c, contact in enumerate(contacts):
            n = np.asarray(contact.normal)
            block = np.zeros((n_facets + 2, 3 * nc))
            block[:n_facets, 3 * c : 3 * c + 3] = friction_pyramid(n, contact.mu, n_facets)
            block[n_facets, 3 * c : 3 * c + 3] = -n
            rows.append(block[: n_facets + 1])
            rhs.append(np.concatenate((np.zeros(n_facets), [-contact.f_min])))
            if math.isfinite(contact.f_max):
                block[n_facets + 1, 3 * c : 3 * c + 3] = n
                rows.append(block[n_facets + 1 :])
                rhs.append(np.array([contact.f_max]))
        self._G_f = np.vstack(rows)
        self._h = np.concatenate(rhs)
        self._G_cache: dict[int, np.ndarray] = {}
        self._ids_cache: tuple | None = None

    @classmethod
    def from_robot(
        cls,
        robot,
        surfaces: Sequence[str],
        *,
        mu: float = 0.7,
        normal=(0.0, 0.0, 1.0),
        f_min: float = 0.0,
        **options,
    ) -> ContactSet:
        """The point contacts of named contact surfaces of a robot (``robot.contact_frames``,
        e.g. ``("l_sole", "r_sole")``, four corners each), all with the same ``mu``,
        ``normal`` and ``f_min``; ``options`` as for the constructor."""
        if isinstance(surfaces, str):
            surfaces = (surfaces,)
        known = dict(robot.contact_frames)
        contacts = []
        for s in surfaces:
            if s not in known:
                raise UnknownNameError("surfaces", s, list(known))
            contacts += [PointContact(f, mu, normal, f_min) for f in known[s]]
        return cls(contacts, **options)

    # ------------------------------------------------------------------ description
    @property
    def contacts(self) -> tuple[PointContact, ...]:
        return self._contacts

    @property
    def frames(self) -> tuple[str, ...]:
        """The contact frames, in the order of ``f``."""
        return self._frames

    @property
    def nc(self) -> int:
        """Number of point contacts."""
        return len(self._contacts)

    @property
    def nf(self) -> int:
        """Size of ``f``: 3 nc."""
        return 3 * len(self._contacts)

    @property
    def anchors(self) -> np.ndarray | None:
        """The anchor positions (nc, 3) [m], or None."""
        return None if self._anchors is None else self._anchors.copy()

    def hold(self, model, anchors=None) -> ContactSet:
        """Set the anchors: ``anchors`` (nc, 3) [m], or the contact points' positions at
        the model's last update. Returns ``self``."""
        if anchors is None:
            anchors = np.array([model.frame_position(f) for f in self._frames])
        else:
            anchors = np.array(anchors, dtype=float)
            if anchors.shape != (self.nc, 3):
                raise ShapeError("anchors", f"expected shape ({self.nc}, 3), got {anchors.shape}")
            if not np.all(np.isfinite(anchors)):
                raise InvalidInputError("anchors", "expected finite positions")
        self._anchors = anchors
        return self

    # ------------------------------------------------------------------ the rows
    def friction_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G_f (ng, nf), h (ng,))``: the friction and normal-force rows on ``f`` alone."""
        return self._G_f.copy(), self._h.copy()

    def cone_margin(self, f) -> np.ndarray:
        """``mu f_n − ‖f_t‖`` (nc,) [N] of the forces ``f`` (nf,) or (nc, 3) against each
        exact friction cone: negative where a force is outside its cone."""
        f = np.asarray(f, dtype=float).reshape(self.nc, 3)
        out = np.empty(self.nc)
        for c, contact in enumerate(self._contacts):
            n = np.asarray(contact.normal)
            fn = float(f[c] @ n)
            out[c] = contact.mu * fn - float(np.linalg.norm(f[c] - fn * n))
        return out

    def _frame_ids(self, model) -> tuple[int, ...] | None:
        """The contact frames' Pinocchio indices in ``model`` (cached per model), or None for
        a model without ``pin_model`` / ``pin_data`` (a stand-in: its public methods are
        used)."""
        cache = self._ids_cache
        if cache is not None and cache[0] is model:
            return cache[1]
        if getattr(model, "pin_model", None) is None or getattr(model, "pin_data", None) is None:
            return None
        pm = model.pin_model
        ids = tuple(int(model.frame_id(f)) for f in self._frames)
        parents = np.array([int(pm.frames[i].parentJoint) for i in ids])
        joints = tuple(int(j) for j in dict.fromkeys(parents.tolist()))
        local = np.array([pm.frames[i].placement.translation for i in ids])  # (nc, 3)
        groups = []
        for j in joints:
            idx = np.flatnonzero(parents == j)
            contiguous = idx[-1] - idx[0] + 1 == idx.size
            where = slice(int(idx[0]), int(idx[-1]) + 1) if contiguous else idx
            groups.append((j, where, np.ascontiguousarray(local[idx])))
        self._ids_cache = (model, ids, tuple(groups))
        return ids

    def positions(self, model) -> np.ndarray:
        """The contact points' positions (nc, 3) [m] at the model's last update (from the
        placements of their parent joints: one Pinocchio read per rigid body)."""
        if self._frame_ids(model) is None:
            return np.array([model.frame_position(f) for f in self._frames])
        oMi = model.pin_data.oMi
        P = np.empty((self.nc, 3))
        for j, where, local in self._ids_cache[2]:
            M = oMi[j]
            p = local @ M.rotation.T
            p += M.translation
            P[where] = p
        return P

    def _G(self, nv: int) -> np.ndarray:
        """``[0, G_f]`` (ng, nv + nf), constant for a given nv (read-only)."""
        G = self._G_cache.get(nv)
        if G is None:
            G = np.zeros((self._G_f.shape[0], nv + self.nf))
            G[:, nv:] = self._G_f
            G.setflags(write=False)
            self._G_cache[nv] = G
        return G

    def rows(self, model) -> WholeBodyRows:
        """The :class:`WholeBodyRows` at the state of ``model``'s last ``update``."""
        nv = int(model.nv)
        nu = int(model.n_base) if getattr(model, "is_floating", False) else 0
        nf = self.nf
        ids = self._frame_ids(model)
        J = np.empty((nf, nv))
        drift = np.empty(nf)
        if ids is not None:  # Pinocchio directly: what frame_jacobian / frame_bias return
            pm, pd = model.pin_model, model.pin_data
            for k, fid in enumerate(ids):
                J[3 * k : 3 * k + 3] = pin.getFrameJacobian(pm, pd, fid, _LWA)[:3]
                drift[3 * k : 3 * k + 3] = pin.getFrameClassicalAcceleration(
                    pm, pd, fid, _LWA
                ).linear
        else:
            for k, f in enumerate(self._frames):
                J[3 * k : 3 * k + 3] = model.frame_jacobian(f)
                drift[3 * k : 3 * k + 3] = model.frame_bias(f)
        M, hq = model.mass_matrix(), model.nonlinear_effects()
        MJ = np.empty((nv, nv + nf))  # [M, −J_cᵀ]: its first nu rows are A_dyn, the rest tau_A
        MJ[:, :nv] = M
        np.negative(J.T, out=MJ[:, nv:])
        target = -drift
        if self.kd > 0.0:
            target -= self.kd * (J @ model.qd)
        P = None
        if self.kp > 0.0 and self._anchors is not None:
            P = self.positions(model)
            target -= self.kp * (P - self._anchors).reshape(-1)
        return WholeBodyRows(
            nv=nv,
            nu=nu,
            nf=nf,
            A_dyn=MJ[:nu],
            b_dyn=-hq[:nu],
            b_contact=target,
            G=self._G(nv),
            h=self._h.copy(),
            tau_A=MJ[nu:],
            tau_b=hq[nu:],
            J=J,
            drift=drift,
            frames=self._frames,
            positions=P,
        )

    def __repr__(self) -> str:
        return f"ContactSet({list(self._frames)}, n_facets={self.n_facets})"
