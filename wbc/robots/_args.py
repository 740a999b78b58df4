"""Argument checks of the robots' public entry points: integers and numbers that are not
booleans or strings (``True`` is not 1 link, ``"0.01"`` is not a step)."""

from __future__ import annotations

import numbers

from wbc._validation import as_positive
from wbc.errors import InvalidInputError


def as_int(name: str, value, minimum: int | None = None) -> int:
    """``value`` as an int: an integer (Python or numpy), not a bool, at least ``minimum``.

    Raises
    ------
    InvalidInputError
        A bool, a float (even 3.0), a string or anything else; or an int below ``minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidInputError(name, f"expected an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise InvalidInputError(name, f"expected an integer >= {minimum}, got {v}")
    return v


def as_step(name: str, value) -> float:
    """A finite positive time step [s] given as a real number (not a bool or a string)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(name, f"expected a number [s], got {value!r}")
    return as_positive(name, value)
