"""The task of the "standard approaches": track a primitive's *mean* trajectory.

The paper's baselines (Sec. V-E) "modelled the mean trajectory using ProMPs" and combined the
tasks with fixed covariances; the learned variability (and with it the ProMP controller's
time-varying gains) plays no part. This task tracks the mean ``μ(t)`` of a ProMP with a fixed
PD law and feed-forward: ``xdd* = μ̈(t) + kp (μ(t) − x) + kd (μ̇(t) − xd)``.
"""

from __future__ import annotations

import numpy as np

from wbc._validation import as_positive
from wbc.promp import ProMP
from wbc.solvers import Gaussian
from wbc.tasks import FrameTask


class FrameMeanTrajectoryTask(FrameTask):
    """Track the mean of a task-space ProMP on ``frame`` with fixed gains.

    Parameters
    ----------
    name, frame : as :class:`wbc.tasks.FrameTask` (all three axes).
    promp : a ProMP over the frame position (d = 3) [m].
    dt : control step [s]; the mean is tabulated on its grid.
    kp : [1/s²]; kd : [1/s] (default ``2 √kp``, critical damping).
    cov : [m²/s⁴] the fixed covariance handed on (``damped`` replaces it by λI anyway).
    """

    def __init__(
        self,
        name: str,
        frame: str,
        promp: ProMP,
        dt: float,
        kp: float = 400.0,
        kd: float | None = None,
        cov: float = 1.0,
    ):
        super().__init__(name, frame)
        self.kp = as_positive("kp", kp)
        self.kd = 2.0 * np.sqrt(self.kp) if kd is None else as_positive("kd", kd)
        self._dt = as_positive("dt", dt)
        times = np.arange(int(np.floor(promp.duration / dt + 1e-9)) + 1) * dt
        mean, _ = promp.marginal(times, (0, 1, 2))  # (L, 9): x, xd, xdd
        self._mean = np.ascontiguousarray(mean)
        self._cov = as_positive("cov", cov) * np.eye(3)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        k = min(max(int(round(t / self._dt)), 0), self._mean.shape[0] - 1)
        m = self._mean[k]
        acc = m[6:9] + self.kp * (m[0:3] - x) + self.kd * (m[3:6] - xd)
        return Gaussian(acc, self._cov)
