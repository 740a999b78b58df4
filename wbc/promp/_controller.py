"""The ProMP stochastic feedback controller (Paraschos et al.; the paper's Eq. 3, Sec. III-D).

For the double integrator ``ẏ = A y + B u`` (``A = [[0, I], [0, 0]]``, ``B = [0; I]``,
``B⁺ = [0, I]``, ``c = 0``) and ``u = K_t y + k_t + ε_u``, ``ε_u ~ N(0, Σ_u / dt)``:

    C_t = Ψ_t Σ_w Ψ_{t+dt}ᵀ
    Σ_s = (Σ_{t+dt} − C_tᵀ Σ_t⁻¹ C_t) / dt            (symmetrised, eigenvalues clipped at 0)
    K_t = B⁺ (Ψ'_t Σ_w Ψ_tᵀ − A Σ_t − ½ Σ_s) Σ_t⁻¹
    k_t = B⁺ (Ψ'_t μ_w − (A + B K_t) μ_t − c)
    Σ_u = B⁺ Σ_s B⁺ᵀ

``Σ_{t+dt} − C_tᵀ Σ_t⁻¹ C_t`` is the covariance of ``y_{t+dt}`` given ``y_t``; it is computed
as ``D Σ_w Dᵀ − (D Σ_w Ψ_tᵀ) Σ_t⁻¹ (Ψ_t Σ_w Dᵀ)`` with ``D = Ψ_{t+dt} − Ψ_t``, which is the
same in exact arithmetic and avoids cancelling two O(1) terms to get an O(dt²) one.

Time handling: the gains at time ``t`` are those of ``τ = clip(t, 0, T − dt)``, so the last
steps (``t + dt > T``) use the pair ``(T − dt, T)`` (a backward difference), and times after
the end hold the last gains. On the grid ``t = j·dt``, ``j = 0 … floor(T / dt)``, the gains
are computed once, vectorised, when the controller is built (``precompute=True``); other
times are computed on demand.

Robust tracking (paper Sec. III-D, Eq. 10–12), with ``robust=True``:

    γ(y) = 1 / (1 + exp(−(log N(y | μ_t, Σ_t) / β − α)))
    μ̃ = γ μ_t + (1 − γ) y,     μ̃' = [xd part of μ'_t ; xdd part of μ'_t + K_SC (μ_t − μ̃)]

and ``μ̃, μ̃'`` replace ``μ_t, Ψ'_t μ_w`` in ``k_t``, so that the mean command is
``u = xdd_demo(t) + γ K_t (y − μ_t) + (1 − γ) K_SC (μ_t − y)``. Defaults: ``β`` such that
``γ = 1 − 1e-4`` at ``y = μ_t`` and ``α = α_t`` chosen at each time so that ``γ = 0.5`` where
the squared Mahalanobis distance reaches the χ²(2d) 0.99 quantile ``q``; together
``γ = expit((q − m²) / (2β))``, ``β = q / (2 ln 9999)``. A user ``alpha`` is used as a constant
with the full log-density, as in the paper. ``K_SC`` defaults to ``[100 I, 20 I]`` [1/s², 1/s]
(critically damped, 10 rad/s).

Priority (math.md §3.2): the covariance the command hands to the solver, which sets the task's
weight in the prioritisation. ``priority="spread"`` (default) maps the demonstrated state
spread through a reference feedback law, ``K_ref Σ_t K_refᵀ`` with ``K_ref = [k_p I, k_d I]``
(``priority_gains = (k_p, k_d)``, default ``(400 s⁻², 40 s⁻¹)``): the acceleration needed to
correct a deviation of the demonstrated size. ``"command"`` is the spread of the ProMP's own
command over the demonstrated states, ``K_t Σ_t K_tᵀ + Σ_u / dt``; ``"literal"`` the literal
Eq. 3 covariance ``Σ_u / dt``; a matrix ``(d, d)`` a fixed covariance at every time.

Stochastic execution: with ``rng`` set, :meth:`acceleration` draws its mean from
``N(K_t y + k_t, Σ_u / dt)`` (the stochastic controller of Eq. 3, which reproduces the
demonstrated distribution) while its covariance stays the priority.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.special import chdtri, expit

from wbc._validation import as_array, as_covariance, as_matrix, as_positive, as_vector
from wbc.errors import InvalidInputError, NotPSDError, ShapeError
from wbc.promp._promp import ProMP

__all__ = [
    "DEFAULT_PRIORITY_GAINS",
    "PRIORITIES",
    "PRIORITY_ABLATIONS",
    "Gains",
    "ProMPController",
    "ablate_priorities",
]

#: Priority models by name (math.md §3.2); a (d, d) matrix is a fixed priority.
PRIORITIES = ("spread", "command", "literal")
#: Default ``(k_p [1/s²], k_d [1/s])`` of the reference feedback law of ``priority="spread"``.
DEFAULT_PRIORITY_GAINS = (400.0, 40.0)
#: The priority ablations of the experiments (:func:`ablate_priorities`).
PRIORITY_ABLATIONS = ("learned", "time_average", "equal", "literal")

#: Probability mass of the χ²(2d) quantile where the default γ is 0.5.
ROBUST_QUANTILE = 0.99
#: Default γ at the mean ``y = μ_t`` (sets the default β).
ROBUST_GAMMA_AT_MEAN = 1.0 - 1e-4
#: Default K_SC: stiffness [1/s²] and damping [1/s] per dimension.
ROBUST_KP = 100.0
ROBUST_KD = 20.0

#: Chunk of grid times computed together when precomputing gains (bounds the memory).
_CHUNK = 256
#: A time is on the grid when |t/dt − j| is below this.
_GRID_TOL = 1e-6


class Gains(NamedTuple):
    """Controller gains at one time: ``u = K y + k + ε_u``, ``ε_u ~ N(0, cov_u / dt)``."""

    K: np.ndarray  # (d, 2d) [1/s², 1/s]
    k: np.ndarray  # (d,) [units / s²]
    cov_u: np.ndarray  # (d, d) Σ_u (vanishes with dt; the command covariance is Σ_u / dt)


_F8 = np.dtype(np.float64)
_GAUSSIAN = None


def _gaussian(mean: np.ndarray, cov: np.ndarray):
    """The command as a :class:`wbc.solvers.Gaussian` (checked by its constructor)."""
    global _GAUSSIAN
    if _GAUSSIAN is None:
        # Imported on first use: wbc.solvers imports the solver modules, which the ProMP
        # code does not need otherwise.
        from wbc.solvers import Gaussian

        _GAUSSIAN = Gaussian
    return _GAUSSIAN(mean, cov, name="acceleration")


def _expit(x: float) -> float:
    """The logistic function ``1 / (1 + exp(−x))`` of one float, without overflow."""
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


class ProMPController:
    """Stochastic feedback controller that reproduces a ProMP on a double integrator.

    Works for any dimension ``d`` (a joint-space or a task-space ProMP); the command is the
    acceleration ``xdd`` of the ProMP's ``d`` coordinates.

    Parameters
    ----------
    promp : ProMP
        The primitive; ``Σ_t`` must be positive definite at every time (a ProMP from
        :meth:`ProMP.fit` is; one conditioned *exactly* on a via-point is singular there,
        so condition with a small ``cov`` for control).
    dt : float
        Control step [s], ``0 < dt < duration``.
    robust : bool
        Use the robust tracking of the paper's Sec. III-D.
    alpha : float, optional
        Offset ``α`` of the sigmoid in ``γ`` (paper Eq. 11); default: time-varying, see the
        module docstring.
    beta : float, optional
        Scale ``β > 0`` of the log-likelihood in ``γ``; default ``q / (2 ln 9999)``.
    K_sc : array_like, shape (d, 2d), optional
        Feedback gains ``K_SC`` of the robust term [1/s², 1/s]; default ``[100 I, 20 I]``.
    precompute : bool
        Compute the gains on the grid ``j·dt`` up front (default). Otherwise every call
        computes them.
    priority : "spread" | "command" | "literal" | array_like (d, d)
        The covariance :meth:`acceleration` hands to the solver (the task's priority; module
        docstring and math.md §3.2). Default ``"spread"``.
    priority_gains : (float, float), optional
        ``(k_p [1/s²], k_d [1/s])`` of ``K_ref`` for ``priority="spread"``; default
        :data:`DEFAULT_PRIORITY_GAINS`.
    rng : numpy.random.Generator | int, optional
        Sample the commands (stochastic execution): each :meth:`acceleration` draws its mean
        from ``N(K_t y + k_t, Σ_u / dt)``. None (default): the mean command.

    Raises
    ------
    NotPSDError
        ``Σ_t`` is not positive definite at some time of the grid, or a fixed ``priority``
        is not symmetric positive definite.
    InvalidInputError
        A flag that is not a bool, an unknown ``priority`` name, gains that are not positive.
    """

    def __init__(
        self,
        promp: ProMP,
        dt: float,
        *,
        robust: bool = False,
        alpha: float | None = None,
        beta: float | None = None,
        K_sc=None,
        precompute: bool = True,
        priority="spread",
        priority_gains=None,
        rng=None,
    ):
        if not isinstance(promp, ProMP):
            raise InvalidInputError("promp", f"expected a ProMP, got {type(promp).__name__}")
        self._pm = promp
        d = promp.n_dims
        self._d = d
        T = promp.duration
        self._dt = as_positive("dt", dt)
        if self._dt >= T:
            raise InvalidInputError("dt", f"must be smaller than the duration {T:.6g} s, got {dt}")
        self._robust = _as_flag("robust", robust)
        precompute = _as_flag("precompute", precompute)
        self._set_priority(priority, priority_gains)
        self._rng = _as_rng(rng)
        q = float(chdtri(2 * d, 1.0 - ROBUST_QUANTILE))  # χ²(2d) quantile
        self._q = q
        self._beta = (
            q / (2.0 * np.log(ROBUST_GAMMA_AT_MEAN / (1.0 - ROBUST_GAMMA_AT_MEAN)))
            if beta is None
            else as_positive("beta", beta)
        )
        if alpha is None:
            self._alpha = None
        else:
            self._alpha = float(as_array("alpha", alpha, ndim=0))
        if K_sc is None:
            ksc = np.hstack([ROBUST_KP * np.eye(d), ROBUST_KD * np.eye(d)])
        else:
            ksc = as_matrix("K_sc", K_sc, d, 2 * d).copy()
        ksc.setflags(write=False)
        self._K_sc = ksc  # (d, 2d)

        # Double integrator (math.md §1).
        self._A = np.block([[np.zeros((d, d)), np.eye(d)], [np.zeros((d, d)), np.zeros((d, d))]])
        self._B = np.vstack([np.zeros((d, d)), np.eye(d)])  # (2d, d)
        self._Bp = np.hstack([np.zeros((d, d)), np.eye(d)])  # (d, 2d) = B⁺

        self._n_grid = int(np.floor(T / self._dt + _GRID_TOL)) + 1
        self._grid: dict[str, np.ndarray] | None = None
        if precompute:
            tau = self._tau(np.arange(self._n_grid) * self._dt)
            parts = [self._compute(tau[i : i + _CHUNK]) for i in range(0, tau.shape[0], _CHUNK)]
            self._grid = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
            # The per-tick path (:meth:`_acceleration`) indexes these directly.
            self._grid_arrays = self._tick_arrays(self._grid)

    # ------------------------------------------------------------------ attributes

    @property
    def promp(self) -> ProMP:
        """The primitive."""
        return self._pm

    @property
    def dt(self) -> float:
        """Control step [s]."""
        return self._dt

    @property
    def n_dims(self) -> int:
        """Dimension ``d`` of the command."""
        return self._d

    @property
    def robust(self) -> bool:
        """Whether robust tracking is on."""
        return self._robust

    @property
    def alpha(self) -> float | None:
        """``α``, or None for the time-varying default."""
        return self._alpha

    @property
    def beta(self) -> float:
        """``β``."""
        return self._beta

    @property
    def K_sc(self) -> np.ndarray:
        """``K_SC``, shape (d, 2d) [1/s², 1/s]."""
        return self._K_sc

    @property
    def grid(self) -> np.ndarray:
        """The times ``j·dt`` [s] whose gains are precomputed, shape (n_grid,)."""
        return np.arange(self._n_grid) * self._dt

    @property
    def priority(self) -> str:
        """The priority model: ``"spread"``, ``"command"``, ``"literal"`` or ``"fixed"``."""
        return self._priority

    @property
    def priority_gains(self) -> tuple[float, float]:
        """``(k_p [1/s²], k_d [1/s])`` of ``K_ref`` (used by ``priority="spread"``)."""
        return self._priority_gains

    @property
    def rng(self) -> np.random.Generator | None:
        """The generator of the sampled commands, or None (mean commands)."""
        return self._rng

    def __repr__(self) -> str:
        return (
            f"ProMPController(n_dims={self._d}, dt={self._dt:.4g}, robust={self._robust}, "
            f"priority={self._priority!r}, sampled={self._rng is not None})"
        )

    # ------------------------------------------------------------------ priority

    def _set_priority(self, priority, gains) -> None:
        d = self._d
        if gains is None:
            gains = DEFAULT_PRIORITY_GAINS
        if isinstance(gains, str | bytes) or not isinstance(gains, Sequence | np.ndarray):
            raise InvalidInputError(
                "priority_gains", f"expected a pair (k_p, k_d) of positive floats, got {gains!r}"
            )
        if len(gains) != 2:
            raise InvalidInputError(
                "priority_gains", f"expected a pair (k_p, k_d), got {len(gains)} values"
            )
        kp = as_positive("priority_gains[0]", gains[0])
        kd = as_positive("priority_gains[1]", gains[1], allow_zero=True)
        self._priority_gains = (kp, kd)
        self._priority_fixed = None
        if isinstance(priority, str):
            if priority not in PRIORITIES:
                raise InvalidInputError(
                    "priority",
                    f"expected one of {list(PRIORITIES)} or a ({d}, {d}) matrix, got {priority!r}",
                )
            self._priority = priority
            return
        if isinstance(priority, bool) or priority is None:
            raise InvalidInputError(
                "priority",
                f"expected one of {list(PRIORITIES)} or a ({d}, {d}) matrix, got {priority!r}",
            )
        fixed = as_covariance("priority", priority, d).copy()
        try:
            np.linalg.cholesky(fixed)
        except np.linalg.LinAlgError:
            raise NotPSDError("priority", "a fixed priority must be positive definite") from None
        fixed.setflags(write=False)
        self._priority = "fixed"
        self._priority_fixed = fixed

    def _priority_of(self, g: dict[str, np.ndarray]) -> np.ndarray:
        """The priority covariance (L, d, d) from the gains ``g`` at L times."""
        d = self._d
        L = g["K"].shape[0]
        if self._priority == "fixed":
            return np.broadcast_to(self._priority_fixed, (L, d, d)).copy()
        lit = g["cov_u"] / self._dt
        if self._priority == "literal":
            return lit.copy()
        S = g["Sigma"]  # (L, 2d, 2d)
        if self._priority == "command":
            K = g["K"]
            out = K @ S @ K.transpose(0, 2, 1) + lit
        else:  # spread: K_ref Σ_t K_refᵀ, K_ref = [k_p I, k_d I]
            kp, kd = self._priority_gains
            Sxx, Sxv, Svv = S[:, :d, :d], S[:, :d, d:], S[:, d:, d:]
            out = kp * kp * Sxx + kp * kd * (Sxv + Sxv.transpose(0, 2, 1)) + kd * kd * Svv
        return 0.5 * (out + out.transpose(0, 2, 1))

    def priority_cov(self, t: float) -> np.ndarray:
        """The priority covariance (d, d) at time ``t`` [s]: the covariance of
        :meth:`acceleration` at ``t`` (for any state). Returns a copy."""
        return self._at(self._time(t))["prio"].copy()

    def priority_series(self) -> np.ndarray:
        """The priority covariance on :attr:`grid`, shape (n_grid, d, d). Returns a copy."""
        if self._grid is not None:
            return self._grid["prio"].copy()
        tau = self._tau(self.grid)
        return np.concatenate(
            [self._compute(tau[i : i + _CHUNK])["prio"] for i in range(0, tau.shape[0], _CHUNK)]
        )

    def command_cov(self, t: float) -> np.ndarray:
        """``Σ_u / dt`` (d, d) at time ``t`` [s]: the covariance of the sampled command noise
        (the literal Eq. 3 covariance; not the priority unless ``priority="literal"``)."""
        return self._at(self._time(t))["cov_u"] / self._dt

    def with_priority(self, priority, priority_gains=None) -> ProMPController:
        """A controller with the same primitive, step, robust tracking and ``rng`` (shared)
        and another ``priority`` (a name or a fixed (d, d) matrix). The gains are reused."""
        new = copy.copy(self)
        new._set_priority(
            priority, self._priority_gains if priority_gains is None else priority_gains
        )
        if self._grid is not None:
            new._grid = dict(self._grid)
            new._grid["prio"] = new._priority_of(new._grid)
            new._grid_arrays = new._tick_arrays(new._grid)
        return new

    # ------------------------------------------------------------------ gains

    def _tau(self, t: np.ndarray) -> np.ndarray:
        return np.clip(t, 0.0, self._pm.duration - self._dt)

    def _compute(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Gains and the reference at the (already clipped) times ``tau`` (L,)."""
        pm, dt = self._pm, self._dt
        A, B, Bp = self._A, self._B, self._Bp
        Sw, mw = pm.cov_w, pm.mean_w
        t_next = np.minimum(tau + dt, pm.duration)
        psi = pm._psi(tau, (0, 1))  # (L, 2d, dN)      Ψ_t
        psi_d = pm._psi(tau, (1, 2))  # (L, 2d, dN)    Ψ'_t
        D = pm._psi(t_next, (0, 1)) - psi  # (L, 2d, dN)  Ψ_{t+dt} − Ψ_t
        SwPsiT = Sw @ psi.transpose(0, 2, 1)  # (L, dN, 2d)
        Sigma = psi @ SwPsiT  # (L, 2d, 2d)
        Sigma = 0.5 * (Sigma + Sigma.transpose(0, 2, 1))
        try:
            chol = np.linalg.cholesky(Sigma)  # (L, 2d, 2d)
        except np.linalg.LinAlgError:
            bad = [float(t) for t, S in zip(tau, Sigma) if np.linalg.eigvalsh(S)[0] <= 0.0]
            raise NotPSDError(
                "promp",
                f"the state covariance Σ_t is not positive definite at t = {bad[:3]} s "
                "(a ProMP conditioned exactly? condition with a small cov to control it)",
            ) from None
        eye = np.broadcast_to(np.eye(Sigma.shape[-1]), Sigma.shape)
        Sinv = np.linalg.solve(Sigma, eye)  # (L, 2d, 2d)
        Sinv = 0.5 * (Sinv + Sinv.transpose(0, 2, 1))
        logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)  # (L,)

        mu = psi @ mw  # (L, 2d)
        dmu = psi_d @ mw  # (L, 2d)   [xd; xdd] of the mean
        # Covariance of y_{t+dt} given y_t, then Σ_s.
        X = D @ SwPsiT  # (L, 2d, 2d)   D Σ_w Ψ_tᵀ
        cond = D @ Sw @ D.transpose(0, 2, 1) - X @ Sinv @ X.transpose(0, 2, 1)
        Ss = 0.5 * (cond + cond.transpose(0, 2, 1)) / dt
        lam, vec = np.linalg.eigh(Ss)
        Ss = (vec * np.clip(lam, 0.0, None)[:, None, :]) @ vec.transpose(0, 2, 1)
        Ss = 0.5 * (Ss + Ss.transpose(0, 2, 1))  # (L, 2d, 2d)

        M = psi_d @ SwPsiT  # (L, 2d, 2d)   Ψ'_t Σ_w Ψ_tᵀ
        K = Bp @ (M - A @ Sigma - 0.5 * Ss) @ Sinv  # (L, d, 2d)
        ABK = A + B @ K  # (L, 2d, 2d)
        k = (Bp @ (dmu - (ABK @ mu[..., None])[..., 0])[..., None])[..., 0]  # (L, d)
        cov_u = Bp @ Ss @ Bp.T  # (L, d, d)
        cov_u = 0.5 * (cov_u + cov_u.transpose(0, 2, 1))
        lam_u, vec_u = np.linalg.eigh(cov_u / dt)
        noise = vec_u * np.sqrt(np.clip(lam_u, 0.0, None))[:, None, :]  # F Fᵀ = Σ_u / dt
        g = {
            "K": K,
            "k": k,
            "cov_u": cov_u,
            "mu": mu,
            "dmu": dmu,
            "Sinv": Sinv,
            "logdet": logdet,
            "Sigma": Sigma,
            "noise": noise,
        }
        g["prio"] = self._priority_of(g)
        return g

    def _tick_arrays(self, g: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """What one tick needs, per time (L, ...): ``K``, ``k``, the priority covariance,
        ``μ_t``, the acceleration part of ``μ'_t``, ``Σ_t⁻¹``, ``log det Σ_t``, and the factor
        ``F`` (``F Fᵀ = Σ_u / dt``) of the sampled command noise."""
        d = self._d
        return (
            g["K"],
            g["k"],
            g["prio"],
            g["mu"],
            np.ascontiguousarray(g["dmu"][:, d:]),
            g["Sinv"],
            g["logdet"],
            g["noise"],
        )

    def _time(self, t) -> float:
        if type(t) is float and 0.0 <= t < math.inf:  # the common case, at once
            return t
        v = as_array("t", t)
        if v.ndim != 0:
            raise ShapeError("t", f"expected a scalar time, got shape {v.shape}")
        v = float(v)
        if v < -_GRID_TOL * self._dt:
            raise InvalidInputError("t", f"time must be >= 0, got {v}")
        return v

    def _at(self, t: float) -> dict[str, np.ndarray]:
        """Gains and reference at time ``t`` (from the grid where possible)."""
        if self._grid is not None:
            jf = t / self._dt
            j = round(jf)
            if abs(jf - j) <= _GRID_TOL or j >= self._n_grid:
                j = min(j, self._n_grid - 1)
                return {key: val[j] for key, val in self._grid.items()}
        out = self._compute(self._tau(np.array([t])))
        return {key: val[0] for key, val in out.items()}

    def gains(self, t: float) -> Gains:
        """``(K_t, k_t, Σ_u)`` at time ``t`` [s] (see the module docstring for the clamping).

        ``Σ_u`` is the covariance of math.md §3, which vanishes with ``dt``; the command
        covariance handed to the prioritisation is ``Σ_u / dt`` (see :meth:`acceleration`).
        Returns copies.
        """
        g = self._at(self._time(t))
        return Gains(g["K"].copy(), g["k"].copy(), g["cov_u"].copy())

    # ------------------------------------------------------------------ commands

    def _states(self, y) -> tuple[np.ndarray, bool]:
        a = as_array("y", y)
        two_d = 2 * self._d
        if a.ndim == 1 and a.shape[0] == two_d:
            return a[None], True
        if a.ndim == 2 and a.shape[1] == two_d:
            return a, False
        raise ShapeError("y", f"expected shape ({two_d},) or (n, {two_d}), got {a.shape}")

    def _gamma(self, g: dict[str, np.ndarray], Y: np.ndarray) -> np.ndarray:
        e = Y - g["mu"]  # (n, 2d)
        m2 = np.einsum("ni,ij,nj->n", e, g["Sinv"], e)  # squared Mahalanobis distance
        if self._alpha is None:
            arg = (self._q - m2) / (2.0 * self._beta)
        else:
            logp = -0.5 * (m2 + g["logdet"] + 2 * self._d * np.log(2.0 * np.pi))
            arg = logp / self._beta - self._alpha
        return expit(arg)

    def gamma(self, t: float, y):
        """Robust-tracking weight ``γ(y)`` in ``[0, 1]`` at time ``t`` [s]: a float for one
        state (2d,), an array (n,) for states (n, 2d). Defined whether or not ``robust``."""
        g = self._at(self._time(t))
        Y, single = self._states(y)
        gam = self._gamma(g, Y)
        return float(gam[0]) if single else gam

    def _mean(self, g: dict[str, np.ndarray], Y: np.ndarray) -> np.ndarray:
        K, k = g["K"], g["k"]
        if not self._robust:
            return Y @ K.T + k  # (n, d)
        gam = self._gamma(g, Y)[:, None]  # (n, 1)
        mu, dmu = g["mu"], g["dmu"]
        mu_r = gam * mu + (1.0 - gam) * Y  # (n, 2d)   μ̃
        dmu_r = np.broadcast_to(dmu, Y.shape).copy()  # (n, 2d)   μ̃'
        dmu_r[:, self._d :] += (mu - mu_r) @ self._K_sc.T
        ABK = self._A + self._B @ K  # (2d, 2d)
        k_r = (dmu_r - mu_r @ ABK.T) @ self._Bp.T  # (n, d)   k_t with μ̃, μ̃'
        return Y @ K.T + k_r

    def mean_acceleration(self, t: float, y) -> np.ndarray:
        """Mean command ``K_t y + k_t`` (robust: with ``μ̃, μ̃'``) [units/s²] at time ``t`` [s]
        for one state (2d,) → (d,), or a batch (n, 2d) → (n, d)."""
        g = self._at(self._time(t))
        Y, single = self._states(y)
        u = self._mean(g, Y)
        return u[0] if single else u

    def acceleration(self, t: float, y):
        """The command over ``xdd`` at time ``t`` [s] and state ``y = [x; xd]`` (2d,), as a
        :class:`wbc.solvers.Gaussian`: mean ``K_t y + k_t`` (robust: with ``μ̃, μ̃'``; with
        ``rng``: plus a draw of ``N(0, Σ_u / dt)``), covariance the priority
        (:meth:`priority_cov`; ``Σ_u / dt`` for ``priority="literal"``). Returns fresh arrays.
        """
        two_d = 2 * self._d
        if not (
            type(y) is np.ndarray
            and y.dtype == _F8
            and y.shape == (two_d,)
            and math.isfinite(sum(y.tolist()))  # NaN, ±inf: a non-finite sum
        ):
            y = as_vector("y", y, two_d)
        return self._acceleration(self._time(t), y)

    def _acceleration(self, t: float, y: np.ndarray):
        """The computation of :meth:`acceleration`, once it has checked ``t`` (a float
        ``>= 0`` [s]) and ``y`` (a finite float64 array (2d,)): from the precomputed gains on
        the grid, or computed for ``t`` off it; the Gaussian's constructor checks the result.

        With the double integrator's ``A``, ``B``, ``B⁺`` the mean ``K_t y + k_t`` with
        ``μ̃, μ̃'`` in ``k_t`` (robust tracking) expands to
        ``ẍ_demo(t) + γ K_t (y − μ_t) + (1 − γ) K_SC (μ_t − y)``, evaluated as such.
        """
        j = -1
        if self._grid is not None:
            arrays = self._grid_arrays
            jf = t / self._dt
            if jf >= self._n_grid - 0.5:  # at or after the end: the last gains
                j = self._n_grid - 1
            else:
                j = round(jf)
                if abs(jf - j) > _GRID_TOL:
                    j = -1
        if j < 0:  # off the grid (or no grid): the gains of this time, computed now
            arrays = self._tick_arrays(self._compute(self._tau(np.array([t]))))
            j = 0
        K_all, k_all, cov_all, mu_all, acc_all, Sinv_all, logdet_all, noise_all = arrays
        K = K_all[j]  # (d, 2d)
        cov = cov_all[j].copy()  # (d, d)  the priority, a fresh array
        if not self._robust:
            mean = K.dot(y) + k_all[j]
            if self._rng is not None:
                mean += noise_all[j].dot(self._rng.standard_normal(self._d))
            return _gaussian(mean, cov)
        e = y - mu_all[j]  # (2d,)
        m2 = float(e.dot(Sinv_all[j].dot(e)))  # squared Mahalanobis distance
        if self._alpha is None:
            arg = (self._q - m2) / (2.0 * self._beta)
        else:
            logp = -0.5 * (m2 + float(logdet_all[j]) + 2 * self._d * math.log(2.0 * math.pi))
            arg = logp / self._beta - self._alpha
        gam = _expit(arg)
        mean = acc_all[j] + gam * K.dot(e) - (1.0 - gam) * self._K_sc.dot(e)
        if self._rng is not None:
            mean += noise_all[j].dot(self._rng.standard_normal(self._d))
        return _gaussian(mean, cov)


def _as_flag(name: str, value) -> bool:
    """A bool, or a typed error (``"no"``, 0, 1 and None are not flags)."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise InvalidInputError(name, f"expected True or False, got {value!r}")


def _as_rng(rng) -> np.random.Generator | None:
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise InvalidInputError("rng", f"expected a numpy Generator, an int seed or None, got {rng!r}")


def ablate_priorities(controllers, mode: str) -> list[ProMPController]:
    """The controllers with their priorities ablated (the experiments' rows, issue 7).

    ``mode``: ``"learned"`` the controllers as they are; ``"time_average"`` each one's
    priority replaced by the time average of its own :meth:`~ProMPController.priority_series`
    (priority fixed in time); ``"equal"`` every one gets ``c I_d`` with ``c`` the mean over the
    controllers and the grid of ``tr(cov) / d`` (equal priorities, same overall scale);
    ``"literal"`` every one with ``priority="literal"`` (``Σ_u / dt``).
    """
    if not isinstance(mode, str) or mode not in PRIORITY_ABLATIONS:
        raise InvalidInputError("mode", f"expected one of {list(PRIORITY_ABLATIONS)}, got {mode!r}")
    ctrls = list(controllers)
    for i, c in enumerate(ctrls):
        if not isinstance(c, ProMPController):
            raise InvalidInputError(
                f"controllers[{i}]", f"expected a ProMPController, got {type(c).__name__}"
            )
    if mode == "learned":
        return ctrls
    if mode == "literal":
        return [c.with_priority("literal") for c in ctrls]
    series = [c.priority_series() for c in ctrls]
    if mode == "time_average":
        return [c.with_priority(s.mean(axis=0)) for c, s in zip(ctrls, series)]
    scale = float(
        np.mean([np.trace(s, axis1=1, axis2=2).mean() / c.n_dims for c, s in zip(ctrls, series)])
    )
    return [c.with_priority(scale * np.eye(c.n_dims)) for c in ctrls]
