"""Compiled per-tick arithmetic of the task laws (numba, cached on disk).

At the sizes of a task (m ≤ 7) the four numpy operations of a PD law cost more in call
overhead than in arithmetic; one compiled call does them. The kernels are called through
their compiled entry points (see ``wbc.solvers._kernels``): the callers check the types and
shapes first.
"""

from __future__ import annotations

from numba import njit, types

_VA = types.float64[:]  # (m,) any layout
_V = types.float64[::1]


def _entry(dispatcher):
    (sig,) = dispatcher.signatures
    return dispatcher.overloads[sig].entry_point


@njit(types.int64(_VA, _VA, _VA, _VA, _VA, _V), cache=True)
def _pd_mean(kp, kd, target, x, xd, out):
    """``out`` (m,) = ``kp (target − x) − kd xd``, every argument (m,); returns 0.

    The result is written into the caller's array: boxing a returned array costs more than
    the arithmetic at these sizes."""
    for i in range(out.shape[0]):
        out[i] = kp[i] * (target[i] - x[i]) - kd[i] * xd[i]
    return 0


pd_mean = _entry(_pd_mean)
