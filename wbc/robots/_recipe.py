"""The steps every MuJoCo scene of a robot shares, whatever robot it is (Panda, iCub, or one
built by :mod:`wbc.robots._builder` from a user's URDF or MJCF).

* :func:`keep_frames`: fixed links stay bodies (``fusestatic`` off), so that every URDF link
  is a frame in MuJoCo as it is in Pinocchio.
* :func:`set_joint_dynamics`: rigid-body parity with the Pinocchio model: no friction loss,
  no armature, no joint-level force limit; a viscous damping (zero by default, which is what
  the controller's model assumes).
* :func:`add_motors`: one unit-gain torque motor per controlled joint, its ``ctrlrange`` the
  model's torque limit (what :class:`~wbc.robots.Plant` expects).
* :func:`add_sites`: a site per task frame, where the frame is.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

SITE_RGBA = (0.9, 0.3, 0.2, 1.0)
SITE_SIZE = 0.01  # [m]


def keep_frames(spec: mujoco.MjSpec) -> None:
    """Keep the fixed links of a URDF as bodies (their frames exist in MuJoCo as in
    Pinocchio) and integrate with ``implicitfast`` (stable with stiff task gains)."""
    spec.compiler.fusestatic = False
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def set_joint_dynamics(spec: mujoco.MjSpec, damping: float = 0.0) -> None:
    """Every joint of ``spec``: linear viscous ``damping`` [N m s/rad or N s/m] (no
    polynomial terms), no friction loss,
    no armature, no joint-level actuator force limit (the motors' ``ctrlrange`` limits the
    torque). ``damping = 0`` is the rigid body the controller's Pinocchio model describes."""
    for joint in spec.joints:
        coeffs = np.zeros_like(np.asarray(joint.damping, dtype=float))  # linear, polynomial
        coeffs[0] = damping
        joint.damping = coeffs
        joint.frictionloss = 0.0
        joint.armature = 0.0
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE


def add_motors(spec: mujoco.MjSpec, joint_names: Sequence[str], tau_max: np.ndarray) -> None:
    """One torque motor per joint, named as the joint (unit gain, no bias); a finite
    ``tau_max`` [N m] (the controller model's limit) becomes its symmetric ``ctrlrange``."""
    for name, limit in zip(joint_names, tau_max, strict=True):
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if np.isfinite(limit):
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-float(limit), float(limit)]
        else:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def add_site(body: mujoco.MjsBody, name: str, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)):
    """A small marker site ``name`` on ``body`` at ``pos`` [m], orientation ``quat`` (w, x,
    y, z) in the body frame."""
    return body.add_site(
        name=name, pos=list(pos), quat=list(quat), size=[SITE_SIZE] * 3, rgba=list(SITE_RGBA)
    )


def look_at(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a camera at ``pos`` looking at ``target``, z up."""
    z = pos - target
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).flatten())
    return quat
