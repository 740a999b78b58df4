"""Normalised Gaussian basis functions of the phase, with analytic derivatives.

The phase of a primitive of duration ``T`` [s] is ``z = t / T`` (so ``zd = 1 / T`` [1/s]).
Basis function ``i`` is

    b_i(z) = exp(-(z - c_i)² / (2 h)),        φ_i(z) = b_i(z) / Σ_j b_j(z),

with centres ``c_i`` and one width ``h`` (a variance, in phase²). :meth:`GaussianBasis.uniform`
puts ``N`` centres evenly on ``[-2/(N-1), 1 + 2/(N-1)]`` (two of them lie outside ``[0, 1]``
on each side for ``N >= 6``) and takes ``h = (width_factor · spacing)²``. Centres outside
``[0, 1]`` keep the normalised basis from going flat at the ends of the phase, where the
controller needs ``φ'`` and ``φ''``.

Derivatives with respect to the phase are analytic (with ``s = Σ_j b_j``):

    b'  = -(z - c) / h · b,                b'' = ((z - c)² / h² - 1 / h) · b,
    φ'  = b' / s - b s' / s²,
    φ'' = b'' / s - 2 b' s' / s² - b s'' / s² + 2 b s'² / s³.

Time derivatives follow from the chain rule: ``dφ/dt = zd · φ'``, ``d²φ/dt² = zd² · φ''``.
The exponentials are shifted by their maximum before normalisation, so the basis is finite
for any phase (also far outside ``[0, 1]``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc._validation import as_array, as_positive, as_vector
from wbc.errors import InvalidInputError

__all__ = ["GaussianBasis"]


class GaussianBasis:
    """Normalised Gaussian basis over the phase ``z`` (see the module docstring).

    Parameters
    ----------
    centers : array_like, shape (N,)
        Centres ``c_i`` in phase units; at least 2, strictly increasing.
    width : float
        Width ``h`` (variance of each Gaussian) [phase²].
    """

    __slots__ = ("_centers", "_width")

    def __init__(self, centers, width: float):
        c = as_vector("centers", centers).copy()
        if c.shape[0] < 2:
            raise InvalidInputError("centers", f"expected at least 2 centres, got {c.shape[0]}")
        if np.any(np.diff(c) <= 0.0):
            raise InvalidInputError("centers", "centres must be strictly increasing")
        c.setflags(write=False)
        self._centers = c
        self._width = as_positive("width", width)

    @classmethod
    def uniform(
        cls, n_basis: int = 20, *, width_factor: float = 1.0, margin: float | None = None
    ) -> GaussianBasis:
        """``n_basis`` evenly spaced centres on ``[-margin, 1 + margin]``.

        Parameters
        ----------
        n_basis : int
            Number of basis functions ``N`` (>= 2).
        width_factor : float
            Standard deviation of each Gaussian in units of the centre spacing
            (``h = (width_factor · spacing)²``). 1.0 by default.
        margin : float, optional
            How far the centres reach past ``[0, 1]`` [phase]. Default ``2 / (N - 1)``.
        """
        if isinstance(n_basis, bool) or not isinstance(n_basis, int | np.integer):
            raise InvalidInputError("n_basis", f"expected an integer, got {n_basis!r}")
        if n_basis < 2:
            raise InvalidInputError("n_basis", f"expected at least 2, got {n_basis}")
        n = int(n_basis)
        m = 2.0 / (n - 1) if margin is None else as_positive("margin", margin, allow_zero=True)
        wf = as_positive("width_factor", width_factor)
        centers = np.linspace(-m, 1.0 + m, n)
        spacing = centers[1] - centers[0]
        return cls(centers, (wf * spacing) ** 2)

    @property
    def n_basis(self) -> int:
        """Number of basis functions ``N``."""
        return self._centers.shape[0]

    @property
    def centers(self) -> np.ndarray:
        """Centres ``c_i`` [phase], read-only, shape (N,)."""
        return self._centers

    @property
    def width(self) -> float:
        """Width ``h`` (variance of each Gaussian) [phase²]."""
        return self._width

    def __call__(self, z, derivative: int = 0) -> np.ndarray:
        """``dᵏφ/dzᵏ`` at the phases ``z``: shape ``z.shape + (N,)``; ``k`` = 0, 1 or 2."""
        if derivative not in (0, 1, 2):
            raise InvalidInputError("derivative", f"expected 0, 1 or 2, got {derivative!r}")
        return self.evaluate(z, (derivative,))[0]

    def evaluate(self, z, derivatives: Sequence[int] = (0, 1, 2)) -> np.ndarray:
        """Several derivatives at once: shape ``(len(derivatives),) + z.shape + (N,)``.

        Parameters
        ----------
        z : array_like
            Phases (any shape).
        derivatives : sequence of int
            Orders with respect to the phase, each 0, 1 or 2.
        """
        ders = tuple(derivatives)
        if not ders or any(k not in (0, 1, 2) for k in ders):
            raise InvalidInputError("derivatives", f"expected orders in (0, 1, 2), got {ders!r}")
        z = as_array("z", z)
        zz = z[..., None]  # (..., 1)
        diff = zz - self._centers  # (..., N)
        h = self._width
        e = -(diff**2) / (2.0 * h)
        b = np.exp(e - e.max(axis=-1, keepdims=True))  # (..., N), max entry 1
        s = b.sum(axis=-1, keepdims=True)  # (..., 1), >= 1
        phi = b / s
        out = []
        need1 = any(k >= 1 for k in ders)
        need2 = 2 in ders
        if need1:
            db = -diff / h * b
            ds = db.sum(axis=-1, keepdims=True)
            dphi = db / s - phi * ds / s
        if need2:
            ddb = (diff**2 / h**2 - 1.0 / h) * b
            dds = ddb.sum(axis=-1, keepdims=True)
            ddphi = ddb / s - 2.0 * db * ds / s**2 - phi * dds / s + 2.0 * phi * ds**2 / s**2
        for k in ders:
            out.append(phi if k == 0 else dphi if k == 1 else ddphi)
        return np.stack(out)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GaussianBasis):
            return NotImplemented
        return self._width == other._width and np.array_equal(self._centers, other._centers)

    def __hash__(self) -> int:
        return hash((self._width, self._centers.tobytes()))

    def __repr__(self) -> str:
        return (
            f"GaussianBasis(n_basis={self.n_basis}, centers=[{self._centers[0]:.4g} .. "
            f"{self._centers[-1]:.4g}], width={self._width:.4g})"
        )
