"""Probabilistic movement primitives: learning, marginals, sampling, conditioning, saving.

Conventions (see ``docs/promp.md``):

- A ProMP over ``d`` dimensions has ``N`` basis functions per dimension and weights
  ``w`` of length ``d·N``, laid out dimension-major: ``w = [w⁽¹⁾; …; w⁽ᵈ⁾]``, ``w⁽ᵃ⁾ ∈ ℝᴺ``.
- Time ``t`` [s] runs over ``[0, duration]``; the phase is ``z = t / duration``.
- The state is ``y = [x; xd]`` (all positions, then all velocities), ``2d`` entries, and
  ``y_t = Ψ_t w`` with ``Ψ_t = [blockdiag(φ_tᵀ); blockdiag(φ'_tᵀ)]`` (``2d × dN``), where
  ``φ'`` is the derivative with respect to *time* (``zd · dφ/dz``).
- Times outside ``[0, duration]`` (beyond a relative tolerance of 1e-9) raise
  :class:`~wbc.errors.InvalidInputError`; the controller clamps its own times instead.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wbc._io import atomic_open, check_fields, load_npz
from wbc._validation import as_array, as_covariance, as_positive, as_vector
from wbc.errors import (
    FileFormatError,
    InvalidInputError,
    NotPSDError,
    ShapeError,
    WbcError,
)
from wbc.promp._basis import GaussianBasis

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "ProMP"]

#: Value of the ``format`` field of a saved ProMP.
FORMAT_NAME = "wbc.promp.ProMP"
#: Version of the save format written by :meth:`ProMP.save` (the only one :meth:`ProMP.load`
#: reads).
FORMAT_VERSION = 1
#: The kind and number of dimensions of each field of a ProMP file (wbc._io.check_fields).
_FILE_SCHEMA: dict[str, tuple[str, int | None]] = {
    "format": ("str", 0),
    "version": ("int", 0),
    "n_dims": ("int", 0),
    "duration": ("float", 0),
    "basis_centers": ("float", 1),
    "basis_width": ("float", 0),
    "mean_w": ("float", 1),
    "cov_w": ("float", 2),
}

#: Relative tolerance on times just outside ``[0, duration]`` (floating-point round-off).
TIME_RTOL = 1e-9

#: Jitters tried, in turn, when an exact conditioning meets a singular innovation covariance
#: (relative to its size for an isotropic weight covariance; see ProMP.condition).
_JITTERS = (0.0, 1e-12, 1e-10, 1e-8)

_Demo = tuple[Any, Any]

#: Regularisation targets of :meth:`ProMP.fit` (``cov_reg_target``).
_COV_REG_TARGETS = ("diagonal", "isotropic")


def _as_rng(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, int | np.integer):
        return np.random.default_rng(rng)
    raise InvalidInputError("rng", f"expected a numpy Generator, an int seed or None, got {rng!r}")


def _as_count(name: str, n) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise InvalidInputError(name, f"expected an integer, got {n!r}")
    if n < 0:
        raise InvalidInputError(name, f"expected a non-negative integer, got {n}")
    return int(n)


def _psd_factor(cov: np.ndarray) -> np.ndarray:
    """``F`` with ``F Fᵀ = cov`` for a symmetric PSD ``cov`` (eigen-decomposition, so that a
    singular covariance, e.g. after exact conditioning, is fine)."""
    lam, vec = np.linalg.eigh(cov)
    return vec * np.sqrt(np.clip(lam, 0.0, None))


class ProMP:
    """A probabilistic movement primitive ``p(w) = N(μ_w, Σ_w)`` over ``d`` dimensions.

    Usually built by :meth:`fit` or :meth:`load`; the constructor takes the distribution as it
    is. A ProMP is immutable: :meth:`condition` returns a new one.

    Parameters
    ----------
    mean_w : array_like, shape (d·N,)
        Weight mean ``μ_w`` (dimension-major).
    cov_w : array_like, shape (d·N, d·N)
        Weight covariance ``Σ_w``; symmetric positive semi-definite.
    duration : float
        Duration ``T`` [s] the primitive is played over.
    basis : GaussianBasis
        The basis (``N`` functions of the phase).
    n_dims : int
        Number of dimensions ``d``.
    """

    __slots__ = ("_basis", "_cov_w", "_duration", "_factor", "_mean_w", "_n_dims")

    def __init__(self, mean_w, cov_w, duration: float, basis: GaussianBasis, n_dims: int):
        if not isinstance(basis, GaussianBasis):
            got = type(basis).__name__
            raise InvalidInputError("basis", f"expected a GaussianBasis, got {got}")
        if isinstance(n_dims, bool) or not isinstance(n_dims, int | np.integer) or n_dims < 1:
            raise InvalidInputError("n_dims", f"expected a positive integer, got {n_dims!r}")
        n_w = int(n_dims) * basis.n_basis
        mw = as_vector("mean_w", mean_w, n_w).copy()
        cw = as_covariance("cov_w", cov_w, n_w).copy()
        mw.setflags(write=False)
        cw.setflags(write=False)
        self._mean_w = mw  # (dN,)
        self._cov_w = cw  # (dN, dN)
        self._duration = as_positive("duration", duration)
        self._basis = basis
        self._n_dims = int(n_dims)
        self._factor: np.ndarray | None = None

    # ------------------------------------------------------------------ learning

    @classmethod
    def fit(
        cls,
        demos: Sequence[_Demo],
        n_basis: int = 20,
        *,
        width_factor: float = 1.0,
        ridge: float = 1e-10,
        cov_reg: float = 1e-2,
        cov_reg_target: str = "diagonal",
        duration: float | None = None,
        basis: GaussianBasis | None = None,
    ) -> ProMP:
        """Learn a ProMP from demonstrations.

        Each demonstration is time-normalised to the phase ``z = (t - t_0) / (t_end - t_0)``
        and fitted by ridge regression on the positions,
        ``w_i = (ΦᵀΦ + λ I)⁻¹ Φᵀ Y_i`` with ``λ = ridge · tr(ΦᵀΦ) / N`` (relative, so it does
        not depend on the number of samples). Then ``μ_w = mean(w_i)`` and
        ``Σ_w = C + cov_reg · D`` with ``C = cov(w_i)`` (sample covariance, ``ddof = 1``; zero
        for one demonstration) and a regularisation target ``D`` (math.md §2, **choice**):
        ``cov_reg_target="diagonal"`` (default) shrinks towards the diagonal of ``C``,
        ``D = diag(max(C_kk, 1e-6 · tr(C_aa) / N))`` per dimension ``a``, so the added
        variance at each time is proportional to the demonstrated one and the contrast between
        precise and loose phases (which carries a task's priority) does not depend on
        ``cov_reg``; ``"isotropic"`` adds ``ε_a I`` with ``ε_a = cov_reg · tr(C_aa) / N``.
        Where the demonstrations do not spread in a dimension, both use
        ``ε_a = cov_reg · mean(μ_a²)``, or ``cov_reg`` (absolute) where that is zero too.
        The regularisation keeps ``Σ_t`` invertible (the controller needs it) when there are
        fewer demonstrations than weights.

        Parameters
        ----------
        demos : sequence of (times, positions)
            ``times`` (T_i,) [s], strictly increasing; ``positions`` (T_i, d). Each demo needs
            at least 2 samples; lengths and durations may differ; all have the same ``d``.
        n_basis : int
            Basis functions per dimension ``N`` (ignored when ``basis`` is given).
        width_factor : float
            Width of the basis in centre spacings (see :meth:`GaussianBasis.uniform`).
        ridge : float
            Relative ridge ``λ`` of the per-demonstration regression (>= 0).
        cov_reg : float
            Relative strength of the regularisation of the weight covariance (>= 0).
        cov_reg_target : "diagonal" | "isotropic"
            What it adds: the diagonal of the sample covariance (default) or ``ε_a I``.
        duration : float, optional
            Duration ``T`` [s] of the primitive; default the mean demonstration duration.
        basis : GaussianBasis, optional
            Use this basis instead of ``GaussianBasis.uniform(n_basis, width_factor=...)``.

        Raises
        ------
        InvalidInputError
            Empty ``demos``; a demo that is not a pair, has fewer than 2 samples, or whose
            times are not strictly increasing (``param`` is e.g. ``"demos[2].times"``).
        ShapeError
            Positions not 2-D, times and positions of different length, or demos of
            different dimension.
        NonFiniteError
            NaN or inf in a demo.
        """
        if basis is None:
            basis = GaussianBasis.uniform(n_basis, width_factor=width_factor)
        elif not isinstance(basis, GaussianBasis):
            got = type(basis).__name__
            raise InvalidInputError("basis", f"expected a GaussianBasis, got {got}")
        lam_rel = as_positive("ridge", ridge, allow_zero=True)
        reg = as_positive("cov_reg", cov_reg, allow_zero=True)
        if not isinstance(cov_reg_target, str) or cov_reg_target not in _COV_REG_TARGETS:
            raise InvalidInputError(
                "cov_reg_target",
                f"expected one of {list(_COV_REG_TARGETS)}, got {cov_reg_target!r}",
            )
        if isinstance(demos, np.ndarray | str | bytes) or not isinstance(demos, Sequence):
            raise InvalidInputError(
                "demos", f"expected a list of (times, positions) pairs, got {type(demos).__name__}"
            )
        if len(demos) == 0:
            raise InvalidInputError("demos", "no demonstrations given")

        n = basis.n_basis
        d = -1  # set by the first demo
        weights = []  # each (dN,)
        durations = []
        for i, demo in enumerate(demos):
            name = f"demos[{i}]"
            if not isinstance(demo, Sequence) or isinstance(demo, str) or len(demo) != 2:
                raise InvalidInputError(name, "expected a (times, positions) pair")
            t = as_vector(f"{name}.times", demo[0])
            y = as_array(f"{name}.positions", demo[1], ndim=2)  # (T_i, d)
            if y.shape[0] != t.shape[0]:
                raise ShapeError(
                    f"{name}.positions",
                    f"has {y.shape[0]} samples but times has {t.shape[0]}",
                )
            if t.shape[0] < 2:
                raise InvalidInputError(name, f"needs at least 2 samples, got {t.shape[0]}")
            if np.any(np.diff(t) <= 0.0):
                raise InvalidInputError(f"{name}.times", "times are not strictly increasing")
            if i == 0:
                d = y.shape[1]
                if d < 1:
                    raise ShapeError(f"{name}.positions", "has no dimensions (shape (T, 0))")
            elif y.shape[1] != d:
                raise ShapeError(
                    f"{name}.positions", f"has dimension {y.shape[1]}, demos[0] has {d}"
                )
            dur = float(t[-1] - t[0])
            z = (t - t[0]) / dur  # (T_i,)
            phi = basis(z)  # (T_i, N)
            gram = phi.T @ phi  # (N, N)
            lam = lam_rel * np.trace(gram) / n
            try:
                w = np.linalg.solve(gram + lam * np.eye(n), phi.T @ y)  # (N, d)
            except np.linalg.LinAlgError as exc:
                raise InvalidInputError(
                    "ridge", f"the regression of {name} is singular; use ridge > 0"
                ) from exc
            weights.append(w.T.reshape(-1))  # dimension-major (dN,)
            durations.append(dur)

        W = np.asarray(weights)  # (M, dN)
        mean_w = W.mean(axis=0)
        if W.shape[0] >= 2:
            cov_w = np.cov(W, rowvar=False, ddof=1).reshape(d * n, d * n)
        else:
            cov_w = np.zeros((d * n, d * n))
        for a in range(d):
            sl = slice(a * n, (a + 1) * n)
            var = np.diag(cov_w[sl, sl]).copy()  # (N,) weight variances of dimension a
            mean_var = float(np.mean(var))
            if mean_var > 0.0:
                if cov_reg_target == "diagonal":
                    add = reg * np.maximum(var, 1e-6 * mean_var)
                else:
                    add = np.full(n, reg * mean_var)
            else:  # no spread in this dimension
                eps = reg * float(np.mean(mean_w[sl] ** 2))
                add = np.full(n, eps if eps > 0.0 else reg)
            cov_w[sl, sl] += np.diag(add)
        cov_w = 0.5 * (cov_w + cov_w.T)
        T = float(np.mean(durations)) if duration is None else as_positive("duration", duration)
        return cls(mean_w, cov_w, T, basis, d)

    # ------------------------------------------------------------------ attributes

    @property
    def n_dims(self) -> int:
        """Number of dimensions ``d``."""
        return self._n_dims

    @property
    def n_basis(self) -> int:
        """Basis functions per dimension ``N``."""
        return self._basis.n_basis

    @property
    def n_weights(self) -> int:
        """Length of the weight vector, ``d·N``."""
        return self._n_dims * self._basis.n_basis

    @property
    def duration(self) -> float:
        """Duration ``T`` [s] the primitive is played over."""
        return self._duration

    @property
    def basis(self) -> GaussianBasis:
        """The basis."""
        return self._basis

    @property
    def mean_w(self) -> np.ndarray:
        """Weight mean ``μ_w``, read-only, shape (d·N,)."""
        return self._mean_w

    @property
    def cov_w(self) -> np.ndarray:
        """Weight covariance ``Σ_w``, read-only, shape (d·N, d·N)."""
        return self._cov_w

    def __repr__(self) -> str:
        return (
            f"ProMP(n_dims={self._n_dims}, n_basis={self.n_basis}, duration={self._duration:.4g})"
        )

    # ------------------------------------------------------------------ features

    def _times(self, t, name: str = "t") -> tuple[np.ndarray, bool]:
        """``t`` as a 1-D array inside ``[0, T]`` (clipped within the tolerance), and whether
        it was a scalar."""
        a = as_array(name, t)
        if a.ndim > 1:
            raise ShapeError(name, f"expected a scalar or a 1-D array, got shape {a.shape}")
        scalar = a.ndim == 0
        a = np.atleast_1d(a)
        tol = TIME_RTOL * self._duration
        if a.size and (a.min() < -tol or a.max() > self._duration + tol):
            raise InvalidInputError(
                name,
                f"times must lie in [0, duration] = [0, {self._duration:.6g}] s, got "
                f"[{a.min():.6g}, {a.max():.6g}]",
            )
        return np.clip(a, 0.0, self._duration), scalar

    def _psi(self, t: np.ndarray, derivatives: tuple[int, ...]) -> np.ndarray:
        """Feature matrices for validated times ``t`` (L,): shape (L, K·d, d·N)."""
        zd = 1.0 / self._duration
        P = self._basis.evaluate(t * zd, derivatives)  # (K, L, N), phase derivatives
        P = P * np.array([zd**k for k in derivatives])[:, None, None]  # time derivatives
        d, n = self._n_dims, self.n_basis
        eye = np.eye(d)
        # psi[l, k, a, b, i] = P[k, l, i] δ_ab
        psi = P.transpose(1, 0, 2)[:, :, None, None, :] * eye[None, None, :, :, None]
        return psi.reshape(t.shape[0], len(derivatives) * d, d * n)

    @staticmethod
    def _derivatives(derivatives) -> tuple[int, ...]:
        try:
            ders = tuple(int(k) for k in derivatives)
        except TypeError as exc:
            raise InvalidInputError(
                "derivatives", f"expected a sequence of orders, got {derivatives!r}"
            ) from exc
        if not ders or any(k not in (0, 1, 2) for k in ders):
            raise InvalidInputError("derivatives", f"expected orders in (0, 1, 2), got {ders!r}")
        return ders

    def psi(self, t, derivatives: Sequence[int] = (0, 1)) -> np.ndarray:
        """Feature matrix ``Ψ_t`` with ``[x; xd; …] = Ψ_t w``.

        Parameters
        ----------
        t : float or array_like, shape (L,)
            Times [s] in ``[0, duration]``.
        derivatives : sequence of int
            Time-derivative orders stacked row-block by row-block; ``(0, 1)`` (default) gives
            the state ``[x; xd]``, ``(1, 2)`` gives ``Ψ'_t`` (``[xd; xdd]``), ``(2,)`` the
            acceleration.

        Returns
        -------
        ndarray, shape (K·d, d·N), or (L, K·d, d·N) for an array of times
        """
        ders = self._derivatives(derivatives)
        tt, scalar = self._times(t)
        out = self._psi(tt, ders)
        return out[0] if scalar else out

    # ------------------------------------------------------------------ marginals

    def marginal(self, t, derivatives: Sequence[int] = (0, 1)) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance of ``Ψ_t w`` (see :meth:`psi` for ``derivatives``).

        ``marginal(t)`` is the state ``[x; xd]``; ``marginal(t, (2,))`` the acceleration;
        ``marginal(t, (0, 1, 2))`` position, velocity and acceleration jointly.

        Returns
        -------
        mean : ndarray, shape (K·d,) or (L, K·d)
        cov : ndarray, shape (K·d, K·d) or (L, K·d, K·d)
        """
        ders = self._derivatives(derivatives)
        tt, scalar = self._times(t)
        psi = self._psi(tt, ders)  # (L, Kd, dN)
        mean = psi @ self._mean_w  # (L, Kd)
        cov = psi @ self._cov_w @ psi.transpose(0, 2, 1)  # (L, Kd, Kd)
        cov = 0.5 * (cov + cov.transpose(0, 2, 1))
        return (mean[0], cov[0]) if scalar else (mean, cov)

    def mean(self, t) -> np.ndarray:
        """Mean ``μ_t = Ψ_t μ_w`` of the state ``[x; xd]`` at ``t`` [s]: (2d,) or (L, 2d)."""
        ders = (0, 1)
        tt, scalar = self._times(t)
        mean = self._psi(tt, ders) @ self._mean_w
        return mean[0] if scalar else mean

    def cov(self, t) -> np.ndarray:
        """Covariance ``Σ_t = Ψ_t Σ_w Ψ_tᵀ`` of the state at ``t`` [s]: (2d, 2d) or
        (L, 2d, 2d)."""
        return self.marginal(t)[1]

    # ------------------------------------------------------------------ sampling

    def _weight_factor(self) -> np.ndarray:
        if self._factor is None:
            self._factor = _psd_factor(self._cov_w)  # (dN, dN)
        return self._factor

    def sample(self, n: int, rng=None) -> np.ndarray:
        """``n`` weight vectors drawn from ``N(μ_w, Σ_w)``: shape (n, d·N).

        Weights, not trajectories: evaluate them with :meth:`psi`, or use
        :meth:`sample_trajectories`. ``rng`` is a ``numpy.random.Generator``, a seed or None.
        """
        n = _as_count("n", n)
        gen = _as_rng(rng)
        eps = gen.standard_normal((n, self.n_weights))  # (n, dN)
        return self._mean_w + eps @ self._weight_factor().T

    def sample_trajectories(
        self, n: int, t, rng=None, derivatives: Sequence[int] = (0, 1)
    ) -> np.ndarray:
        """``n`` trajectories at the times ``t`` [s]: shape (n, L, K·d) (``K·d = 2d`` for the
        default state ``[x; xd]``), or (n, K·d) for a scalar ``t``."""
        ders = self._derivatives(derivatives)
        tt, scalar = self._times(t)
        w = self.sample(n, rng)  # (n, dN)
        traj = np.einsum("lkj,nj->nlk", self._psi(tt, ders), w)  # (n, L, Kd)
        return traj[:, 0] if scalar else traj

    # ------------------------------------------------------------------ conditioning

    def condition(self, t, position=None, cov=None, *, state=None) -> ProMP:
        """A new ProMP conditioned on via-points (Gaussian conditioning of the weights).

        For an observation ``o = H Ψ_t w + ε``, ``ε ~ N(0, Σ*)``, with ``G = H Ψ_t``:
        ``L = Σ_w Gᵀ (Σ* + G Σ_w Gᵀ)⁻¹``, ``μ_w ← μ_w + L (o − G μ_w)``,
        ``Σ_w ← (I − L G) Σ_w (I − L G)ᵀ + L Σ* Lᵀ`` (the Joseph form of ``Σ_w − L G Σ_w``:
        equal in exact arithmetic, and PSD in floating point).

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Time(s) [s] of the via-point(s), in ``[0, duration]``. With ``m`` times all
            ``m`` observations are conditioned on at once (the same as one after another).
        position : array_like, shape (d,) or (m, d)
            Observed positions (``H = [I 0]``). Give this or ``state``.
        cov : array_like, shape (k, k) or (m, k, k), optional
            Observation noise ``Σ*`` (``k = d`` for positions, ``2d`` for states), symmetric
            PSD; one matrix applies to every via-point. ``None`` (default) is exact
            conditioning: the new mean passes through the via-point with zero variance there.
            Where the innovation covariance ``Σ* + G Σ_w Gᵀ`` is singular (e.g. conditioning
            exactly twice on the same point) a jitter of 1e-12, 1e-10, then 1e-8 times
            ``tr(Σ_w) / (dN) · mean(diag(G Gᵀ))`` (its size for an isotropic ``Σ_w``) is
            added to it.
        state : array_like, shape (2d,) or (m, 2d), keyword-only
            Observed full states ``[x; xd]`` (``H = I``) instead of positions.

        Raises
        ------
        InvalidInputError, ShapeError, NonFiniteError
            Bad times or observations (``param`` names the argument).
        NotPSDError
            ``cov`` not symmetric positive semi-definite.
        """
        d = self._n_dims
        if (position is None) == (state is None):
            raise InvalidInputError("position", "give exactly one of position and state")
        oname, obs, k = ("position", position, d) if state is None else ("state", state, 2 * d)
        tt, scalar = self._times(t)
        m = tt.shape[0]
        o = as_array(oname, obs)
        if scalar and o.ndim == 1:
            o = o[None]
        if o.shape != (m, k):
            exp = f"({k},)" if scalar else f"({m}, {k})"
            raise ShapeError(oname, f"expected shape {exp} for {m} via-point(s), got {o.shape}")
        if cov is None:
            covs = np.zeros((m, k, k))
        else:
            c = as_array("cov", cov)
            if c.ndim == 2:
                c = np.broadcast_to(c, (m, *c.shape))
            if c.shape != (m, k, k):
                raise ShapeError(
                    "cov", f"expected shape ({k}, {k}) or ({m}, {k}, {k}), got {c.shape}"
                )
            covs = np.stack(
                [as_covariance("cov" if m == 1 else f"cov[{j}]", c[j], k) for j in range(m)]
            )

        psi = self._psi(tt, (0, 1))  # (m, 2d, dN)
        G = psi[:, :k, :].reshape(m * k, self.n_weights)  # (mk, dN)
        o = o.reshape(m * k)
        noise = np.zeros((m * k, m * k))
        for j in range(m):
            noise[j * k : (j + 1) * k, j * k : (j + 1) * k] = covs[j]
        mean_w, cov_w = _condition(self._mean_w, self._cov_w, G, o, noise)
        return ProMP(mean_w, cov_w, self._duration, self._basis, d)

    # ------------------------------------------------------------------ saving

    def save(self, path: str | os.PathLike) -> None:
        """Write the ProMP to ``path`` (an ``.npz`` archive, no pickle), atomically.

        Fields: ``format`` (``"wbc.promp.ProMP"``), ``version`` (1), ``n_dims``, ``duration``
        [s], ``basis_centers`` (N,), ``basis_width``, ``mean_w`` (dN,), ``cov_w`` (dN, dN).
        The file is written to a temporary file in the same folder and moved into place with
        ``os.replace``, so a reader never sees a half-written file. ``path`` is used as given
        (no ``.npz`` is appended).
        """
        with atomic_open(path) as f:
            np.savez(
                f,
                format=np.array(FORMAT_NAME),
                version=np.array(FORMAT_VERSION, dtype=np.int64),
                n_dims=np.array(self._n_dims, dtype=np.int64),
                duration=np.array(self._duration),
                basis_centers=np.asarray(self._basis.centers),
                basis_width=np.array(self._basis.width),
                mean_w=np.asarray(self._mean_w),
                cov_w=np.asarray(self._cov_w),
            )

    @classmethod
    def load(cls, path: str | os.PathLike) -> ProMP:
        """Read a ProMP written by :meth:`save`.

        Raises
        ------
        FileFormatError
            The file is missing, unreadable, not such an archive, of another kind (``format``),
            of an unsupported ``version``, or holds inconsistent data: a field of another
            dtype (float fields are float64: no float16/float32, complex, strings or object
            arrays; ``n_dims`` an integer) or shape is refused, not converted. ``.path``
            names it.
        """
        p = Path(os.fspath(path))
        fields = load_npz(p, "ProMP")

        required = (
            "format",
            "version",
            "n_dims",
            "duration",
            "basis_centers",
            "basis_width",
            "mean_w",
            "cov_w",
        )
        fmt_field = fields.get("format")
        if fmt_field is None or fmt_field.shape != () or fmt_field.dtype.kind != "U":
            raise FileFormatError(p, f"no format field; expected {FORMAT_NAME!r}")
        fmt = str(fields["format"])
        if fmt != FORMAT_NAME:
            raise FileFormatError(p, f"holds a {fmt!r}, expected {FORMAT_NAME!r}")
        version = fields.get("version")
        if version is None or version.shape != () or version.dtype.kind not in "iu":
            raise FileFormatError(p, "no integer version field")
        if int(version) != FORMAT_VERSION:
            raise FileFormatError(
                p,
                f"format version {int(version)} is not supported "
                f"(this wbc reads version {FORMAT_VERSION})",
            )
        missing = [key for key in required if key not in fields]
        if missing:
            raise FileFormatError(p, f"missing fields {missing}")
        check_fields(p, fields, _FILE_SCHEMA)
        try:
            basis = GaussianBasis(fields["basis_centers"], float(fields["basis_width"]))
            return cls(
                fields["mean_w"],
                fields["cov_w"],
                float(fields["duration"]),
                basis,
                int(fields["n_dims"]),
            )
        except (WbcError, IndexError, OverflowError, TypeError, ValueError) as exc:
            raise FileFormatError(p, f"inconsistent data ({exc})") from exc


def _condition(
    mean_w: np.ndarray, cov_w: np.ndarray, G: np.ndarray, o: np.ndarray, noise: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Condition ``N(mean_w, cov_w)`` on ``o = G w + ε``, ``ε ~ N(0, noise)``."""
    SG = cov_w @ G.T  # (dN, k)
    S = G @ SG + noise  # (k, k) innovation covariance
    S = 0.5 * (S + S.T)
    # Scale of the jitter: the innovation covariance an isotropic Σ_w of the same trace would
    # give (S itself can be ~0, e.g. when conditioning exactly twice on one point).
    scale = float(np.trace(cov_w)) / cov_w.shape[0] * float(np.mean(np.sum(G * G, axis=1)))
    scale = scale if scale > 0.0 else 1.0
    chol = None
    for jit in _JITTERS:
        try:
            chol = np.linalg.cholesky(S + jit * scale * np.eye(S.shape[0]))
            break
        except np.linalg.LinAlgError:
            continue
    if chol is None:
        raise NotPSDError("cov", "the innovation covariance Σ* + G Σ_w Gᵀ is not positive definite")
    # L = SG S⁻¹ via the Cholesky factor: solve S Lᵀ = SGᵀ.
    tmp = np.linalg.solve(chol, SG.T)  # (k, dN)
    gain = np.linalg.solve(chol.T, tmp).T  # (dN, k)
    new_mean = mean_w + gain @ (o - G @ mean_w)
    IKG = np.eye(mean_w.shape[0]) - gain @ G
    new_cov = IKG @ cov_w @ IKG.T + gain @ noise @ gain.T
    new_cov = 0.5 * (new_cov + new_cov.T)
    # The Joseph form is PSD up to round-off: clip round-off negative eigenvalues only; a
    # clearly negative one would mean a broken update, and is an error, not clipped.
    lam, vec = np.linalg.eigh(new_cov)
    if lam[0] < -1e-8 * max(float(lam[-1]), 1e-300):
        raise NotPSDError("cov", f"conditioning produced an indefinite covariance ({lam[0]:.3g})")
    if lam[0] < 0.0:
        new_cov = (vec * np.clip(lam, 0.0, None)) @ vec.T
        new_cov = 0.5 * (new_cov + new_cov.T)
    return new_mean, new_cov
