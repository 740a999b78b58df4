"""Floating-base robots: a free-flyer root in Pinocchio, a free joint in MuJoCo.

Conventions (both models describe the same machine; the plant converts MuJoCo's state to the
controller's):

* ``q`` (nq = 7 + na,): the base position [m] in the world, the base orientation as a unit
  quaternion ``(x, y, z, w)`` (Pinocchio's order), then the actuated joints [rad].
* ``qd`` (nv = 6 + na,): the base's linear velocity [m/s] and angular velocity [rad/s], both
  **in the base frame** (Pinocchio's free-flyer: the spatial velocity of the base, local
  axes), then the joint velocities [rad/s]; ``qdd`` is its time derivative.
* MuJoCo's free joint stores the quaternion as ``(w, x, y, z)``, the linear velocity **in the
  world frame** and the angular velocity in the body frame. With ``R`` the base rotation,
  ``qvel = T qd`` with ``T = blockdiag(R, I_3, I_na)``; generalised forces map as
  ``tau_pin = Tᵀ tau_mj``, so ``M_pin = Tᵀ M_mj T`` and
  ``h_pin = Tᵀ (h_mj + M_mj c)`` with ``c = (R (ω × v), 0, 0)`` (the derivative of ``T`` along
  the motion), and ``qacc = T qdd + c``.
* Only the actuated joints take torques: ``tau`` (na,) with ``S = [0 | I_na]`` (na, nv) the
  selection, the generalised force is ``Sᵀ tau``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wbc._validation import as_vector
from wbc.errors import InvalidInputError
from wbc.robots._model import RobotModel
from wbc.robots._pin import pin
from wbc.robots._plant import Plant

__all__ = ["ROOT_JOINT", "FloatingBaseModel", "FloatingPlant"]

#: Name of the free joint in both models (Pinocchio's default for a free-flyer root).
ROOT_JOINT = "root_joint"
#: Size of the base's velocity (linear, angular).
N_BASE = 6


def _is_free_flyer(model: pin.Model) -> bool:
    return model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"


class FloatingBaseModel(RobotModel):
    """A :class:`RobotModel` whose root joint is a free flyer (nq = 7 + na, nv = 6 + na).

    Everything of :class:`RobotModel` holds (frames, Jacobians (3, nv) whose first six columns
    are the base's local linear and angular velocity, ``M`` (nv, nv), ``h`` (nv,), centre of
    mass) plus the floating-base quantities: the actuated joints, the selection ``S`` and the
    base's pose. :attr:`joint_names` keeps Pinocchio's list (``"root_joint"`` first);
    :attr:`actuated_joint_names` are the na joints that take torques.

    Parameters
    ----------
    model
        A Pinocchio model built with ``pin.JointModelFreeFlyer()`` as its root joint, every
        other joint with one coordinate.
    name
        A label.
    """

    def __init__(self, model: pin.Model, name: str = "robot"):
        if not isinstance(model, pin.Model) or not _is_free_flyer(model):
            raise InvalidInputError(
                "model", "expected a pinocchio.Model whose first joint is a free flyer"
            )
        for i in range(2, model.njoints):
            jm = model.joints[i]
            if jm.nq != 1 or jm.nv != 1:
                raise InvalidInputError(
                    "model",
                    f"joint {model.names[i]!r} ({jm.shortname()}) has nq = {jm.nq}: only the "
                    "root may have more than one coordinate",
                )
        self._na = int(model.nv) - N_BASE
        self._actuated = tuple(model.names[2:])
        super().__init__(model, name)
        S = np.zeros((self._na, int(model.nv)))
        S[:, N_BASE:] = np.eye(self._na)
        S.setflags(write=False)
        self._S = S

    # ------------------------------------------------------------------ description
    @property
    def is_floating(self) -> bool:
        """True: the root is a free flyer."""
        return True

    @property
    def na(self) -> int:
        """Number of actuated joints (the size of the torque command)."""
        return self._na

    @property
    def n_base(self) -> int:
        """Number of unactuated velocity coordinates (the base's 6)."""
        return N_BASE

    @property
    def actuated_joint_names(self) -> tuple[str, ...]:
        """The na actuated joints, in the order of ``q[7:]``, ``qd[6:]`` and ``tau``."""
        return self._actuated

    @property
    def actuated_dofs(self) -> np.ndarray:
        """Indices (na,) of the actuated joints in ``qd`` (``6 .. nv - 1``)."""
        return np.arange(N_BASE, int(self._model.nv))

    @property
    def selection(self) -> np.ndarray:
        """The actuation selection ``S = [0 | I_na]`` (na, nv): ``tau_generalised = Sᵀ tau``
        (read-only)."""
        return self._S

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration (nq,): the base within 1 m of (0, 0, 1) m, its orientation
        uniform (a normalised Gaussian quaternion), the joints uniform within their limits
        (``[-pi, pi]`` where there are none)."""
        q = np.empty(int(self._model.nq))
        q[:3] = rng.uniform(-1.0, 1.0, 3) + np.array([0.0, 0.0, 1.0])
        quat = rng.standard_normal(4)
        q[3:7] = quat / np.linalg.norm(quat)
        lo, hi = self._q_min[7:], self._q_max[7:]
        q[7:] = rng.uniform(
            np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
        )
        return q

    # ------------------------------------------------------------------ the base
    def base_position(self) -> np.ndarray:
        """Position (3,) [m] of the base (the free flyer's frame) at the last update."""
        return np.array(self._data.oMi[1].translation, dtype=float)

    def base_rotation(self) -> np.ndarray:
        """Orientation (3, 3) of the base at the last update (columns: its axes in world)."""
        return np.array(self._data.oMi[1].rotation, dtype=float)

    def __repr__(self) -> str:
        return f"FloatingBaseModel({self._name!r}, nq={self.nq}, nv={self.nv}, na={self.na})"


# ------------------------------------------------------------------------------- MuJoCo side


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def quat_xyzw_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of a unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class FloatingPlant(Plant):
    """A :class:`Plant` of a floating-base robot: a MuJoCo free joint and na motors.

    ``q`` (nq,), ``qd`` (nv,), ``qdd`` (nv,) and :meth:`reset` use the controller's
    (Pinocchio's) conventions (module docstring); :meth:`step` takes the actuated torques
    ``tau`` (na,) [N m] in the order of ``joint_names``; :attr:`tau_max` and
    :attr:`tau_applied` are (na,). ``joint_names`` are the actuated joints only.

    Parameters
    ----------
    model
        The compiled MuJoCo model; it has a free joint named ``root_joint`` (on the body the
        Pinocchio free flyer moves).
    joint_names
        The actuated joints, in the order of ``q[7:]`` (na,).
    dt
        Control step [s], as for :class:`Plant`.
    root_joint
        Name of the MuJoCo free joint.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        joint_names,
        *,
        dt: float | None = None,
        root_joint: str = ROOT_JOINT,
    ):
        if not isinstance(model, mujoco.MjModel):
            raise InvalidInputError(
                "model", f"expected a mujoco.MjModel, got {type(model).__name__}"
            )
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, root_joint)
        if jid < 0 or int(model.jnt_type[jid]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise InvalidInputError(
                "root_joint", f"the MuJoCo model has no free joint named {root_joint!r}"
            )
        self._root_q = int(model.jnt_qposadr[jid])
        self._root_v = int(model.jnt_dofadr[jid])
        self._root_body = int(model.jnt_bodyid[jid])
        super().__init__(model, joint_names, dt=dt)

    # ------------------------------------------------------------------ sizes
    @property
    def nq(self) -> int:
        """Size of ``q``: 7 + na."""
        return 7 + self.na

    @property
    def nv(self) -> int:
        """Size of ``qd``: 6 + na."""
        return N_BASE + self.na

    @property
    def is_floating(self) -> bool:
        return True

    # ------------------------------------------------------------------ conversions
    def _rotation(self) -> np.ndarray:
        w, x, y, z = self._data.qpos[self._root_q + 3 : self._root_q + 7]
        return quat_xyzw_to_matrix(np.array([x, y, z, w]))

    def velocity_map(self) -> np.ndarray:
        """``T`` (nv, nv) at the current state: MuJoCo's velocity (the base's, then the
        actuated joints', in this plant's order) is ``T qd``."""
        T = np.eye(self.nv)
        T[:3, :3] = self._rotation()
        return T

    @property
    def q(self) -> np.ndarray:
        """Configuration (nq,): base position [m], quaternion (x, y, z, w), joints [rad]."""
        d, a = self._data, self._root_q
        w, x, y, z = d.qpos[a + 3 : a + 7]
        return np.concatenate((d.qpos[a : a + 3], (x, y, z, w), d.qpos[self._qadr]))

    @property
    def qd(self) -> np.ndarray:
        """Velocity (nv,): base linear and angular velocity in the base frame, joints."""
        d, a = self._data, self._root_v
        R = self._rotation()
        return np.concatenate((R.T @ d.qvel[a : a + 3], d.qvel[a + 3 : a + 6], d.qvel[self._vadr]))

    @property
    def qdd(self) -> np.ndarray:
        """Acceleration (nv,) of the last MuJoCo step, in the controller's coordinates
        (the derivative of :attr:`qd`)."""
        d, a = self._data, self._root_v
        R = self._rotation()
        v_world, omega = d.qvel[a : a + 3], d.qvel[a + 3 : a + 6]
        v = R.T @ v_world
        # v = Rᵀ v_w  =>  v̇ = Rᵀ a_w − ω × v
        lin = R.T @ d.qacc[a : a + 3] - np.cross(omega, v)
        return np.concatenate((lin, d.qacc[a + 3 : a + 6], d.qacc[self._vadr]))

    def base_position(self) -> np.ndarray:
        """Position (3,) [m] of the base in the world."""
        return self._data.qpos[self._root_q : self._root_q + 3].copy()

    def reset(self, q=None, qd=None) -> None:
        """Restart at time 0 in the state ``(q (nq,), qd (nv,))`` (controller conventions);
        ``None``: MuJoCo's reference configuration / rest."""
        d = self._data
        mujoco.mj_resetData(self._model, d)
        if q is not None:
            q = as_vector("q", q, self.nq)
            norm = float(np.linalg.norm(q[3:7]))
            if not abs(norm - 1.0) < 1e-6:
                raise InvalidInputError(
                    "q", f"the base quaternion q[3:7] must have unit norm, got {norm}"
                )
            a = self._root_q
            d.qpos[a : a + 3] = q[:3]
            d.qpos[a + 3 : a + 7] = (q[6], q[3], q[4], q[5])
            d.qpos[self._qadr] = q[7:]
        if qd is not None:
            qd = as_vector("qd", qd, self.nv)
            mujoco.mj_kinematics(self._model, d)
            R = self._rotation()
            a = self._root_v
            d.qvel[a : a + 3] = R @ qd[:3]
            d.qvel[a + 3 : a + 6] = qd[3:6]
            d.qvel[self._vadr] = qd[6:]
        mujoco.mj_forward(self._model, d)

    def contact_forces(self) -> list[tuple[str, str, np.ndarray]]:
        """The contact forces of the current state: ``(body1, body2, f)`` with ``f`` (3,)
        [N] the force in world axes that ``body1`` exerts on ``body2`` (MuJoCo's contact
        frame has its normal from geom1 to geom2)."""
        m, d = self._model, self._data
        out = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if c.exclude or c.geom1 < 0 or c.geom2 < 0:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            frame = np.asarray(c.frame, dtype=float).reshape(3, 3)
            b1 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[c.geom1]))
            b2 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[c.geom2]))
            out.append((b1 or "world", b2 or "world", frame.T @ f6[:3]))
        return out

    def __repr__(self) -> str:
        return f"FloatingPlant(nq={self.nq}, nv={self.nv}, na={self.na}, dt={self._dt})"
