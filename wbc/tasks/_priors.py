"""Priors over the joint accelerations: a joint-space ProMP, or damping when there is none."""

from __future__ import annotations

import numpy as np

from wbc._validation import as_positive
from wbc.errors import InvalidInputError, ShapeError
from wbc.solvers import Gaussian
from wbc.tasks._base import Prior, VectorSpec, check_controller, gains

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
    base_sigma : float, keyword-only
        Floating base only: the ProMP is over the na actuated joints (``n_dims == na``,
        ``y = [q_a; q̇_a]``) and the base's six accelerations get the prior
        ``N(0, base_sigma² I)`` [m/s², rad/s²], uncorrelated with the joints (the base is
        left to the tasks and the contacts).
    """

    def __init__(self, controller, *, t_start: float = 0.0, base_sigma: float = 1.0):
        super().__init__()
        check_controller("controller", controller)
        self.controller = controller
        self.t_start = float(as_positive("t_start", t_start, allow_zero=True))
        self.base_sigma = as_positive("base_sigma", base_sigma)
        self._floating = False

    def _bind(self, model) -> None:
        self._floating = bool(getattr(model, "is_floating", False))
        if self._floating:
            na = int(model.na)
            if int(self.controller.n_dims) != na:
                raise ShapeError(
                    "controller",
                    f"on a floating base the joint ProMP is over the {na} actuated joints, it "
                    f"has {self.controller.n_dims} dimensions",
                )
            self._base_cov = self.base_sigma**2 * np.eye(int(model.n_base))
            return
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
        if self._floating:
            return self._floating_prior(model, t)
        y = np.concatenate((model.q, model.qd))  # (2n,)
        tau = float(t) - self.t_start
        g = self.controller.acceleration(tau if tau > 0.0 else 0.0, y)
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

    def _floating_prior(self, model, t: float) -> Gaussian:
        """The ProMP over the actuated joints (y = [q_a; q̇_a]), the base's six rows free:
        mean 0, variance ``base_sigma²``, uncorrelated with the joints."""
        nb = int(model.n_base)
        g = self._accel_of_joints(np.concatenate((model.q[nb + 1 :], model.qd[nb:])), t)
        mean = np.concatenate((np.zeros(nb), g.mean))
        n = mean.shape[0]
        cov = np.zeros((n, n))
        cov[:nb, :nb] = self._base_cov
        cov[nb:, nb:] = g.cov
        return Gaussian(mean, cov, name="prior")

    def _accel_of_joints(self, y: np.ndarray, t: float) -> Gaussian:
        tau = float(t) - self.t_start
        g = self.controller.acceleration(tau if tau > 0.0 else 0.0, y)
        n = y.shape[0] // 2
        if (
            not isinstance(g, Gaussian)
            or getattr(g.mean, "shape", None) != (n,)
            or getattr(g.cov, "shape", None) != (n, n)
        ):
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

    Floating base (a :class:`~wbc.robots.FloatingBaseModel`, nq = 7 + na, nv = 6 + na): the
    prior is over all nv accelerations, the base's included. A scalar or (na,) ``kd``/``kp``
    acts on the actuated joints only, the base's rows having mean 0 (the base is free: no
    damping, no spring); an (nv,) gain acts on every row (the base's velocity in the base
    frame). ``q_ref`` is a configuration (nq,) (e.g. ``robot.q_home``; the spring's error is
    ``model.difference(q, q_ref)``, on the manifold; a callable must return (nq,)) or the
    actuated joints (na,). The covariance is ``σ² I`` (nv, nv) or ``σ² M⁻¹``.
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
        self._floating = False

    def _bind(self, model) -> None:
        n = int(model.nv)
        self._floating = bool(getattr(model, "is_floating", False))
        if self._floating:
            self._bind_floating(model)
            return
        if int(model.nq) != n:
            raise InvalidInputError("model", "DefaultPrior needs nq == nv")
        self.kd = gains("kd", self._kd_raw, n)
        self.kp = gains("kp", self._kp_raw, n)
        if self._q_ref is not None:
            self._q_ref.bind(n)
        self._cov = self.sigma**2 * np.eye(n)  # (n, n)
        self._var = self.sigma**2
        self._fix_cov()

    def _bind_floating(self, model) -> None:
        nv, nb = int(model.nv), int(model.n_base)
        na, nq = nv - nb, int(model.nq)

        def expand(param: str, raw) -> np.ndarray:
            g = gains(param, raw, None)
            out = np.zeros(nv)
            if np.ndim(g) == 0:
                out[nb:] = g
            elif g.shape == (na,):
                out[nb:] = g
            elif g.shape == (nv,):
                out[:] = g
            else:
                raise ShapeError(
                    param, f"expected a scalar, ({na},) (actuated) or ({nv},), got {g.shape}"
                )
            return out

        self.kd = expand("kd", self._kd_raw)
        self.kp = expand("kp", self._kp_raw)
        self._ref_full = True
        if self._q_ref is not None:
            size = self._q_ref.size
            if size is not None and size not in (nq, na):
                raise ShapeError(
                    "q_ref", f"expected ({nq},) (a configuration) or ({na},), got ({size},)"
                )
            self._ref_full = size != na
            self._q_ref.bind(nq if self._ref_full else na)
        self._cov = self.sigma**2 * np.eye(nv)
        self._var = self.sigma**2
        self._fix_cov()

    def _fix_cov(self) -> None:
        """The ``identity`` covariance σ² I, read only, in a Gaussian checked once: each
        tick's prior is that Gaussian with the tick's mean (``Gaussian.with_mean`` checks the
        mean)."""
        self._cov.setflags(write=False)
        self._template = Gaussian(np.zeros(self._cov.shape[0]), self._cov, name="prior")

    def _posture_error(self, model, t: float) -> np.ndarray:
        """Floating base: the velocity (nv,) from ``q`` to ``q_ref`` (on the manifold)."""
        q_ref = self._q_ref(t)
        if self._ref_full:
            return model.difference(model.q, q_ref)
        nb = int(model.n_base)
        e = np.zeros(int(model.nv))
        e[nb:] = q_ref - model.q[nb + 1 :]
        return e

    def compute_prior(self, model, t: float) -> Gaussian:
        if self._model is not model:
            self.bind(model)
        # the model's own state arrays (set by its update), read without the copies of
        # ``model.qd`` / ``model.q``: every product below is a fresh array
        mean = -self.kd * model._qd  # (n,)
        if self._use_kp:
            if self._floating:
                mean += self.kp * self._posture_error(model, t)
            else:
                mean += self.kp * (self._q_ref(t) - model._q)
        if self.weighting == "identity":
            return self._template.with_mean(mean, name="prior")
        else:
            Minv = np.linalg.inv(model.mass_matrix())
            cov = self._var * 0.5 * (Minv + Minv.T)
        return Gaussian(mean, cov, name="prior")

    def __repr__(self) -> str:
        return f"DefaultPrior(sigma={self.sigma}, weighting={self.weighting!r})"
