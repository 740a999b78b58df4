"""The record of a simulated run: a small dataclass of numpy arrays, saved as .npz."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wbc._io import atomic_open, check_fields, load_npz
from wbc.errors import FileFormatError, InvalidInputError, ShapeError

__all__ = [
    "LIMITS_SUMMARY_KEYS",
    "ROLLOUT_FORMAT",
    "ROLLOUT_TIMING",
    "ROLLOUT_VERSION",
    "SATURATION_RTOL",
    "Rollout",
]

ROLLOUT_FORMAT = "wbc.control.Rollout"
#: Version 2 added the applied torques and the torque and velocity limits; files of version
#: 1 are refused (``FileFormatError``): they cannot say whether MuJoCo clipped the torques.
ROLLOUT_VERSION = 2
#: Columns of :attr:`Rollout.timing`: the controller's phases, then the MuJoCo step.
ROLLOUT_TIMING = ("update", "terms", "solve", "dynamics", "plant")
#: Channels :func:`wbc.control.simulate` can record besides the state and the commands.
CHANNELS = ("tasks", "contacts", "timing")

#: A joint is saturated at a tick when the applied torque differs from the commanded one by
#: more than this, relative to ``max(1 N m, |tau|)`` (MuJoCo applies an unclipped motor
#: command exactly).
SATURATION_RTOL = 1e-9
#: The keys of :meth:`Rollout.limits_summary`.
LIMITS_SUMMARY_KEYS = (
    "saturated_ticks",
    "saturated_fraction",
    "velocity_exceeded_ticks",
    "velocity_exceeded_fraction",
    "peak_torque_ratio",
    "peak_velocity_ratio",
)

_ARRAYS = (
    "times",
    "q",
    "qd",
    "qdd",
    "tau",
    "tau_applied",
    "tau_max",
    "qd_max",
    "timing",
    "task_active",
)
_CONTACT = ("contact_tick", "contact_geoms", "contact_bodies", "contact_distance")
#: The kind and number of dimensions of every field of a Rollout file (task positions,
#: ``task_position_<i>``, are (N, m) floats).
_SCHEMA: dict[str, tuple[str, int | None]] = {
    "format": ("str", 0),
    "version": ("int", 0),
    "dt": ("float", 0),
    "joint_names": ("str", 1),
    "task_names": ("str", 1),
    "task_has_position": ("bool", 1),
    "recorded": ("str", 1),
    "meta": ("str", 0),
    "times": ("float", 1),
    "q": ("float", 2),
    "qd": ("float", 2),
    "qdd": ("float", 2),
    "tau": ("float", 2),
    "tau_applied": ("float", 2),
    "tau_max": ("float", 1),
    "qd_max": ("float", 1),
    "timing": ("float", 2),
    "task_active": ("bool", 2),
    "contact_tick": ("int", 1),
    "contact_geoms": ("str", 2),
    "contact_bodies": ("str", 2),
    "contact_distance": ("float", 1),
    "contact_position": ("float", 2),
    "floating": ("bool", 0),
    "forces": ("float", 3),
    "force_frames": ("str", 1),
    "cone_violated": ("bool", 1),
}


def _strings(values) -> np.ndarray:
    a = np.asarray(list(values), dtype=str)
    return a if a.size else np.zeros(0, dtype="<U1")


@dataclass(eq=False)
class Rollout:
    """What :func:`wbc.control.simulate` recorded, one row per control tick.

    Row ``k`` is tick ``k`` at time ``times[k] = k dt``: the state measured from the plant
    and the command computed from it (applied over ``[t_k, t_k + dt)``).

    Attributes
    ----------
    times : (N,) [s]
    q, qd : (N, n) measured joint positions [rad] and velocities [rad/s]; a floating base
        (``floating``): q (N, 7 + n) and qd (N, 6 + n), the base's pose (position [m],
        quaternion (x, y, z, w)) and velocity (linear [m/s], angular [rad/s], base frame)
        before the n actuated joints
    qdd : (N, n) commanded joint accelerations [rad/s²]; (N, 6 + n) on a floating base
    tau : (N, n) commanded torques [N m] (``M qdd + h``)
    tau_applied : (N, n) torques MuJoCo applied over ``[t_k, t_k + dt)`` [N m]: ``tau``
        clipped to the plant's limits (:attr:`wbc.robots.Plant.tau_applied`); (0, n) when
        not recorded (a rollout made by hand)
    tau_max : (n,) the plant's torque limits [N m] (``inf``: none); (0,) when unknown
    qd_max : (n,) the robot model's joint velocity limits [rad/s] (``inf``: none); (0,) when
        unknown
    joint_names : tuple of n str
    dt : float, control step [s]
    task_names : tuple of k str, the controller's tasks by priority
    task_positions : dict name → (N, m) task quantity ``x`` (frame position rows, [m] or
        [rad]) at each tick ("tasks" channel; empty otherwise)
    task_active : (N, k) bool, whether each task took part ("tasks"; (0, k) otherwise)
    contact_tick : (K,) int, the tick of each contact ("contacts"; K = 0 otherwise)
    contact_geoms, contact_bodies : (K, 2) str, the pair of geoms / bodies in contact
    contact_distance : (K,) [m], signed distance (negative: penetration)
    contact_position : (K, 3) [m], world contact point
    timing : (N, 5) [s], per tick: model update, term building, solve, inverse dynamics,
        MuJoCo step (:data:`ROLLOUT_TIMING`; "timing" channel; (0, 5) otherwise)
    recorded : tuple of the channels recorded
    meta : dict of JSON-serialisable values (robot, solver, options, ...)
    floating : bool, a floating-base robot (``joint_names``, ``tau``, ``tau_applied``,
        ``tau_max``, ``qd_max`` are then the actuated joints')
    forces : (N, nc, 3) [N], the contact forces a whole-body controller commanded
        (:class:`~wbc.control.WholeBodyController`: world-axes forces on the robot at its
        contact points); (0, 0, 3) for other controllers
    force_frames : tuple of nc str, the contact frames of ``forces``
    cone_violated : (N,) bool, ticks where a commanded force left its exact friction cone
        (``ContactSet.cone_margin < -CONE_TOL``); (0,) without forces
    """

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    joint_names: tuple[str, ...]
    dt: float
    task_names: tuple[str, ...] = ()
    task_positions: dict[str, np.ndarray] = field(default_factory=dict)
    task_active: np.ndarray | None = None
    contact_tick: np.ndarray | None = None
    contact_geoms: np.ndarray | None = None
    contact_bodies: np.ndarray | None = None
    contact_distance: np.ndarray | None = None
    contact_position: np.ndarray | None = None
    timing: np.ndarray | None = None
    tau_applied: np.ndarray | None = None
    tau_max: np.ndarray | None = None
    qd_max: np.ndarray | None = None
    recorded: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)
    floating: bool = False
    forces: np.ndarray | None = None
    force_frames: tuple[str, ...] = ()
    cone_violated: np.ndarray | None = None

    def __post_init__(self) -> None:
        f = np.asarray

        def real(name: str, x) -> np.ndarray:  # complex or text is not converted silently
            a = np.asarray(x)
            if a.dtype.kind not in "fiu" and a.size:
                raise InvalidInputError(name, f"expected real numbers, got dtype {a.dtype}")
            return a.astype(float, copy=False)

        self.times = real("times", self.times)
        N = self.times.shape[0] if self.times.ndim == 1 else -1
        if N < 0:
            raise ShapeError("times", f"expected (N,), got {self.times.shape}")
        self.joint_names = tuple(str(j) for j in self.joint_names)
        n = len(self.joint_names)
        if not isinstance(self.floating, bool | np.bool_):
            raise InvalidInputError("floating", f"expected True or False, got {self.floating!r}")
        self.floating = bool(self.floating)
        # A floating base: q holds the base pose (7) before the joints, qd and qdd the base's
        # velocity (6); the joints (and tau) are the actuated ones.
        extra = {"q": 7, "qd": 6, "qdd": 6, "tau": 0} if self.floating else {}
        for name in ("q", "qd", "qdd", "tau"):
            a = real(name, getattr(self, name))
            m = n + extra.get(name, 0)
            if a.shape != (N, m):
                raise ShapeError(name, f"expected ({N}, {m}), got {a.shape}")
            setattr(self, name, a)
        self.tau_applied = real(
            "tau_applied", np.zeros((0, n)) if self.tau_applied is None else self.tau_applied
        )
        if self.tau_applied.shape not in ((N, n), (0, n)):
            raise ShapeError("tau_applied", f"expected ({N}, {n}), got {self.tau_applied.shape}")
        for name in ("tau_max", "qd_max"):
            a = real(name, np.zeros(0) if getattr(self, name) is None else getattr(self, name))
            if a.shape not in ((n,), (0,)):
                raise ShapeError(name, f"expected ({n},), got {a.shape}")
            if np.isnan(a).any() or (a < 0).any():
                raise InvalidInputError(name, "expected limits >= 0 (inf: none)")
            setattr(self, name, a)
        self.dt = float(self.dt)
        self.task_names = tuple(str(s) for s in self.task_names)
        k = len(self.task_names)
        pos = {}
        for name, a in dict(self.task_positions).items():
            if name not in self.task_names:
                raise ShapeError("task_positions", f"{name!r} is not one of {self.task_names}")
            a = real(f"task_positions[{name!r}]", a)
            if a.ndim != 2 or a.shape[0] != N:
                raise ShapeError(f"task_positions[{name!r}]", f"expected ({N}, m), got {a.shape}")
            pos[name] = a
        self.task_positions = pos
        self.task_active = (
            np.zeros((0, k), dtype=bool) if self.task_active is None else f(self.task_active)
        )
        self.task_active = self.task_active.astype(bool)
        if self.task_active.shape not in ((N, k), (0, k)):
            raise ShapeError("task_active", f"expected ({N}, {k}), got {self.task_active.shape}")
        self.contact_tick = f(
            np.zeros(0) if self.contact_tick is None else self.contact_tick
        ).astype(np.int64)
        K = self.contact_tick.shape[0] if self.contact_tick.ndim == 1 else -1
        if K < 0:
            raise ShapeError("contact_tick", f"expected (K,), got {self.contact_tick.shape}")
        for name in ("contact_geoms", "contact_bodies"):
            a = getattr(self, name)
            a = np.zeros((0, 2), dtype="<U1") if a is None else f(a, dtype=str)
            if a.shape != (K, 2):
                raise ShapeError(name, f"expected ({K}, 2), got {a.shape}")
            setattr(self, name, a)
        self.contact_distance = real(
            "contact_distance",
            np.zeros(0) if self.contact_distance is None else self.contact_distance,
        )
        self.contact_position = real(
            "contact_position",
            np.zeros((0, 3)) if self.contact_position is None else self.contact_position,
        )
        if self.contact_distance.shape != (K,):
            raise ShapeError(
                "contact_distance", f"expected ({K},), got {self.contact_distance.shape}"
            )
        if self.contact_position.shape != (K, 3):
            raise ShapeError(
                "contact_position", f"expected ({K}, 3), got {self.contact_position.shape}"
            )
        if K and (self.contact_tick.min() < 0 or self.contact_tick.max() >= N):
            raise ShapeError("contact_tick", f"ticks outside [0, {N})")
        nt = len(ROLLOUT_TIMING)
        self.timing = real("timing", np.zeros((0, nt)) if self.timing is None else self.timing)
        if self.timing.shape not in ((N, nt), (0, nt)):
            raise ShapeError("timing", f"expected ({N}, {nt}), got {self.timing.shape}")
        self.recorded = tuple(str(c) for c in self.recorded)
        self.meta = dict(self.meta)
        self.force_frames = tuple(str(s) for s in self.force_frames)
        nc = len(self.force_frames)
        self.forces = real("forces", np.zeros((0, nc, 3)) if self.forces is None else self.forces)
        if self.forces.shape not in ((N, nc, 3), (0, nc, 3)):
            raise ShapeError("forces", f"expected ({N}, {nc}, 3), got {self.forces.shape}")
        cv = np.zeros(0, dtype=bool) if self.cone_violated is None else f(self.cone_violated)
        if cv.dtype.kind != "b" and cv.size:
            raise InvalidInputError("cone_violated", f"expected booleans, got dtype {cv.dtype}")
        self.cone_violated = cv.astype(bool)
        if self.cone_violated.shape != (self.forces.shape[0],):
            raise ShapeError(
                "cone_violated",
                f"expected ({self.forces.shape[0]},), got {self.cone_violated.shape}",
            )

    # ------------------------------------------------------------------ views
    @property
    def n_ticks(self) -> int:
        """Number of ticks N."""
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time N dt [s]."""
        return self.n_ticks * self.dt

    @property
    def solve_time(self) -> np.ndarray:
        """Per-tick solve time (N,) [s] (needs the "timing" channel)."""
        return self._timing_column("solve")

    @property
    def control_time(self) -> np.ndarray:
        """Per-tick controller time (N,) [s]: update + terms + solve + dynamics."""
        self._timing_column("solve")
        return self.timing[:, :4].sum(axis=1)

    @property
    def saturated(self) -> np.ndarray:
        """(N,) bool: at tick ``k`` MuJoCo applied another torque than the commanded one on
        some joint (it clipped the command to its limits; :data:`SATURATION_RTOL`)."""
        if self.tau_applied.shape[0] != self.n_ticks:
            raise ValueError("the applied torques were not recorded (made by wbc.simulate)")
        gap = np.abs(self.tau_applied - self.tau)
        return np.any(gap > SATURATION_RTOL * np.maximum(1.0, np.abs(self.tau)), axis=1)

    @property
    def n_saturated(self) -> int:
        """The number of saturated ticks (:attr:`saturated`)."""
        return int(np.count_nonzero(self.saturated))

    @property
    def velocity_exceeded(self) -> np.ndarray:
        """(N,) bool: at tick ``k`` some measured joint speed ``|qd|`` exceeds ``qd_max``."""
        if self.qd_max.shape[0] != len(self.joint_names):
            raise ValueError("the joint velocity limits are unknown (made by wbc.simulate)")
        return np.any(np.abs(self.joint_qd) > self.qd_max, axis=1)

    @property
    def joint_q(self) -> np.ndarray:
        """(N, n) the joints' positions [rad]: ``q``, without a floating base's pose."""
        return self.q[:, 7:] if self.floating else self.q

    @property
    def joint_qd(self) -> np.ndarray:
        """(N, n) the joints' velocities [rad/s]: ``qd``, without a floating base's."""
        return self.qd[:, 6:] if self.floating else self.qd

    @property
    def n_velocity_exceeded(self) -> int:
        """The number of ticks with a joint over its velocity limit (:attr:`velocity_exceeded`)."""
        return int(np.count_nonzero(self.velocity_exceeded))

    def limits_summary(self) -> dict[str, int | float | None]:
        """How the run stood against the robot's limits, for an experiment's row.

        Returns
        -------
        dict (:data:`LIMITS_SUMMARY_KEYS`)
            ``saturated_ticks`` (int) and ``saturated_fraction`` (of N): ticks where MuJoCo
            clipped a torque; ``velocity_exceeded_ticks``, ``velocity_exceeded_fraction``:
            ticks with a joint over its velocity limit; ``peak_torque_ratio``: the largest
            commanded ``|tau| / tau_max`` over ticks and joints (> 1: saturated);
            ``peak_velocity_ratio``: the largest ``|qd| / qd_max``. A ratio is ``None``
            where no joint has a finite, non-zero limit.

        Raises
        ------
        ValueError
            The applied torques or the limits were not recorded.
        """
        n_sat, n_vel = self.n_saturated, self.n_velocity_exceeded
        N = max(self.n_ticks, 1)

        def peak(x: np.ndarray, limit: np.ndarray) -> float | None:
            finite = np.isfinite(limit) & (limit > 0)
            if not finite.any() or x.shape[0] == 0:
                return None
            return float(np.max(np.abs(x[:, finite]) / limit[finite]))

        if self.tau_max.shape[0] != len(self.joint_names):
            raise ValueError("the torque limits are unknown (made by wbc.simulate)")
        return {
            "saturated_ticks": n_sat,
            "saturated_fraction": n_sat / N,
            "velocity_exceeded_ticks": n_vel,
            "velocity_exceeded_fraction": n_vel / N,
            "peak_torque_ratio": peak(self.tau, self.tau_max),
            "peak_velocity_ratio": peak(self.joint_qd, self.qd_max),
        }

    def _timing_column(self, name: str) -> np.ndarray:
        if self.timing.shape[0] != self.n_ticks:
            raise ValueError("timing was not recorded (record=(..., 'timing'))")
        return self.timing[:, ROLLOUT_TIMING.index(name)]

    @property
    def n_cone_violations(self) -> int:
        """The number of ticks whose commanded forces left a friction cone
        (:attr:`cone_violated`; 0 without forces)."""
        return int(np.count_nonzero(self.cone_violated))

    def contacts_at(self, tick: int) -> list[tuple[str, str]]:
        """The body pairs in contact at ``tick``."""
        sel = self.contact_tick == int(tick)
        return [(str(a), str(b)) for a, b in self.contact_bodies[sel]]

    def contact_pairs(self) -> set[tuple[str, str]]:
        """Every body pair that was in contact at some tick."""
        return {(str(a), str(b)) for a, b in self.contact_bodies}

    def __repr__(self) -> str:
        return (
            f"Rollout(N={self.n_ticks}, n={len(self.joint_names)}, dt={self.dt}, "
            f"tasks={list(self.task_names)}, recorded={list(self.recorded)})"
        )

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """Every field, as a dict (arrays copied; ``task_positions`` a dict of arrays)."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            if isinstance(v, np.ndarray):
                v = v.copy()
            elif isinstance(v, dict):
                v = {k: (a.copy() if isinstance(a, np.ndarray) else a) for k, a in v.items()}
            out[name] = v
        return out

    def save(self, path: str | os.PathLike) -> None:
        """Write the rollout to ``path`` (an ``.npz`` archive, no pickle), atomically.

        Fields: ``format`` (``"wbc.control.Rollout"``), ``version`` (2), every attribute
        (strings as unicode arrays, ``meta`` as a JSON string, task positions as
        ``task_position_<i>`` in the order of ``task_names``). Written to a temporary file in
        the same folder and moved into place with ``os.replace``; ``path`` is used as given.

        Raises
        ------
        InvalidInputError
            ``meta`` is not JSON-serialisable.
        """
        try:
            meta = json.dumps(self.meta)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("meta", f"not JSON-serialisable: {exc}") from exc
        arrays: dict[str, np.ndarray] = {
            "format": np.array(ROLLOUT_FORMAT),
            "version": np.array(ROLLOUT_VERSION, dtype=np.int64),
            "dt": np.array(self.dt),
            "joint_names": _strings(self.joint_names),
            "task_names": _strings(self.task_names),
            "task_has_position": np.array(
                [name in self.task_positions for name in self.task_names], dtype=bool
            ),
            "recorded": _strings(self.recorded),
            "meta": np.array(meta),
            "contact_position": self.contact_position,
        }
        if self.floating:  # written only where true: files of fixed bases are unchanged
            arrays["floating"] = np.array(True)
        if self.force_frames:  # a whole-body controller's forces; absent otherwise
            arrays["forces"] = self.forces
            arrays["force_frames"] = _strings(self.force_frames)
            arrays["cone_violated"] = self.cone_violated
        for name in _ARRAYS + _CONTACT:
            arrays[name] = getattr(self, name)
        for i, name in enumerate(self.task_names):
            if name in self.task_positions:
                arrays[f"task_position_{i}"] = self.task_positions[name]
        with atomic_open(path) as fh:
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Rollout:
        """Read a rollout written by :meth:`save`.

        Raises
        ------
        FileFormatError
            The file is missing, unreadable, not such an archive, of another kind, of an
            unsupported version (version 1, without the applied torques, included), or holds
            inconsistent data: a missing field, one of the wrong shape or dtype (numbers
            must be real integers, floats of at least 32 bits, or booleans: no complex,
            float16 or object arrays) (``.path`` names it).
        """
        p = Path(os.fspath(path))
        fields = load_npz(p, "Rollout")

        fmt = fields.get("format")
        if fmt is None or fmt.shape != () or fmt.dtype.kind != "U":
            raise FileFormatError(p, f"no format field; expected {ROLLOUT_FORMAT!r}")
        if str(fmt) != ROLLOUT_FORMAT:
            raise FileFormatError(p, f"holds a {str(fmt)!r}, expected {ROLLOUT_FORMAT!r}")
        version = fields.get("version")
        if version is None or version.shape != () or version.dtype.kind not in "iu":
            raise FileFormatError(p, "no integer version field")
        if int(version) == 1:
            raise FileFormatError(
                p,
                "format version 1 is not supported: it predates the applied torques "
                f"(this wbc reads version {ROLLOUT_VERSION}; record the rollout again)",
            )
        if int(version) != ROLLOUT_VERSION:
            raise FileFormatError(
                p,
                f"format version {int(version)} is not supported "
                f"(this wbc reads version {ROLLOUT_VERSION})",
            )
        required = (
            "dt",
            "joint_names",
            "task_names",
            "task_has_position",
            "recorded",
            "meta",
            "contact_position",
            *_ARRAYS,
            *_CONTACT,
        )
        missing = [key for key in required if key not in fields]
        if missing:
            raise FileFormatError(p, f"missing fields {missing}")
        check_fields(p, fields, _SCHEMA, default=("float", 2))
        try:
            task_names = [str(s) for s in fields["task_names"]]
            has = fields["task_has_position"]
            if has.shape != (len(task_names),):
                raise ShapeError("task_has_position", f"expected ({len(task_names)},)")
            positions = {}
            for i, name in enumerate(task_names):
                if has[i]:
                    positions[name] = fields[f"task_position_{i}"]
            meta = json.loads(str(fields["meta"]))
            if not isinstance(meta, dict):
                raise ValueError("meta is not a JSON object")
            return cls(
                times=fields["times"],
                q=fields["q"],
                qd=fields["qd"],
                qdd=fields["qdd"],
                tau=fields["tau"],
                tau_applied=fields["tau_applied"],
                tau_max=fields["tau_max"],
                qd_max=fields["qd_max"],
                joint_names=tuple(str(s) for s in fields["joint_names"]),
                dt=float(fields["dt"]),
                task_names=tuple(task_names),
                task_positions=positions,
                task_active=fields["task_active"],
                contact_tick=fields["contact_tick"],
                contact_geoms=fields["contact_geoms"],
                contact_bodies=fields["contact_bodies"],
                contact_distance=fields["contact_distance"],
                contact_position=fields["contact_position"],
                timing=fields["timing"],
                recorded=tuple(str(s) for s in fields["recorded"]),
                meta=meta,
                floating=bool(fields["floating"]) if "floating" in fields else False,
                forces=fields.get("forces"),
                force_frames=tuple(str(s) for s in fields.get("force_frames", ())),
                cone_violated=fields.get("cone_violated"),
            )
        except (KeyError, IndexError, TypeError, ValueError, RecursionError) as exc:
            raise FileFormatError(p, f"inconsistent data ({type(exc).__name__}: {exc})") from exc
