"""Priors over the joint accelerations: a joint-space ProMP, or damping when there is none."""

from __future__ import annotations

import numpy as np

from wbc._validation import as_positive
from wbc.errors import InvalidInputError, ShapeError
from wbc.solvers import Gaussian
from wbc.tasks._base import Prior, VectorSpec, check_controller, gains
from wbc.tasks._promp_tasks import acceleration_of

__all__ = ["DefaultPrior", "JointPrior"]

_WEIGHTINGS = ("identity", "inertia")


class JointPrior(Prior):
    """The joint-space ProMP as the prior (paper Sec. III-B): ``q̈ ~ controller(t, [q; q̇])``.

    Parameters
    ----------
    controller
        A joint-space :class:`wbc.promp.ProMPController` (``n_dims == nv``), or anything with
        ``n_dims`` and ``acceleration(t, y) -> Gaussian`` over ``q̈`` for ``y = [q; q̇]``
        (2 nv,). Its covariance (``Σ_u / dt``) is the prior covariance ``Σ_q``.
    t_start : float, keyword-only
        Controller time [s] at which the primitive starts: the primitive is evaluated at
        ``max(t − t_start, 0)``.
    """

    def __init__(self, controller, *, t_start: float = 0.0):
        super().__init__()
        check_controller("controller", controller)
        self.controller = controller
        self._accel, self._accel_of = acceleration_of(controller), controller
        self.t_start = float(as_positive("t_start", t_start, allow_zero=True))

    def _bind(self, model) -> None:
        if int(model.nq) != int(model.nv):
            raise InvalidInputError("model", "a joint ProMP prior needs nq == nv")
        if int(self.controller.n_dims) != int(model.nv):
            raise ShapeError(
                "controller",
                f"the joint ProMP has {self.controller.n_dims} dimensions, the robot nv = "
                f"{model.nv}",
            )

    def compute_prior(self, model, t: float) -> Gaussian:
        if self._model is not model:
            self.bind(model)
        y = np.concatenate((model.q, model.qd))  # (2n,)
        if self.controller is not self._accel_of:  # the controller was replaced
            self._accel, self._accel_of = acceleration_of(self.controller), self.controller
        tau = float(t) - self.t_start
        g = self._accel(tau if tau > 0.0 else 0.0, y)
        n = y.shape[0] // 2
        if (
            not isinstance(g, Gaussian)
            or getattr(g.mean, "shape", None) != (n,)
            or getattr(g.cov, "shape", None) != (n, n)
        ):  # a controller other than ProMPController may return anything
            raise ShapeError(
                "controller",
                f"acceleration(t, y) must return a Gaussian of dimension {n}, got {g!r}",
            )
        return g

    def __repr__(self) -> str:
        return f"JointPrior({self.controller!r})"


class DefaultPrior(Prior):
    """A prior for when there is no joint-space ProMP: damping, optionally a posture spring.

    ``q̈ ~ N(kp (q_ref − q) − kd q̇, σ² W)`` with ``W = I`` (``weighting="identity"``) or
    ``W = M(q)⁻¹`` (``weighting="inertia"``, the dynamically consistent metric: the prior's
    negative log-density is ``½ (q̈ − μ)ᵀ M (q̈ − μ) / σ²``).

    The prior is what the solution falls back to where the tasks leave the joints free (the
    null space of the tasks): with ``kp = 0`` the free motion is damped to rest.

    Parameters
    ----------
    kd : float or (n,)
        Damping gain [1/s], ≥ 0.
    sigma : float
        Prior standard deviation σ > 0: [rad/s²] for ``identity``; for ``inertia`` σ² has
        units [kg m² (rad/s²)²]. Relative to the task covariances it sets how strongly the
        tasks override the prior (tasks with covariance ≪ σ² dominate).
    weighting : "identity" | "inertia"
        The metric ``W`` of the prior covariance.
    kp : float or (n,), keyword-only
        Posture stiffness [1/s²], ≥ 0 (default 0: damping only).
    q_ref : (n,) or callable ``t -> (n,)``, keyword-only
        Posture reference [rad] for ``kp > 0``.
    """

    def __init__(
        self,
        kd=1.0,
        sigma: float = 1.0,
        weighting: str = "identity",
        *,
        kp=0.0,
        q_ref=None,
    ):
        super().__init__()
        if weighting not in _WEIGHTINGS:
            raise InvalidInputError(
                "weighting", f"expected one of {list(_WEIGHTINGS)}, got {weighting!r}"
            )
        self.weighting = weighting
        self.sigma = as_positive("sigma", sigma)
        self._kd_raw, self._kp_raw = kd, kp
        self.kd = gains("kd", kd, None)
        self.kp = gains("kp", kp, None)
        has_kp = np.any(np.asarray(self.kp) > 0.0)
        if has_kp and q_ref is None:
            raise InvalidInputError("q_ref", "a posture stiffness kp > 0 needs a reference q_ref")
        self._q_ref = VectorSpec("q_ref", q_ref) if q_ref is not None else None
        self._use_kp = bool(has_kp)
        self._cov = None

    def _bind(self, model) -> None:
        n = int(model.nv)
        if int(model.nq) != n:
            raise InvalidInputError("model", "DefaultPrior needs nq == nv")
        self.kd = gains("kd", self._kd_raw, n)
        self.kp = gains("kp", self._kp_raw, n)
        if self._q_ref is not None:
            self._q_ref.bind(n)
        self._cov = self.sigma**2 * np.eye(n)  # (n, n)
        self._var = self.sigma**2

    def compute_prior(self, model, t: float) -> Gaussian:
        if self._model is not model:
            self.bind(model)
        mean = -self.kd * model.qd  # (n,)
        if self._use_kp:
            mean += self.kp * (self._q_ref(t) - model.q)
        if self.weighting == "identity":
            cov = self._cov
        else:
            Minv = np.linalg.inv(model.mass_matrix())
            cov = self._var * 0.5 * (Minv + Minv.T)
        return Gaussian.trusted(mean, cov)

    def __repr__(self) -> str:
        return f"DefaultPrior(sigma={self.sigma}, weighting={self.weighting!r})"
