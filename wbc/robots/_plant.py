"""The simulation side: a torque-driven MuJoCo plant with a fixed control step."""

from __future__ import annotations

import os

# The OpenGL backend is chosen when mujoco is first imported; offscreen rendering on a
# headless machine needs EGL. A value set by the user wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from wbc._validation import as_vector
from wbc.errors import (
    InvalidInputError,
    ShapeError,
    SimulationError,
    UnknownNameError,
)
from wbc.robots._args import as_int, as_step

#: Relative tolerance for ``dt`` being a whole multiple of the MuJoCo timestep.
DT_RTOL = 1e-9

_HINGE_OR_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))

_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


@dataclass(frozen=True)
class Contact:
    """One active contact of the simulation.

    ``distance`` [m] is the signed distance between the two geoms (negative: penetration);
    ``position`` (3,) [m] is the contact point in the world.
    """

    geom1: str
    geom2: str
    body1: str
    body2: str
    distance: float
    position: np.ndarray


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, idx: int, prefix: str) -> str:
    name = mujoco.mj_id2name(model, obj, idx)
    return name if name else f"{prefix}{idx}"


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [n for i in range(count) if (n := mujoco.mj_id2name(model, obj, i))]


class Plant:
    """A MuJoCo simulation driven by joint torques at a fixed control step.

    The plant's joint order is ``joint_names`` (the controller model's order); it is mapped
    by name onto MuJoCo's ``qpos``/``qvel``, so the two models need not number their joints
    alike. Each controlled joint must be a hinge or slide joint driven by exactly one motor
    actuator (joint transmission, unit gain and gear, no bias); the torque command is held
    constant over the ``n_substeps`` MuJoCo steps of one control step. Where the actuator
    has a ``ctrlrange`` or ``forcerange``, or the joint an ``actuatorfrcrange`` (the robot's
    torque limits), MuJoCo clips the command to it: :attr:`tau_applied` is the torque it
    applied in the last step, :attr:`tau_max` the bound.

    Parameters
    ----------
    model
        The compiled MuJoCo model (see :meth:`Robot.mj_model`). The plant owns its
        :class:`mujoco.MjData`; the model itself is shared.
    joint_names
        The controlled joints, in the order of ``q`` (nv,).
    dt
        Control step [s]; a whole multiple of ``model.opt.timestep``. ``None``: one
        MuJoCo timestep.
    """

    def __init__(
        self, model: mujoco.MjModel, joint_names: Sequence[str], *, dt: float | None = None
    ):
        if not isinstance(model, mujoco.MjModel):
            raise InvalidInputError(
                "model", f"expected a mujoco.MjModel, got {type(model).__name__}"
            )
        self._model = model
        self._data = mujoco.MjData(model)
        self._joint_names = tuple(str(n) for n in joint_names)
        if not self._joint_names:
            raise InvalidInputError("joint_names", "expected at least one joint")

        known = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        qadr, vadr, act = [], [], []
        for name in self._joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise UnknownNameError("joint_names", name, known, "no such MuJoCo joint")
            if int(model.jnt_type[jid]) not in _HINGE_OR_SLIDE:
                raise InvalidInputError(
                    "joint_names", f"joint {name!r} is not a hinge or slide joint"
                )
            if bool(model.jnt_actgravcomp[jid]):
                raise InvalidInputError(
                    "model",
                    f"joint {name!r} has actuator gravity compensation (actuatorgravcomp): "
                    "MuJoCo would add torques the controller does not command",
                )
            qadr.append(int(model.jnt_qposadr[jid]))
            vadr.append(int(model.jnt_dofadr[jid]))
            act.append(self._find_motor(jid, name))
        self._qadr = np.array(qadr, dtype=int)
        self._vadr = np.array(vadr, dtype=int)
        self._act = np.array(act, dtype=int)

        timestep = float(model.opt.timestep)
        if dt is None:
            self._n_substeps = 1
        else:
            dt = as_step("dt", dt)
            n = round(dt / timestep)
            if n < 1 or abs(n * timestep - dt) > DT_RTOL * dt:
                raise InvalidInputError(
                    "dt", f"{dt} s is not a whole multiple of the MuJoCo timestep {timestep} s"
                )
            self._n_substeps = int(n)
        self._dt = self._n_substeps * timestep
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.reset()

    def _find_motor(self, jid: int, name: str) -> int:
        m = self._model
        found = [
            a
            for a in range(m.nu)
            if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and int(m.actuator_trnid[a, 0]) == jid
        ]
        if len(found) != 1:
            raise InvalidInputError(
                "model", f"joint {name!r} needs exactly one actuator, found {len(found)}"
            )
        a = found[0]
        motor = (
            int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and m.actuator_gainprm[a, 0] == 1.0
            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
            and m.actuator_gear[a, 0] == 1.0
            and int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
        )
        if not motor:
            raise InvalidInputError(
                "model", f"the actuator of joint {name!r} is not a unit-gain torque motor"
            )
        return a

    # ------------------------------------------------------------------ description
    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model (options such as ``opt.disableflags`` may be changed)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data (the full simulation state)."""
        return self._data

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The controlled joints, in the order of :attr:`q`."""
        return self._joint_names

    @property
    def nv(self) -> int:
        """Number of controlled joints (the size of ``qd``; a floating base adds its 6)."""
        return len(self._joint_names)

    @property
    def na(self) -> int:
        """Number of actuated joints: the size of ``tau`` (``nv`` for a fixed base)."""
        return len(self._joint_names)

    @property
    def dt(self) -> float:
        """Control step [s]: ``n_substeps`` MuJoCo timesteps."""
        return self._dt

    @property
    def n_substeps(self) -> int:
        """MuJoCo steps per control step."""
        return self._n_substeps

    @property
    def time(self) -> float:
        """Simulated time [s] since the last :meth:`reset`."""
        return float(self._data.time)

    @property
    def tau_max(self) -> np.ndarray:
        """Torque limits of the joints (nv,) [N m]; ``inf`` where there is none.

        The tightest of the actuator's ``ctrlrange`` and ``forcerange`` and the joint's
        ``actuatorfrcrange`` (each where limited), as the smaller of the bound's two sides
        in magnitude: within ``[-tau_max, tau_max]`` MuJoCo applies the command unchanged.
        """
        m = self._model
        out = np.full(self.na, np.inf)
        jid = m.actuator_trnid[self._act, 0]
        for limited, ranges in (
            (m.actuator_ctrllimited[self._act], m.actuator_ctrlrange[self._act]),
            (m.actuator_forcelimited[self._act], m.actuator_forcerange[self._act]),
            (m.jnt_actfrclimited[jid], m.jnt_actfrcrange[jid]),
        ):
            hi = np.abs(ranges).min(axis=1)
            out = np.where(limited.astype(bool), np.minimum(out, hi), out)
        return out

    @property
    def tau_applied(self) -> np.ndarray:
        """The joint torques (nv,) [N m] MuJoCo applied in the last :meth:`step`.

        MuJoCo's actuator force on each joint (``qfrc_actuator``): the command after the
        clipping to the actuator's ``ctrlrange`` and ``forcerange`` and the joint's
        ``actuatorfrcrange``. Equal to the command wherever it is within :attr:`tau_max`;
        zero after :meth:`reset`.
        """
        return self._data.qfrc_actuator[self._vadr].copy()

    # ------------------------------------------------------------------ state
    @property
    def q(self) -> np.ndarray:
        """Joint positions (nv,) [rad or m], in the order of :attr:`joint_names`."""
        return self._data.qpos[self._qadr].copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities (nv,) [rad/s or m/s]."""
        return self._data.qvel[self._vadr].copy()

    @property
    def qdd(self) -> np.ndarray:
        """Joint accelerations (nv,) [rad/s^2] of the last MuJoCo step.

        After :meth:`step` this is the acceleration MuJoCo computed at the state before its
        last substep (the one it integrated), constraint forces included.
        """
        return self._data.qacc[self._vadr].copy()

    def reset(self, q=None, qd=None) -> None:
        """Restart the simulation at time 0 in the state ``(q, qd)``.

        Parameters
        ----------
        q
            Joint positions (nv,) [rad or m]; ``None``: MuJoCo's reference configuration.
        qd
            Joint velocities (nv,) [rad/s or m/s]; ``None``: zero.
        """
        d = self._data
        mujoco.mj_resetData(self._model, d)  # ctrl = 0
        if q is not None:
            d.qpos[self._qadr] = as_vector("q", q, self.nv)
        if qd is not None:
            d.qvel[self._vadr] = as_vector("qd", qd, self.nv)
        mujoco.mj_forward(self._model, d)

    def _warning_counts(self) -> list[int]:
        return [int(self._data.warning[w].number) for w in _BAD_STATE_WARNINGS]

    def step(self, tau) -> None:
        """Advance one control step ``dt`` holding the joint torques ``tau`` (nv,) [N m].

        Raises
        ------
        InvalidInputError
            ``tau`` is not a real numeric array (complex, boolean, strings, objects).
        ShapeError
            ``tau`` does not have shape (nv,).
        SimulationError
            ``tau`` is not finite, or the simulated state became invalid (non-finite, or
            MuJoCo flagged an unstable acceleration and reset itself).
        """
        tau = np.asarray(tau)
        if tau.dtype.kind not in "fiu":  # complex would lose its imaginary part, "1" parse
            raise InvalidInputError("tau", f"expected a real numeric array, got {tau.dtype}")
        tau = tau.astype(float, copy=False)
        if tau.shape != (self.na,):
            raise ShapeError("tau", f"expected shape ({self.na},), got {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise SimulationError(f"torque command is not finite at t = {self.time:.6g} s: {tau}")
        m, d = self._model, self._data
        d.ctrl[self._act] = tau
        before = self._warning_counts()
        for _ in range(self._n_substeps):
            mujoco.mj_step(m, d)
        if self._warning_counts() != before:
            raise SimulationError(
                f"MuJoCo reported an unstable state (NaN, inf or huge ctrl/qpos/qvel/qacc) by "
                f"t = {self.time:.6g} s and reset the simulation"
            )
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationError(f"the simulated state is not finite at t = {self.time:.6g} s")

    # ------------------------------------------------------------------ queries
    def site_position(self, site: str) -> np.ndarray:
        """World position (3,) [m] of a MuJoCo site in the current state."""
        sid = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_SITE, site)
        if sid < 0:
            known = _names(self._model, mujoco.mjtObj.mjOBJ_SITE, self._model.nsite)
            raise UnknownNameError("site", site, known)
        return self._data.site_xpos[sid].copy()

    def contacts(self) -> list[Contact]:
        """The contacts MuJoCo detected in the current state (excluded ones left out)."""
        m, d = self._model, self._data
        out = []
        for i in range(d.ncon):
            c = d.contact[i]
            if c.exclude:
                continue
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 < 0 or g2 < 0:  # flex contacts: not used by these robots
                continue
            out.append(
                Contact(
                    geom1=_name(m, mujoco.mjtObj.mjOBJ_GEOM, g1, "geom"),
                    geom2=_name(m, mujoco.mjtObj.mjOBJ_GEOM, g2, "geom"),
                    body1=_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g1]), "body"),
                    body2=_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g2]), "body"),
                    distance=float(c.dist),
                    position=np.array(c.pos, dtype=float),
                )
            )
        return out

    def render(
        self, camera: str | int | None = None, width: int = 640, height: int = 480
    ) -> np.ndarray:
        """An offscreen image (height, width, 3) uint8 of the current state.

        Parameters
        ----------
        camera
            A camera name or index of the model; ``None``: the model's first camera, or
            MuJoCo's free camera where the model has none.
        width, height
            Image size [pixel]; at most the model's offscreen buffer
            (``visual/global/offwidth``, ``offheight``).

        Notes
        -----
        Needs an OpenGL backend: ``MUJOCO_GL=egl`` (the default this module sets before
        importing mujoco) works headless.
        """
        m = self._model
        width, height = as_int("width", width, 1), as_int("height", height, 1)
        if not (0 < width <= m.vis.global_.offwidth and 0 < height <= m.vis.global_.offheight):
            raise InvalidInputError(
                "width",
                f"image {width}x{height} does not fit the offscreen buffer "
                f"{m.vis.global_.offwidth}x{m.vis.global_.offheight}",
            )
        if camera is None:
            cam = 0 if m.ncam > 0 else -1
        elif isinstance(camera, str):
            cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam < 0:
                known = _names(m, mujoco.mjtObj.mjOBJ_CAMERA, m.ncam)
                raise UnknownNameError("camera", camera, known)
        else:
            cam = as_int("camera", camera)
            if not -1 <= cam < m.ncam:
                raise InvalidInputError("camera", f"camera index {cam} out of range")
        key = (height, width)
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = mujoco.Renderer(m, height=height, width=width)
            self._renderers[key] = renderer
        renderer.update_scene(self._data, camera=cam)
        return renderer.render().copy()

    def close(self) -> None:
        """Release the renderers (the plant remains usable)."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Plant(nv={self.nv}, dt={self._dt}, n_substeps={self._n_substeps})"
