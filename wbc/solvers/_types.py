"""The data types of the solver contract: Gaussian, TaskTerm, Limits, Problem, Solution.

Everything is validated when it is built, by the one constructor of each type; solvers
trust what they are given. The checks are cheap enough for a control loop (a Problem built
and solved every tick): for float64 arrays they are one compiled pass over the data
(``_kernels.check_gaussian``, ``all_finite``, ``put_task``: finiteness, symmetry, a
Cholesky factorisation for a covariance that is not diagonal), and the eigenvalues that name
a failure are computed only when that pass refuses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from wbc._validation import (
    PSD_RTOL,
    as_covariance,
    as_matrix,
    as_positive,
    as_real_array,
    as_vector,
)
from wbc.errors import InfeasibleError, InvalidInputError, NonFiniteError, ShapeError
from wbc.solvers import _kernels

_F8 = np.dtype(np.float64)
_ND = np.ndarray


class Gaussian:
    """A multivariate normal distribution ``N(mean, cov)``.

    Parameters
    ----------
    mean : array_like, shape (k,)
        Mean; finite.
    cov : array_like, shape (k, k)
        Covariance; finite, symmetric positive semi-definite (checked on construction, to
        :data:`wbc._validation.PSD_RTOL` of its largest entry).
    name : str, keyword-only
        Names the Gaussian in errors (``"<name>.mean"``, ``"<name>.cov"``).

    Float64 arrays are kept as given (not copied) when ``cov`` is exactly symmetric; a
    covariance symmetric only to the tolerance is replaced by its symmetric part. Do not
    change the arrays in place afterwards.

    Raises
    ------
    ShapeError, NonFiniteError, NotPSDError, InvalidInputError
        Wrong shapes, a NaN or inf, a covariance that is not symmetric PSD, non-numbers.
    """

    __slots__ = ("cov", "mean")

    mean: np.ndarray  # (k,)
    cov: np.ndarray  # (k, k)

    def __init__(self, mean, cov, *, name: str = "gaussian"):
        if (
            type(mean) is _ND
            and type(cov) is _ND
            and mean.ndim == 1
            and cov.ndim == 2
            and (mean.dtype is _F8 or mean.dtype == _F8)
            and (cov.dtype is _F8 or cov.dtype == _F8)
        ):  # the kernel checks the shapes
            code = _kernels.check_gaussian(mean, cov, PSD_RTOL)
            if code == _kernels.GAUSSIAN_OK:
                self.mean = mean
                self.cov = cov
                return
            if code == _kernels.GAUSSIAN_SYMMETRISE:
                self.mean = mean
                self.cov = 0.5 * (cov + cov.T)
                return
        # other types and layouts, and whatever the quick check refused: the full check
        # (converts, or raises the typed error naming the parameter)
        self.mean = as_vector(f"{name}.mean", mean)
        self.cov = as_covariance(f"{name}.cov", cov, self.mean.shape[0])

    @property
    def dim(self) -> int:
        """Dimension k."""
        return self.mean.shape[0]

    def with_mean(self, mean, *, name: str = "gaussian") -> Gaussian:
        """``N(mean, cov)``: this Gaussian's covariance (the same array, checked when this
        Gaussian was built) with another mean (k,), of which only the finiteness and shape
        are checked (a task law's target of one tick, under a fixed covariance). A mean that
        is not a float64 (k,) array with a finite sum, or a changed Gaussian, takes
        :class:`Gaussian`'s full check.

        Raises
        ------
        ShapeError, NonFiniteError, NotPSDError, InvalidInputError
            As :class:`Gaussian` (``"<name>.mean"``, ``"<name>.cov"``).
        """
        cov = self.cov
        if (
            type(mean) is _ND
            and type(cov) is _ND
            and (mean.dtype is _F8 or mean.dtype == _F8)
            and cov.ndim == 2
            and mean.shape == (cov.shape[0],)
            and cov.shape[1] == cov.shape[0]
            and (cov.dtype is _F8 or cov.dtype == _F8)
            and math.isfinite(sum(mean.tolist()))  # a NaN or ±inf makes the sum non-finite
        ):
            g = _new(Gaussian)
            g.mean = mean
            g.cov = cov
            return g
        return Gaussian(mean, cov, name=name)

    def join_diagonal(self, mean2, var2, *, name: str = "gaussian") -> Gaussian:
        """``N((mean, mean2), [cov, 0; 0, diag(var2)])`` (k + p,): this Gaussian joined by p
        independent variables of means ``mean2`` (p,) and variances ``var2`` (p,) (e.g. the
        prior over ``x = (q̈, f)`` from the prior over q̈ and the force prior).

        The result needs no PSD check of its own: this Gaussian's covariance was checked
        (symmetric, PSD to ``PSD_RTOL`` of its largest entry) when it was built and the new
        block is a diagonal of variances ≥ 0, so the block-diagonal matrix is symmetric and
        PSD to the same tolerance (its largest entry is no smaller). What is checked here,
        in one compiled pass that also writes the arrays: the types and shapes of this
        Gaussian's arrays (a changed Gaussian), and that ``mean2`` and ``var2`` are finite
        float64 vectors of one length with ``var2 ≥ 0``; other inputs take
        :class:`Gaussian`'s own check of the joined arrays.

        Raises
        ------
        ShapeError, NonFiniteError, NotPSDError, InvalidInputError
            As :class:`Gaussian` (``"<name>.mean"``, ``"<name>.cov"``).
        """
        mean, cov = self.mean, self.cov
        if (
            type(mean) is _ND
            and type(cov) is _ND
            and type(mean2) is _ND
            and type(var2) is _ND
            and mean.ndim == 1
            and cov.ndim == 2
            and mean2.ndim == 1
            and var2.ndim == 1
            and (mean.dtype is _F8 or mean.dtype == _F8)
            and (cov.dtype is _F8 or cov.dtype == _F8)
            and (mean2.dtype is _F8 or mean2.dtype == _F8)
            and (var2.dtype is _F8 or var2.dtype == _F8)
        ):
            n = mean.shape[0] + mean2.shape[0]
            out_mean = np.empty(n)
            out_cov = np.empty((n, n))
            if _kernels.block_gaussian(mean, cov, mean2, var2, out_mean, out_cov) == 0:
                g = _new(Gaussian)
                g.mean = out_mean
                g.cov = out_cov
                return g
        # other types, shapes or values: the arrays joined and checked as any Gaussian's
        m2 = as_real_array(f"{name}.mean", mean2)
        v2 = as_real_array(f"{name}.cov", var2)
        if m2.ndim != 1:
            raise ShapeError(f"{name}.mean", f"expected a vector (p,), got shape {m2.shape}")
        if v2.shape != m2.shape:
            raise ShapeError(
                f"{name}.cov", f"expected {m2.shape[0]} variances, got shape {v2.shape}"
            )
        mean = as_vector(f"{name}.mean", mean)
        k, p = mean.shape[0], m2.shape[0]
        cov = as_matrix(f"{name}.cov", cov, k, k)
        out_cov = np.zeros((k + p, k + p))
        out_cov[:k, :k] = cov
        out_cov[k:, k:] = np.diag(v2)
        if np.any(v2 < 0):
            raise InvalidInputError(f"{name}.cov", "expected variances >= 0")
        return Gaussian(np.concatenate((mean, m2)), out_cov, name=name)

    def __repr__(self) -> str:
        return f"Gaussian(dim={self.dim})"


class TaskTerm:
    """What one task contributes at one instant.

    The task acceleration is modelled as ``xdd = J @ qdd + bias`` and the task's controller
    asks for ``xdd ~ target``.

    Parameters
    ----------
    name : str
        Unique within a Problem.
    J : array_like, shape (m, n)
        Task Jacobian; finite.
    bias : array_like, shape (m,)
        Drift ``Jdot @ qd`` [task units / s²]; finite.
    target : Gaussian
        Distribution over the task acceleration, dimension m.

    A float64 ``J`` and ``bias`` are kept as given (``J`` made C-contiguous), not copied:
    :class:`Problem` copies them into its stacked arrays.

    Raises
    ------
    InvalidInputError, ShapeError, NonFiniteError
        ``"<name>.J"``, ``"<name>.bias"``, ``"<name>.target"``, or ``"name"``.
    """

    __slots__ = ("J", "bias", "name", "target")

    def __init__(self, name: str, J, bias, target: Gaussian):
        if not isinstance(name, str) or not name:
            raise InvalidInputError("name", f"expected a non-empty string, got {name!r}")
        if not isinstance(target, Gaussian):
            raise InvalidInputError(
                f"{name}.target", f"expected a Gaussian, got {type(target).__name__}"
            )
        m = target.mean.shape[0]
        if not (
            type(J) is _ND
            and type(bias) is _ND
            and (J.dtype is _F8 or J.dtype == _F8)
            and (bias.dtype is _F8 or bias.dtype == _F8)
            and J.ndim == 2
            and J.shape[0] == m
            and bias.shape == (m,)
            and _kernels.all_finite(J, bias)
        ):  # other types, shapes, non-finite entries: converted, or the typed error
            J = as_matrix(f"{name}.J", J, rows=m)
            bias = as_vector(f"{name}.bias", bias, m)
        self.name = name
        self.J = np.ascontiguousarray(J)  # the same array when it is C-contiguous
        self.bias = bias
        self.target = target

    @property
    def dim(self) -> int:
        """Task dimension m."""
        return self.J.shape[0]

    def __repr__(self) -> str:
        return f"TaskTerm({self.name!r}, m={self.J.shape[0]}, n={self.J.shape[1]})"


@dataclass(frozen=True)
class Limits:
    """Linear limits on the decision vector ``qdd`` (n,) (``x = (q̈, f)`` for a floating base).

    ``qdd_min <= qdd <= qdd_max`` (either may be None; entries may be ±inf),
    ``G @ qdd <= h`` and ``A @ qdd == b`` (hard equalities). Build joint-position, velocity
    and torque limits with :func:`joint_limits` and :func:`torque_limits`, combine with ``&``.
    """

    qdd_min: np.ndarray | None = None  # (n,)
    qdd_max: np.ndarray | None = None  # (n,)
    G: np.ndarray | None = None  # (p, n)
    h: np.ndarray | None = None  # (p,)
    A: np.ndarray | None = None  # (r, n)
    b: np.ndarray | None = None  # (r,)

    def __post_init__(self):
        def vec(name, v):
            if v is None:
                return None
            a = as_real_array(f"limits.{name}", v)
            if a.ndim != 1:
                raise ShapeError(f"limits.{name}", f"expected a 1-D array, got shape {a.shape}")
            if np.any(np.isnan(a)):
                raise NonFiniteError(f"limits.{name}", "contains NaN (use ±inf for no bound)")
            return a

        lo, hi = vec("qdd_min", self.qdd_min), vec("qdd_max", self.qdd_max)
        if lo is not None and np.any(lo == np.inf):
            raise InvalidInputError("limits.qdd_min", "contains +inf")
        if hi is not None and np.any(hi == -np.inf):
            raise InvalidInputError("limits.qdd_max", "contains -inf")
        if lo is not None and hi is not None:
            if lo.shape != hi.shape:
                raise ShapeError("limits.qdd_max", f"shape {hi.shape} != qdd_min {lo.shape}")
            bad = np.flatnonzero(lo > hi)
            if bad.size:
                raise InvalidInputError(
                    "limits.qdd_min", f"qdd_min > qdd_max at indices {bad.tolist()}"
                )
        object.__setattr__(self, "qdd_min", lo)
        object.__setattr__(self, "qdd_max", hi)
        for mat, rhs in (("G", "h"), ("A", "b")):
            M, v = getattr(self, mat), getattr(self, rhs)
            if (M is None) != (v is None):
                raise InvalidInputError(f"limits.{mat}", f"{mat} and {rhs} must be given together")
            if M is None:
                continue
            if (
                type(M) is _ND
                and type(v) is _ND
                and (M.dtype is _F8 or M.dtype == _F8)
                and (v.dtype is _F8 or v.dtype == _F8)
                and M.ndim == 2
                and v.shape == (M.shape[0],)
                and M.flags.c_contiguous
                and v.flags.c_contiguous
                and _kernels.rows_finite(M, v)
            ):  # float64 rows, finite: kept as given (one compiled pass; as below, no copy)
                continue
            M = as_matrix(f"limits.{mat}", M)
            v = as_vector(f"limits.{rhs}", v, M.shape[0])
            object.__setattr__(self, mat, M)
            object.__setattr__(self, rhs, v)
        sizes = {a.shape[-1] for a in (lo, hi, self.G, self.A) if a is not None}
        if len(sizes) > 1:
            raise ShapeError("limits", f"inconsistent numbers of joints {sorted(sizes)}")

    @property
    def n(self) -> int | None:
        """Number of joints the limits are for (None when empty)."""
        for a in (self.qdd_min, self.qdd_max, self.G, self.A):
            if a is not None:
                return a.shape[-1]
        return None

    @property
    def is_empty(self) -> bool:
        return self.n is None

    def __and__(self, other: Limits) -> Limits:
        """Both sets of limits at once (bounds intersected, rows stacked)."""
        if not isinstance(other, Limits):
            return NotImplemented

        def pick(a, b, fn):
            if a is None:
                return b
            if b is None:
                return a
            return fn(a, b)

        def stack(a, b):
            return np.concatenate([a, b], axis=0)

        return Limits(
            qdd_min=pick(self.qdd_min, other.qdd_min, np.maximum),
            qdd_max=pick(self.qdd_max, other.qdd_max, np.minimum),
            G=pick(self.G, other.G, stack),
            h=pick(self.h, other.h, stack),
            A=pick(self.A, other.A, stack),
            b=pick(self.b, other.b, stack),
        )

    def violation(self, qdd: np.ndarray) -> float:
        """Largest violation of any limit by ``qdd`` (0 when all hold)."""
        v = 0.0
        if self.qdd_min is not None:
            v = max(v, float(np.max(self.qdd_min - qdd, initial=0.0)))
        if self.qdd_max is not None:
            v = max(v, float(np.max(qdd - self.qdd_max, initial=0.0)))
        if self.G is not None:
            v = max(v, float(np.max(self.G @ qdd - self.h, initial=0.0)))
        if self.A is not None:
            v = max(v, float(np.max(np.abs(self.A @ qdd - self.b), initial=0.0)))
        return v


def _bounds(name: str, v, n: int, *, nonnegative: bool = False) -> np.ndarray:
    """``v`` as (n,) bounds (a scalar is broadcast); NaN is an error, ±inf means none."""
    a = as_real_array(name, v)
    if a.ndim > 1 or (a.ndim == 1 and a.shape[0] != n):
        raise ShapeError(name, f"expected a scalar or shape ({n},), got {a.shape}")
    a = np.broadcast_to(a, (n,))
    if np.any(np.isnan(a)):
        raise NonFiniteError(name, "contains NaN (use ±inf for no limit)")
    if nonnegative and np.any(a < 0):
        raise InvalidInputError(name, f"expected non-negative bounds, got {a.tolist()}")
    return a


def joint_limits(
    q,
    qd,
    dt: float,
    *,
    q_min=None,
    q_max=None,
    qd_max=None,
    qdd_max=None,
) -> Limits:
    """Acceleration bounds that keep position and velocity within limits over one step.

    With ``qd' = qd + qdd dt`` and ``q' = q + qd dt + ½ qdd dt²`` (math.md §5):
    ``|qd'| <= qd_max``, ``q_min <= q' <= q_max`` and ``|qdd| <= qdd_max``.

    Parameters
    ----------
    q, qd : (n,) joint positions [rad] and velocities [rad/s].
    dt : control step [s], finite and positive.
    q_min, q_max, qd_max, qdd_max : (n,) or scalars, or None; ±inf entries mean no limit;
        ``qd_max``, ``qdd_max`` non-negative, ``q_min <= q_max``.

    Raises
    ------
    InfeasibleError
        The state is such that no acceleration keeps every limit over the next step (e.g. a
        joint beyond its position limit, or too fast to stop before it); names the joints.
    """
    q = as_vector("q", q)
    n = q.shape[0]
    qd = as_vector("qd", qd, n)
    dt = as_positive("dt", dt)
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if qdd_max is not None:
        a = _bounds("qdd_max", qdd_max, n, nonnegative=True)
        lo, hi = np.maximum(lo, -a), np.minimum(hi, a)
    if qd_max is not None:
        a = _bounds("qd_max", qd_max, n, nonnegative=True)
        lo, hi = np.maximum(lo, (-a - qd) / dt), np.minimum(hi, (a - qd) / dt)
    qlo = None if q_min is None else _bounds("q_min", q_min, n)
    qhi = None if q_max is None else _bounds("q_max", q_max, n)
    if qlo is not None and qhi is not None and np.any(qlo > qhi):
        raise InvalidInputError("q_min", f"q_min > q_max at {np.flatnonzero(qlo > qhi).tolist()}")
    with np.errstate(invalid="ignore"):
        if qlo is not None:
            lo = np.maximum(lo, 2.0 * (qlo - q - qd * dt) / dt**2)
        if qhi is not None:
            hi = np.minimum(hi, 2.0 * (qhi - q - qd * dt) / dt**2)
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        raise InfeasibleError(
            f"joint_limits: no acceleration keeps joints {bad.tolist()} within their limits "
            f"over the next {dt:g} s (q = {q[bad].tolist()}, qd = {qd[bad].tolist()})",
            status="infeasible",
        )
    return Limits(qdd_min=lo, qdd_max=hi)


def torque_limits(M, h, tau_min, tau_max) -> Limits:
    """``tau_min <= M qdd + h <= tau_max`` as ``G qdd <= h`` rows (math.md §5).

    Parameters
    ----------
    M : (n, n) mass matrix [kg m²]; h : (n,) nonlinear effects [N m];
    tau_min, tau_max : (n,) or scalars, torque bounds [N m]. An infinite entry (``-inf`` in
        ``tau_min``, ``+inf`` in ``tau_max``) means that joint has no bound on that side; at
        least one entry must be finite (limits that bound nothing are an error, not an
        empty set: pass no torque limits instead). ``+inf`` in ``tau_min`` or ``-inf`` in
        ``tau_max`` (a bound no torque meets) and NaN are errors; ``tau_min <= tau_max``.

    Raises
    ------
    InvalidInputError
        A bound is NaN (:class:`~wbc.errors.NonFiniteError`), of the wrong sign of infinity,
        ``tau_min > tau_max``, or no bound at all is finite.
    """
    M = as_matrix("M", M)
    n = M.shape[0]
    if M.shape != (n, n):
        raise ShapeError("M", f"expected a square matrix, got {M.shape}")
    h = as_vector("h", h, n)
    lo = _bounds("tau_min", tau_min, n)
    hi = _bounds("tau_max", tau_max, n)
    if np.any(lo == np.inf):
        raise InvalidInputError(
            "tau_min", f"+inf at {np.flatnonzero(lo == np.inf).tolist()} (no torque meets it)"
        )
    if np.any(hi == -np.inf):
        raise InvalidInputError(
            "tau_max", f"-inf at {np.flatnonzero(hi == -np.inf).tolist()} (no torque meets it)"
        )
    if np.any(lo > hi):
        raise InvalidInputError(
            "tau_min", f"tau_min > tau_max at {np.flatnonzero(lo > hi).tolist()}"
        )
    up, dn = np.isfinite(hi), np.isfinite(lo)
    if not (up.any() or dn.any()):
        raise InvalidInputError(
            "tau_max",
            "every torque bound is infinite, so these limits bound nothing; pass no torque "
            "limits instead",
        )
    G = np.concatenate([M[up], -M[dn]], axis=0)
    rhs = np.concatenate([hi[up] - h[up], h[dn] - lo[dn]])
    return Limits(G=G, h=rhs)


def _describe(*arrays) -> str:
    return ", ".join(
        f"{getattr(a, 'dtype', type(a).__name__)} {np.shape(a) if hasattr(a, 'shape') else ''}"
        for a in arrays
    )


def _refuse_term(code: int, i: int, t: TaskTerm, n: int, pad: bool = False) -> None:
    """The typed error for a term :func:`_kernels.put_task` (``pad``: ``put_task_padded``)
    refused (``code``)."""
    J, m = t.J, t.target.mean.shape[0]
    if code == _kernels.TERM_OVERFLOW:
        raise NonFiniteError(f"tasks[{i}]", f"the target mean − bias of task {t.name!r} overflows")
    if J.shape[0] == m and (J.shape[1] > n if pad else J.shape[1] != n):
        most = "at most " if pad else ""
        raise ShapeError(f"tasks[{i}].J", f"has {J.shape[1]} columns, the prior has {most}n = {n}")
    raise ShapeError(
        f"tasks[{i}]",
        f"J {J.shape}, bias {t.bias.shape}, target mean {t.target.mean.shape} and cov "
        f"{t.target.cov.shape} do not fit (m = {m}, n = {n}; a changed TaskTerm)",
    )


_OFFSETS: dict[tuple[int, ...], np.ndarray] = {}


def _offsets(offsets: list[int]) -> np.ndarray:
    """The row offsets as a read-only int64 array, shared between problems of one layout
    (a control loop builds the same layout every tick; at most 256 layouts are kept)."""
    key = tuple(offsets)
    a = _OFFSETS.get(key)
    if a is None:
        a = np.array(offsets, dtype=np.int64)
        a.setflags(write=False)
        if len(_OFFSETS) < 256:
            _OFFSETS[key] = a
    return a


class Problem:
    """One instant of task-priority control: a prior over ``qdd`` and an ordered task list.

    Parameters
    ----------
    prior : Gaussian, dimension n
        The joint-space controller's distribution over ``qdd`` (``N(μ_q, Σ_q)``).
    tasks : sequence of TaskTerm
        Ordered, first = highest priority (the order matters to ``nullspace`` and to the
        condition-number cut-off of ``bayesian``; not to the Bayesian mean).
    limits : Limits, optional
        ``qp`` and ``hqp`` enforce them all; ``bayesian`` holds equality limits
        (``A x = b``) exactly and refuses inequalities; the others raise if limits are given.
    pad : bool, keyword-only
        Whether a term may be over the first ``k < n`` variables only (``J`` (m, k), e.g. a
        task over q̈ in a problem over ``x = (q̈, f)``): its rows of the stacked ``J`` get
        zeros in the columns ``k:``, and ``tasks`` holds the padded terms, whose ``J`` are
        read-only views of those rows (no copies: the entries are the checked term's and
        zeros). Default False: every ``J`` must have n columns.

    The decision vector is whatever the caller makes it: ``qdd`` (n,) for a fixed-base
    robot, ``x = (q̈, f)`` (n_x,) with contact forces for a floating base (docs/architecture.md);
    "joints" below means its entries.

    The stacked arrays the solvers use are built once here:
    ``J`` (M, n), ``b`` (M,) = target means − biases, ``S`` (M, M) block-diagonal task
    covariances, ``offsets`` (k+1,) row ranges of the tasks, and ``mu_q``, ``Sq`` the prior;
    all float64 and C-contiguous.

    Raises
    ------
    InvalidInputError, ShapeError, NonFiniteError
        Not a Gaussian / TaskTerm, a term whose arrays do not fit its target or the prior's
        n (``"tasks[i].J"``, ...), duplicate names, limits for another n, a target mean −
        bias that overflows.
    """

    __slots__ = ("J", "S", "Sq", "b", "limits", "mu_q", "offsets", "prior", "tasks")

    def __init__(
        self,
        prior: Gaussian,
        tasks: Sequence[TaskTerm] = (),
        limits: Limits | None = None,
        *,
        pad: bool = False,
    ):
        if not isinstance(prior, Gaussian):
            raise InvalidInputError("prior", f"expected a Gaussian, got {type(prior).__name__}")
        if not isinstance(pad, bool | np.bool_):
            raise InvalidInputError("pad", f"expected True or False, got {pad!r}")
        mean, cov = prior.mean, prior.cov
        if not (type(mean) is _ND and (mean.dtype is _F8 or mean.dtype == _F8) and mean.ndim == 1):
            raise ShapeError("prior.mean", "expected a float64 array (n,) (a changed Gaussian)")
        n = mean.shape[0]
        if not (
            type(cov) is _ND and (cov.dtype is _F8 or cov.dtype == _F8) and cov.shape == (n, n)
        ):
            raise ShapeError("prior.cov", f"expected shape ({n}, {n}), got {np.shape(cov)}")
        if isinstance(tasks, TaskTerm):
            tasks = (tasks,)
        elif type(tasks) is not tuple:
            try:
                tasks = tuple(tasks)
            except TypeError as exc:
                raise InvalidInputError(
                    "tasks", f"expected a sequence of TaskTerm, got {type(tasks).__name__}"
                ) from exc
        if limits is not None:
            if not isinstance(limits, Limits):
                raise InvalidInputError("limits", f"expected Limits, got {type(limits).__name__}")
            if limits.is_empty:
                limits = None
            elif limits.n != n:
                raise ShapeError("limits", f"limits are for {limits.n} joints, the prior has {n}")
        self.prior = prior
        self.tasks = tasks
        self.limits = limits
        # The term's arrays are checked where they are built (TaskTerm, Gaussian); their
        # types and dimensions are checked again here, and their shapes by the compiled
        # stacking (O(1) per term: attributes can be reassigned; the kernels rely on them).
        k = len(tasks)
        offsets = [0]
        M = 0
        for i, t in enumerate(tasks):
            if not isinstance(t, TaskTerm):
                raise InvalidInputError(
                    f"tasks[{i}]", f"expected a TaskTerm, got {type(t).__name__}"
                )
            g = t.target
            if not isinstance(g, Gaussian):
                raise InvalidInputError(
                    f"tasks[{i}].target", f"expected a Gaussian, got {type(g).__name__}"
                )
            J, bias, mu, cv = t.J, t.bias, g.mean, g.cov
            if not (
                type(J) is _ND
                and type(bias) is _ND
                and type(mu) is _ND
                and type(cv) is _ND
                and J.ndim == 2
                and bias.ndim == 1
                and mu.ndim == 1
                and cv.ndim == 2
                and (J.dtype is _F8 or J.dtype == _F8)
                and (bias.dtype is _F8 or bias.dtype == _F8)
                and (mu.dtype is _F8 or mu.dtype == _F8)
                and (cv.dtype is _F8 or cv.dtype == _F8)
            ):
                raise ShapeError(
                    f"tasks[{i}]",
                    "J, bias, target mean and cov must be float64 arrays of 2, 1, 1 and 2 "
                    f"dimensions, got {_describe(J, bias, mu, cv)} (a changed TaskTerm)",
                )
            M += mu.shape[0]
            offsets.append(M)
        if k > 1:
            names = {t.name for t in tasks}
            if len(names) < k:
                seen = set()
                for i, t in enumerate(tasks):
                    if t.name in seen:
                        raise InvalidInputError(
                            f"tasks[{i}].name", f"duplicate task name {t.name!r}"
                        )
                    seen.add(t.name)
        J = np.empty((M, n))
        b = np.empty(M)
        S = np.empty((M, M))
        put = _kernels.put_task_padded if pad else _kernels.put_task
        for i, t in enumerate(tasks):
            g = t.target
            code = put(J, b, S, offsets[i], t.J, t.bias, g.mean, g.cov)
            if code:
                _refuse_term(code, i, t, n, pad)
        if pad:  # the terms over n variables: their rows of the stacked J, read only
            padded = []
            for i, t in enumerate(tasks):
                if t.J.shape[1] == n:
                    padded.append(t)
                    continue
                Ji = J[offsets[i] : offsets[i + 1]]
                Ji.setflags(write=False)
                p = _new(TaskTerm)
                p.name, p.J, p.bias, p.target = t.name, Ji, t.bias, t.target
                padded.append(p)
            self.tasks = tuple(padded)
        self.J = J
        self.b = b
        self.S = S
        self.offsets = _offsets(offsets)
        # C-contiguous views (copies only where the prior's arrays are not): the prior's
        # arrays must not be changed in place while a Solution's lazy covariance is unread.
        self.mu_q = np.ascontiguousarray(mean)
        self.Sq = np.ascontiguousarray(cov)

    @property
    def n(self) -> int:
        """Number of joints (dimension of qdd)."""
        return self.prior.dim

    @property
    def task_names(self) -> list[str]:
        return [t.name for t in self.tasks]

    def task_errors(self, qdd) -> dict[str, np.ndarray]:
        """Per task, ``J qdd + bias − target.mean`` (the task-acceleration error)."""
        r = self.J @ np.asarray(qdd, dtype=float) - self.b
        return {
            t.name: r[o0:o1] for t, o0, o1 in zip(self.tasks, self.offsets[:-1], self.offsets[1:])
        }

    def objective(self, qdd) -> float:
        """The Bayesian / QP objective of math.md §5 at ``qdd`` (needs invertible covariances)."""
        qdd = np.asarray(qdd, dtype=float)
        d = qdd - self.prior.mean
        r = self.J @ qdd - self.b
        return 0.5 * float(d @ np.linalg.solve(self.prior.cov, d) + r @ np.linalg.solve(self.S, r))

    def __repr__(self) -> str:
        lim = "" if self.limits is None else ", limits"
        return f"Problem(n={self.n}, tasks={self.task_names}{lim})"


class Arrays:
    """The stacked arrays of a system that a solver derives from a checked :class:`Problem`
    (the prior conditioned on the equality rows, the first tasks of a recursion, the problem
    on the null space of the equalities, a perturbed copy for a sensitivity estimate): the
    attributes the kernels read, with a Problem's meaning and layout (float64, C-contiguous;
    ``offsets`` int64). Internal to the solvers, built from a Problem's arrays only; a
    Problem is not one of these, it has the same attributes."""

    __slots__ = ("J", "S", "Sq", "b", "mu_q", "offsets")

    def __init__(self, mu_q, Sq, J, b, S, offsets):
        c = np.ascontiguousarray
        self.mu_q = c(mu_q, dtype=np.float64)  # (n,)
        self.Sq = c(Sq, dtype=np.float64)  # (n, n)
        self.J = c(J, dtype=np.float64)  # (M, n)
        self.b = c(b, dtype=np.float64)  # (M,)
        self.S = c(S, dtype=np.float64)  # (M, M)
        self.offsets = c(offsets, dtype=np.int64)  # (k+1,)

    @property
    def n(self) -> int:
        return self.mu_q.shape[0]


class Solution:
    """What a solver returns.

    Attributes
    ----------
    qdd : (n,) commanded joint accelerations [rad/s²].
    cov : (n, n) covariance of the command where the solver has one, else None. A solver may
        hand a function instead of the matrix; it is then computed on first access (a
        control loop that only needs ``qdd`` does not pay for it).
    status : "optimal" (failures raise :class:`wbc.errors.SolverError` instead).
    info : solver-specific diagnostics: per-task condition numbers, residuals, the backend.
    """

    __slots__ = ("_cov", "_cov_args", "_cov_fn", "info", "qdd", "status")

    def __init__(
        self, qdd: np.ndarray, cov=None, status: str = "optimal", info: dict[str, Any] | None = None
    ):
        self.qdd = qdd
        if callable(cov):
            self._cov, self._cov_fn = None, cov
        else:
            self._cov, self._cov_fn = cov, None
        self._cov_args = ()
        self.status = status
        self.info = {} if info is None else info

    @property
    def cov(self) -> np.ndarray | None:
        if self._cov_fn is not None:
            self._cov, self._cov_fn = self._cov_fn(*self._cov_args), None
        return self._cov

    def _same_cov(self, qdd: np.ndarray, info: dict[str, Any]) -> Solution:
        """Another optimal Solution with this one's covariance (computed or not yet)."""
        return optimal_solution(qdd, self._cov_fn, info, self._cov_args, self._cov)

    def __repr__(self) -> str:
        return f"Solution(status={self.status!r}, n={self.qdd.shape[0]})"


_new = object.__new__


def optimal_solution(
    qdd: np.ndarray, cov_fn, info: dict[str, Any], cov_args: tuple = (), cov=None
) -> Solution:
    """``Solution(qdd, ..., "optimal", info)`` for a solver's hot path: the covariance is
    ``cov_fn(*cov_args)``, computed on first access (no function object is made per solve:
    about 0.1 µs), or ``cov`` where ``cov_fn`` is None; no argument inspection."""
    sol = _new(Solution)
    sol.qdd = qdd
    sol._cov = cov
    sol._cov_fn = cov_fn
    sol._cov_args = cov_args
    sol.status = "optimal"
    sol.info = info
    return sol
