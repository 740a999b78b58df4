"""Input checks shared by the library. Each raises a typed error naming the parameter."""

from __future__ import annotations

import numpy as np

from wbc.errors import InvalidInputError, NonFiniteError, NotPSDError, ShapeError

#: Relative tolerance for symmetry and for negative eigenvalues of a covariance.
PSD_RTOL = 1e-8


#: dtype kinds accepted as numbers: floats of any width (float16/float32 are widened to float64
#: exactly), signed and unsigned integers (exact up to 2**53). Refused: booleans (a mask is not
#: a number), complex (the imaginary part would be lost), strings, bytes, objects, datetimes.
_NUMERIC_KINDS = frozenset("fiu")

_KIND_NAMES = {
    "b": "booleans",
    "c": "complex numbers",
    "U": "strings",
    "S": "bytes",
    "O": "Python objects",
    "M": "datetimes",
    "m": "timedeltas",
    "V": "structured records",
}


def _refuse_kind(name: str, a: np.ndarray, x) -> None:
    kind = _KIND_NAMES.get(a.dtype.kind, f"dtype {a.dtype}")
    raise InvalidInputError(
        name, f"expected real numbers, got {kind} ({type(x).__name__} of dtype {a.dtype})"
    )


def as_array(name: str, x, ndim: int | None = None) -> np.ndarray:
    """``x`` as a finite float64 array (a copy only where needed).

    Real numbers only: integer and float arrays of any width are converted exactly; booleans,
    complex numbers (never silently cast to their real part), strings and objects are refused
    with :class:`~wbc.errors.InvalidInputError`.
    """
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        a = x
    else:
        try:
            raw = np.asarray(x)
        except (TypeError, ValueError) as exc:  # ragged nesting and the like
            raise InvalidInputError(
                name, f"expected a numeric array, got {type(x).__name__}"
            ) from exc
        if raw.dtype.kind not in _NUMERIC_KINDS:
            _refuse_kind(name, raw, x)
        a = raw.astype(np.float64, copy=False)
    if ndim is not None and a.ndim != ndim:
        raise ShapeError(name, f"expected a {ndim}-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(name, "contains NaN or inf")
    return a


def as_real_array(name: str, x) -> np.ndarray:
    """``x`` as a float64 array of real numbers that may hold ±inf and NaN (the caller decides
    what they mean); the same dtype rules as :func:`as_array`."""
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        return x
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(name, f"expected numbers, got {type(x).__name__}") from exc
    if raw.dtype.kind not in _NUMERIC_KINDS:
        _refuse_kind(name, raw, x)
    return raw.astype(np.float64, copy=False)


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


def as_number(name: str, x) -> float:
    """A real scalar as a float: a Python or numpy int or float. Booleans (``True`` is not
    1.0 here), strings (``"0.1"``), complex numbers and arrays other than 0-d real ones are
    refused."""
    if isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in _NUMERIC_KINDS:
        return float(x)
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise InvalidInputError(name, f"expected a real number, got {type(x).__name__} {x!r}")
    return float(x)


def as_positive(name: str, x, *, allow_zero: bool = False) -> float:
    """A finite positive (or non-negative) real scalar (see :func:`as_number` for the types)."""
    v = as_number(name, x)
    if not np.isfinite(v):
        raise NonFiniteError(name, f"expected a finite number, got {v}")
    if v < 0.0 or (v == 0.0 and not allow_zero):
        raise InvalidInputError(
            name, f"expected a {'non-negative' if allow_zero else 'positive'} number, got {v}"
        )
    return v


def as_fraction(name: str, x) -> float:
    """A real scalar strictly between 0 and 1 (a relative threshold such as ``rcond``)."""
    v = as_number(name, x)
    if not 0.0 < v < 1.0:
        raise InvalidInputError(name, f"expected a number in (0, 1), got {v}")
    return v


def as_task_list(name: str, tasks, is_task, expected: str) -> list:
    """``tasks`` (one task or a sequence of them) as a list, each accepted by ``is_task``
    and with a name of its own.

    Raises
    ------
    InvalidInputError
        Not a sequence (``param`` is ``name``), an element ``is_task`` refuses (``expected``
        says what it should be) or a duplicate name (``param`` is ``name[i]``).
    """
    if is_task(tasks):
        tasks = [tasks]
    try:
        tasks = list(tasks)
    except TypeError as exc:
        raise InvalidInputError(name, f"expected a sequence of tasks, got {tasks!r}") from exc
    names: set[str] = set()
    for i, task in enumerate(tasks):
        if not is_task(task):
            got = type(task).__name__
            raise InvalidInputError(f"{name}[{i}]", f"expected {expected}, got {got}")
        if task.name in names:
            raise InvalidInputError(f"{name}[{i}]", f"duplicate task name {task.name!r}")
        names.add(task.name)
    return tasks
