"""The solver registry: solvers are chosen by name, with keyword options of their own."""

from __future__ import annotations

import inspect
from typing import ClassVar

from wbc.errors import InvalidInputError, UnknownNameError
from wbc.solvers._types import Problem, Solution

_REGISTRY: dict[str, type[Solver]] = {}


class Solver:
    """Base class of the solvers. Subclasses set ``name`` and implement :meth:`solve`.

    Options are the keyword arguments of the subclass's ``__init__``; they are kept in
    ``self.options`` (for configs and result files).
    """

    name: ClassVar[str] = ""
    #: Whether the solver can enforce :class:`Limits`; the others raise when given some.
    supports_limits: ClassVar[bool] = False

    def solve(self, problem: Problem) -> Solution:  # pragma: no cover - abstract
        raise NotImplementedError

    @classmethod
    def is_available(cls) -> bool:
        """Whether the solver can run on this install."""
        return True

    @property
    def options(self) -> dict:
        sig = inspect.signature(type(self).__init__)
        return {p: getattr(self, p) for p in list(sig.parameters)[1:] if hasattr(self, p)}

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        return f"{type(self).__name__}({opts})"


def register_solver(cls: type[Solver]) -> type[Solver]:
    """Class decorator: make a :class:`Solver` subclass available by its ``name``."""
    if not cls.name:
        raise InvalidInputError("cls.name", "a registered solver needs a name")
    _REGISTRY[cls.name] = cls
    return cls


def available_solvers() -> list[str]:
    """Names of the solvers usable on this install."""
    return sorted(n for n, c in _REGISTRY.items() if c.is_available())


def get_solver(name: str, **options) -> Solver:
    """The solver called ``name``, built with its keyword ``options``.

    Raises
    ------
    UnknownNameError
        ``name`` is not a registered solver (the message lists the known ones).
    InvalidInputError
        An option is not one of the solver's (the message lists its options).
    """
    if not isinstance(name, str) or name not in _REGISTRY:
        raise UnknownNameError("name", str(name), list(_REGISTRY))
    cls = _REGISTRY[name]
    params = list(inspect.signature(cls.__init__).parameters)[1:]
    unknown = sorted(set(options) - set(params))
    if unknown and "backend_options" not in params:
        raise InvalidInputError(
            unknown[0], f"not an option of solver {name!r}; its options are {params}"
        )
    if unknown:
        # Solvers with backend options take the rest as the backend's own settings.
        backend_options = dict(options.pop("backend_options", None) or {})
        backend_options.update({k: options.pop(k) for k in unknown})
        options["backend_options"] = backend_options
    return cls(**options)


def check_no_limits(solver: Solver, problem: Problem) -> None:
    """Solvers without limit support refuse problems that have limits (never ignore them)."""
    if problem.limits is not None:
        raise InvalidInputError(
            "problem.limits",
            f"solver {solver.name!r} cannot enforce limits; use solver 'qp' or 'hqp' (or "
            "'bayesian' for equality limits only), or drop the limits",
        )
