"""A plant that is not the controller's model: Table III with a model mismatch.

The controller computes its torques by inverse dynamics with the robot's Pinocchio model; in
the nominal rows the MuJoCo plant is the same robot, so the only errors are the
integration's. Here the plant differs, on the MuJoCo side only (``wbc.robots`` untouched):

- every link's mass scaled by a factor drawn from ``U(1 − mass, 1 + mass)`` and its
  principal inertia by another from ``U(1 − inertia, 1 + inertia)`` (one factor for the
  three moments of a body, so the inertia stays physical);
- viscous damping on every joint, drawn from ``U(0.5, 1.5) · damping`` [N m s/rad], and dry
  friction drawn from ``U(0.5, 1.5) · frictionloss`` [N m] (MuJoCo's ``dof_damping``,
  ``dof_frictionloss``);
- the state the controller reads is the true one plus white Gaussian noise, sd ``q_noise``
  [rad] on ``q`` and ``qd_noise`` [rad/s] on ``q̇``, fresh at every tick.

Every draw comes from the generator the caller passes (seeded per reproduction).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from wbc._validation import as_positive
from wbc.errors import InvalidInputError
from wbc.robots import Plant

#: The settings and what each must be (all non-negative; mass and inertia below 1).
KEYS = ("mass", "inertia", "damping", "frictionloss", "q_noise", "qd_noise")


def check(settings: Mapping) -> dict[str, float]:
    """The mismatch settings as floats; a typed error naming ``mismatch.<key>`` otherwise."""
    out = {}
    for key in KEYS:
        if key not in settings:
            raise InvalidInputError(f"mismatch.{key}", "missing")
        out[key] = as_positive(f"mismatch.{key}", settings[key], allow_zero=True)
    for key in ("mass", "inertia"):
        if out[key] >= 1.0:
            raise InvalidInputError(
                f"mismatch.{key}", f"expected a relative spread in [0, 1), got {out[key]}"
            )
    return out


def perturb_model(model: mujoco.MjModel, settings: Mapping, rng: np.random.Generator) -> dict:
    """Edit ``model`` in place (masses, inertias, joint damping and friction); returns what was
    drawn: ``mass_factor``, ``inertia_factor`` (nbody,), ``damping``, ``frictionloss`` (nv,)."""
    s = check(settings)
    nb, nv = model.nbody, model.nv
    mass_f = rng.uniform(1.0 - s["mass"], 1.0 + s["mass"], nb)
    inertia_f = rng.uniform(1.0 - s["inertia"], 1.0 + s["inertia"], nb)
    damping = s["damping"] * rng.uniform(0.5, 1.5, nv)
    friction = s["frictionloss"] * rng.uniform(0.5, 1.5, nv)
    model.body_mass[:] = model.body_mass * mass_f
    model.body_inertia[:] = model.body_inertia * inertia_f[:, None]
    model.dof_damping[:] = model.dof_damping + damping
    model.dof_frictionloss[:] = model.dof_frictionloss + friction
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)  # derived quantities (subtree masses, ...) of the edit
    return {
        "mass_factor": mass_f,
        "inertia_factor": inertia_f,
        "damping": damping,
        "frictionloss": friction,
    }


class NoisyPlant(Plant):
    """A :class:`wbc.robots.Plant` whose ``q`` and ``qd`` are read with sensor noise.

    The true state stays in :attr:`true_q` / :attr:`true_qd`; every read of :attr:`q` also
    appends the true positions to :attr:`q_log` (one entry per control tick in
    :func:`wbc.control.simulate`, which reads ``q`` once a tick), so the reproduction can be
    scored on where the robot really was.

    Parameters
    ----------
    model, joint_names, dt : as :class:`wbc.robots.Plant`.
    rng : the generator of the noise.
    q_noise : sd [rad] of the noise on ``q``; qd_noise : sd [rad/s] of the noise on ``q̇``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        joint_names: Sequence[str],
        *,
        dt: float | None,
        rng: np.random.Generator,
        q_noise: float,
        qd_noise: float,
    ):
        self._rng = rng
        self._q_noise = as_positive("q_noise", q_noise, allow_zero=True)
        self._qd_noise = as_positive("qd_noise", qd_noise, allow_zero=True)
        self.q_log: list[np.ndarray] = []
        super().__init__(model, joint_names, dt=dt)

    @property
    def true_q(self) -> np.ndarray:
        """Joint positions (nv,) [rad] without noise."""
        return Plant.q.fget(self)

    @property
    def true_qd(self) -> np.ndarray:
        """Joint velocities (nv,) [rad/s] without noise."""
        return Plant.qd.fget(self)

    @property
    def q(self) -> np.ndarray:
        q = self.true_q
        self.q_log.append(q)
        return q + self._q_noise * self._rng.standard_normal(q.shape[0])

    @property
    def qd(self) -> np.ndarray:
        qd = self.true_qd
        return qd + self._qd_noise * self._rng.standard_normal(qd.shape[0])


def mismatched_plant(robot, spec: mujoco.MjSpec, dt: float, settings: Mapping, rng) -> tuple:
    """The scene ``spec`` compiled, perturbed by :func:`perturb_model` and wrapped in a
    :class:`NoisyPlant` at the robot's home configuration; returns ``(plant, drawn)``."""
    s = check(settings)
    model = spec.compile()
    drawn = perturb_model(model, s, rng)
    plant = NoisyPlant(
        model,
        robot.model.joint_names,
        dt=dt,
        rng=rng,
        q_noise=s["q_noise"],
        qd_noise=s["qd_noise"],
    )
    plant.reset(robot.q_home)
    plant.q_log.clear()
    return plant, drawn
