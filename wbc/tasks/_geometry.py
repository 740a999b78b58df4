"""The task quantities: a frame's origin, the centre of mass, a set of joints.

Each class implements the geometry of :class:`~wbc.tasks.Task` (``compute_position``,
``compute_jacobian``, ``compute_bias``) and leaves the control law (``compute_target``) to
its subclasses, so a new law on an existing quantity is one method.
"""

from __future__ import annotations

import numpy as np

from wbc.errors import InvalidInputError, UnknownNameError
from wbc.tasks._base import Task, axes_rows, joint_indices

__all__ = ["ComTask", "FrameTask", "JointTask"]


class FrameTask(Task):
    """A task on the position of a frame's origin, world axes (rows ``axes`` of 0=x, 1=y, 2=z).

    ``x`` (m,) [m] = rows of ``model.frame_position(frame)``; ``J`` (m, n) rows of the
    translational ``frame_jacobian``; ``bias`` rows of ``frame_bias`` (the classical
    acceleration at ``q̈ = 0``). Planar robots use ``axes=(0, 1)``.

    Parameters
    ----------
    name : str
    frame : str
        A frame of the robot model (checked at :meth:`bind`: ``UnknownNameError``).
    axes : sequence of int
        Distinct world axes among (0, 1, 2), in the order of the task rows.
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(self, name: str, frame: str, axes=(0, 1, 2), *, active=None):
        super().__init__(name, active=active)
        if not isinstance(frame, str) or not frame:
            raise InvalidInputError("frame", f"expected a frame name, got {frame!r}")
        self.frame = frame
        self.axes, self._rows = axes_rows("axes", axes)

    @property
    def dim(self) -> int:
        return len(self.axes)

    def _bind(self, model) -> None:
        model.frame_id(self.frame)  # UnknownNameError naming the known frames

    def compute_position(self, model) -> np.ndarray:
        v = model.frame_position(self.frame)
        return v if self._rows is None else v[self._rows]

    def compute_jacobian(self, model) -> np.ndarray:
        v = model.frame_jacobian(self.frame)
        return v if self._rows is None else v[self._rows]

    def compute_bias(self, model) -> np.ndarray:
        v = model.frame_bias(self.frame)
        return v if self._rows is None else v[self._rows]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, frame={self.frame!r}, axes={self.axes})"


class ComTask(Task):
    """A task on the centre of mass of the moving bodies (rows ``axes``), world axes [m].

    Parameters
    ----------
    name : str
    axes : sequence of int
        Distinct world axes among (0, 1, 2).
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(self, name: str, axes=(0, 1, 2), *, active=None):
        super().__init__(name, active=active)
        self.axes, self._rows = axes_rows("axes", axes)

    @property
    def dim(self) -> int:
        return len(self.axes)

    def _bind(self, model) -> None:
        pass

    def compute_position(self, model) -> np.ndarray:
        v = model.com()
        return v if self._rows is None else v[self._rows]

    def compute_jacobian(self, model) -> np.ndarray:
        v = model.com_jacobian()
        return v if self._rows is None else v[self._rows]

    def compute_bias(self, model) -> np.ndarray:
        v = model.com_bias()
        return v if self._rows is None else v[self._rows]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, axes={self.axes})"


class JointTask(Task):
    """A task on some joint positions: ``x = q[joints]`` [rad], ``J`` the selection matrix
    (k, n) of ones, ``bias = 0``.

    Parameters
    ----------
    name : str
    joints : sequence of str or int, optional
        Joint names or indices into ``q`` (checked at :meth:`bind`); None: every joint.
    active : keyword-only, see :class:`~wbc.tasks.Task`.
    """

    def __init__(self, name: str, joints=None, *, active=None):
        super().__init__(name, active=active)
        self.joints = joints
        self._idx = None
        self._S = None
        self._zero = None
        self._qidx = None

    @property
    def dim(self) -> int:
        if self._idx is None:
            if self.joints is None:
                raise InvalidInputError(self.name, "the dimension is known once bound to a model")
            return len([self.joints] if isinstance(self.joints, str | int) else self.joints)
        return int(self._idx.shape[0])

    @property
    def indices(self) -> np.ndarray | None:
        """Indices (k,) into ``qd`` of the task's joints (None until bound); into ``q`` too
        for a fixed base (a floating base's ``q`` index is one more: the quaternion)."""
        return None if self._idx is None else self._idx.copy()

    def _bind(self, model) -> None:
        self._qidx = None
        if getattr(model, "is_floating", False):
            self._bind_floating(model)
            return
        if int(model.nq) != int(model.nv):
            raise InvalidInputError("model", "joint tasks need nq == nv")
        idx = joint_indices(f"{self.name}.joints", self.joints, model)
        S = np.zeros((idx.shape[0], int(model.nv)))
        S[np.arange(idx.shape[0]), idx] = 1.0
        self._idx, self._S, self._zero = idx, S, np.zeros(idx.shape[0])
        self._all = idx.shape[0] == int(model.nv) and bool(np.all(idx == np.arange(model.nv)))

    def _bind_floating(self, model) -> None:
        """Floating base: the joints are actuated joints (names, or indices into
        ``model.actuated_joint_names``; None: all of them); ``x = q[7 + i]``, the Jacobian
        selects ``qd[6 + i]``."""
        param = f"{self.name}.joints"
        names = tuple(model.actuated_joint_names)
        joints = self.joints
        if joints is None:
            idx = list(range(len(names)))
        else:
            if isinstance(joints, str | int | np.integer):
                joints = [joints]
            idx = []
            for j in joints:
                if isinstance(j, str):
                    if j not in names:
                        raise UnknownNameError(param, j, list(names))
                    idx.append(names.index(j))
                elif isinstance(j, int | np.integer) and not isinstance(j, bool):
                    if not 0 <= int(j) < len(names):
                        raise InvalidInputError(
                            param, f"actuated joint index {j} out of range [0, {len(names)})"
                        )
                    idx.append(int(j))
                else:
                    raise InvalidInputError(param, f"expected joint names or indices, got {j!r}")
            if not idx or len(set(idx)) != len(idx):
                raise InvalidInputError(param, f"expected distinct joints, got {self.joints!r}")
        a = np.array(idx, dtype=np.intp)
        nb = int(model.n_base)
        S = np.zeros((a.shape[0], int(model.nv)))
        S[np.arange(a.shape[0]), nb + a] = 1.0
        self._idx, self._qidx = nb + a, nb + 1 + a
        self._S, self._zero, self._all = S, np.zeros(a.shape[0]), False

    def compute_position(self, model) -> np.ndarray:
        if self._model is not model:
            self.bind(model)
        if self._qidx is not None:
            return model.q[self._qidx]
        return model.q if self._all else model.q[self._idx]

    def compute_jacobian(self, model) -> np.ndarray:
        if self._model is not model:
            self.bind(model)
        return self._S

    def _velocity(self, model, J: np.ndarray) -> np.ndarray:
        if J is not self._S:  # a subclass's own Jacobian
            return J.dot(model._qd)  # a fresh array: no copy of q̇ needed
        qd = model.qd
        return qd if self._all else qd[self._idx]  # = S q̇ exactly (a selection)

    def compute_bias(self, model) -> np.ndarray:
        if self._model is not model:
            self.bind(model)
        return self._zero

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, joints={self.joints!r})"
