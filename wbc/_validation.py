"""Input checks shared by the library. Each raises a typed error naming the parameter."""

from __future__ import annotations

import numpy as np

from wbc.errors import InvalidInputError, NonFiniteError, NotPSDError, ShapeError

#: Relative tolerance for symmetry and for negative eigenvalues of a covariance.
PSD_RTOL = 1e-8


def as_array(name: str, x, ndim: int | None = None) -> np.ndarray:
    """``x`` as a finite float64 array (a copy only where needed)."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(name, f"expected a numeric array, got {type(x).__name__}") from exc
    if ndim is not None and a.ndim != ndim:
        raise ShapeError(name, f"expected a {ndim}-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(name, "contains NaN or inf")
    return a


def as_vector(name: str, x, size: int | None = None) -> np.ndarray:
    """A finite 1-D array, of length ``size`` if given."""
    a = as_array(name, x, ndim=1)
    if size is not None and a.shape[0] != size:
        raise ShapeError(name, f"expected shape ({size},), got {a.shape}")
    return a


def as_matrix(name: str, x, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """A finite 2-D array with the given number of rows and columns (None = any)."""
    a = as_array(name, x, ndim=2)
    exp = (rows if rows is not None else "*", cols if cols is not None else "*")
    if (rows is not None and a.shape[0] != rows) or (cols is not None and a.shape[1] != cols):
        raise ShapeError(name, f"expected shape ({exp[0]}, {exp[1]}), got {a.shape}")
    return a


def as_covariance(name: str, x, size: int | None = None, *, definite: bool = False) -> np.ndarray:
    """A finite, symmetric positive semi-definite (``definite``: positive definite) matrix.

    Symmetry and the sign of the eigenvalues are checked relative to the largest absolute
    entry, with tolerance :data:`PSD_RTOL`. The returned matrix is exactly symmetric.
    """
    a = as_matrix(name, x, size, size)
    if a.shape[0] != a.shape[1]:
        raise ShapeError(name, f"expected a square matrix, got shape {a.shape}")
    scale = max(float(np.max(np.abs(a))) if a.size else 0.0, 1e-300)
    if np.max(np.abs(a - a.T), initial=0.0) > PSD_RTOL * scale:
        raise NotPSDError(name, "covariance is not symmetric")
    a = 0.5 * (a + a.T)
    if a.size:
        lo = float(np.linalg.eigvalsh(a)[0])
        if definite and lo <= 0.0:
            raise NotPSDError(
                name, f"covariance is not positive definite (min eigenvalue {lo:.3g})"
            )
        if lo < -PSD_RTOL * scale:
            raise NotPSDError(
                name, f"covariance is not positive semi-definite (min eigenvalue {lo:.3g})"
            )
    return a


def as_positive(name: str, x, *, allow_zero: bool = False) -> float:
    """A finite positive (or non-negative) scalar."""
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(name, f"expected a number, got {type(x).__name__}") from exc
    if not np.isfinite(v):
        raise NonFiniteError(name, f"expected a finite number, got {v}")
    if v < 0.0 or (v == 0.0 and not allow_zero):
        raise InvalidInputError(
            name, f"expected a {'non-negative' if allow_zero else 'positive'} number, got {v}"
        )
    return v
