"""A point fixed in a hand as a task quantity: the left hand's contact point.

The library's :class:`~wbc.tasks.FrameTask` controls a frame's origin; the left palm frame
``l_gripper`` lies on the palm face, but in the reaching posture the hand stands on its side
and tilted forward, so the lowest point of its collision box is the fingertip end of the
box's lower side face, 2.8 cm below and 1 cm ahead of the palm point. Controlling the palm
point makes that corner hit the table before the palm point arrives (the hand is blocked, the
torso is dragged). Here the task point *is* the point that must touch: the centre of the
fingertip edge of the lower face of ``l_hand_palm``.

:class:`HandPointModel` exposes such a point as an extra frame name to code that only asks
``frame_position`` / ``frame_jacobian`` (the inverse kinematics of the demonstrations);
:class:`PointProMPTask` is the ProMP task on it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc.robots import _icub
from wbc.tasks import FrameProMPTask

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_HX, _HY, _HZ = _icub._HAND_HALF
#: The contact point of the left hand in the ``l_hand`` (wrist) frame [m]: fingertip end of
#: the box (centre x 0.0625 - hx + 0.01, + hx), its +y face (the lower one when reaching
#: down), half-way across the palm thickness.
LEFT_CONTACT_POINT = np.array([0.0625 + 0.01, _HY, 0.0])
LEFT_CONTACT_FRAME = "l_contact"  # the name under which HandPointModel exposes it


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_position(model, frame: str, offset: np.ndarray) -> np.ndarray:
    """World position (3,) [m] of the point ``offset`` (frame coordinates) of ``frame``."""
    return model.frame_position(frame) + model.frame_rotation(frame) @ offset


def point_jacobian(model, frame: str, offset: np.ndarray) -> np.ndarray:
    """Translational Jacobian (3, nv) of the point: ``J_v − [R p]× J_ω``."""
    J = pin.getFrameJacobian(model.pin_model, model.pin_data, model.frame_id(frame), _LWA)
    r = model.frame_rotation(frame) @ offset
    return J[:3] - _skew(r) @ J[3:]


def point_bias(model, frame: str, offset: np.ndarray) -> np.ndarray:
    """Classical acceleration (3,) [m/s²] of the point at ``q̈ = 0``:
    ``a_o + α × r + ω × (ω × r)``."""
    fid = model.frame_id(frame)
    a = pin.getFrameClassicalAcceleration(model.pin_model, model.pin_data, fid, _LWA)
    v = pin.getFrameVelocity(model.pin_model, model.pin_data, fid, _LWA)
    r = model.frame_rotation(frame) @ offset
    w = np.asarray(v.angular)
    return np.asarray(a.linear) + np.cross(np.asarray(a.angular), r) + np.cross(w, np.cross(w, r))


class HandPointModel:
    """A robot model that also answers for ``LEFT_CONTACT_FRAME`` (position, Jacobian);
    everything else is the wrapped model's."""

    def __init__(self, model):
        self._m = model

    def __getattr__(self, name):
        return getattr(self._m, name)

    def frame_position(self, frame: str) -> np.ndarray:
        if frame == LEFT_CONTACT_FRAME:
            return point_position(self._m, "l_hand", LEFT_CONTACT_POINT)
        return self._m.frame_position(frame)

    def frame_jacobian(self, frame: str) -> np.ndarray:
        if frame == LEFT_CONTACT_FRAME:
            return point_jacobian(self._m, "l_hand", LEFT_CONTACT_POINT)
        return self._m.frame_jacobian(frame)


class PointProMPTask(FrameProMPTask):
    """:class:`~wbc.tasks.FrameProMPTask` on a point ``offset`` [m] fixed in ``frame``
    (frame coordinates) instead of the frame's origin; all three world axes."""

    def __init__(self, name: str, frame: str, offset, controller):
        super().__init__(name, frame, controller)
        self.offset = np.asarray(offset, dtype=float).reshape(3)

    def compute_position(self, model) -> np.ndarray:
        return point_position(model, self.frame, self.offset)

    def compute_jacobian(self, model) -> np.ndarray:
        return point_jacobian(model, self.frame, self.offset)

    def compute_bias(self, model) -> np.ndarray:
        return point_bias(model, self.frame, self.offset)
