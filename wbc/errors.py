"""Exceptions raised by wbc.

Every exception derives from :class:`WbcError`. Errors about bad input also derive from
``ValueError`` (so ``except ValueError`` keeps working) and carry the name of the offending
parameter in ``.param``.
"""

from __future__ import annotations

from typing import Any


def _rebuild(cls: type, args: tuple, state: dict) -> WbcError:
    exc = cls.__new__(cls)
    Exception.__init__(exc, *args)
    exc.__dict__.update(state)
    return exc


class WbcError(Exception):
    """Base class of every error raised by wbc. Every one pickles (it crosses process
    boundaries: a sweep's worker reports it to its driver) with its attributes."""

    def __reduce__(self):
        return (_rebuild, (type(self), self.args, dict(self.__dict__)))


class InvalidInputError(WbcError, ValueError):
    """An argument does not have the expected form. ``param`` names it."""

    def __init__(self, param: str, message: str):
        self.param = param
        super().__init__(f"{param}: {message}")


class ShapeError(InvalidInputError):
    """An array has the wrong shape or number of dimensions."""


class NonFiniteError(InvalidInputError):
    """An array contains NaN or inf."""


class NotPSDError(InvalidInputError):
    """A covariance is not symmetric positive semi-definite (or not positive definite where
    an inverse is needed)."""


class UnknownNameError(InvalidInputError):
    """A name (solver, backend, robot, dataset shape, ...) is not one of the known ones."""

    def __init__(self, param: str, name: str, known: list[str] | tuple[str, ...], hint: str = ""):
        self.name = name
        self.known = sorted(known)
        msg = f"unknown name {name!r}; expected one of {self.known}"
        if hint:
            msg += f". {hint}"
        super().__init__(param, msg)


class FileFormatError(WbcError, ValueError):
    """A saved file is missing, corrupt, of another kind, or of an unsupported version."""

    def __init__(self, path: Any, message: str):
        self.path = path
        super().__init__(f"{path}: {message}")


class SolverError(WbcError, RuntimeError):
    """A solver could not produce a valid solution. Carries the problem and the status."""

    def __init__(self, message: str, problem: Any = None, status: str = "", backend: str = ""):
        self.problem = problem
        self.status = status
        self.backend = backend
        super().__init__(message)


class InfeasibleError(SolverError):
    """The constraints of a problem cannot all be satisfied."""


class SolverTimeoutError(SolverError):
    """A solve ran past its time limit. ``elapsed`` [s] and ``time_limit`` [s] say by how much."""

    def __init__(
        self,
        message: str,
        problem: Any = None,
        status: str = "timeout",
        backend: str = "",
        elapsed: float = float("nan"),
        time_limit: float = float("nan"),
    ):
        self.elapsed = elapsed
        self.time_limit = time_limit
        super().__init__(message, problem=problem, status=status, backend=backend)


class SimulationError(WbcError, RuntimeError):
    """The simulated state or a command became non-finite or otherwise invalid."""


class MediaError(WbcError, RuntimeError):
    """Encoding or writing an image or a video failed (the encoder's message attached)."""
