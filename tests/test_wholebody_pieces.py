"""The checked pieces a whole-body tick builds its Problem from, against a second
formulation: ``Gaussian.join_diagonal`` (the prior over x = (q̈, f)) against the block
matrix built by numpy and checked by ``Gaussian``; ``Limits``' compiled finiteness check
(``_kernels.rows_finite``) against ``np.isfinite``, and its errors against the checked
path of non-contiguous rows."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.errors import InvalidInputError, NonFiniteError, ShapeError
from wbc.solvers import Gaussian, Limits, Problem, TaskTerm, _kernels


def _gaussian(rng, k, diagonal=False):
    B = rng.standard_normal((k, k))
    cov = np.diag(rng.uniform(0.5, 2.0, k)) if diagonal else B @ B.T + 0.1 * np.eye(k)
    return Gaussian(rng.standard_normal(k), cov)


@pytest.mark.parametrize("diagonal", [False, True])
def test_join_diagonal_is_the_block_gaussian(diagonal):
    rng = np.random.default_rng(3)
    g = _gaussian(rng, 7, diagonal)
    m2, v2 = rng.standard_normal(5), rng.uniform(0.0, 3.0, 5)
    v2[2] = 0.0  # a variance of zero is PSD
    j = g.join_diagonal(m2, v2, name="prior")
    cov = np.zeros((12, 12))
    cov[:7, :7] = g.cov
    cov[7:, 7:] = np.diag(v2)
    ref = Gaussian(np.concatenate((g.mean, m2)), cov)
    assert isinstance(j, Gaussian)
    assert np.array_equal(j.mean, ref.mean) and np.array_equal(j.cov, ref.cov)
    assert j.mean.flags.c_contiguous and j.cov.flags.c_contiguous
    # a strided first block and lists for the new block: the same Gaussian
    big = np.zeros((14, 14))
    big[::2, ::2] = g.cov
    g2 = Gaussian(np.repeat(g.mean, 2)[::2], big[::2, ::2])
    j2 = g2.join_diagonal(m2.tolist(), v2.tolist())
    assert np.array_equal(j2.mean, ref.mean) and np.array_equal(j2.cov, ref.cov)
    # nothing new: the Gaussian's own arrays
    j0 = g.join_diagonal(np.zeros(0), np.zeros(0))
    assert np.array_equal(j0.cov, g.cov) and np.array_equal(j0.mean, g.mean)


@pytest.mark.parametrize(
    ("m2", "v2", "error", "param"),
    [
        ([0.0, np.nan], [1.0, 1.0], NonFiniteError, "prior.mean"),
        ([0.0, 1.0], [1.0, np.inf], NonFiniteError, "prior.cov"),
        ([0.0, 1.0], [1.0, -1e-3], InvalidInputError, "prior.cov"),
        ([0.0, 1.0], [1.0, 1.0, 1.0], ShapeError, "prior.cov"),
        ([0.0, 1.0], [[1.0], [1.0]], ShapeError, "prior.cov"),  # (2, 1): not flattened
        ([[0.0, 1.0]], [1.0, 1.0], ShapeError, "prior.mean"),
        (["a", 1.0], [1.0, 1.0], InvalidInputError, "prior.mean"),
    ],
)
def test_join_diagonal_refuses_bad_blocks(m2, v2, error, param):
    g = _gaussian(np.random.default_rng(0), 3)
    for args in ((m2, v2), (np.asarray(m2), np.asarray(v2))):
        if isinstance(m2[0], str) and args[0] is not m2:
            continue
        with pytest.raises(error) as exc:
            g.join_diagonal(*args, name="prior")
        assert exc.value.param == param


def test_join_diagonal_refuses_a_changed_gaussian():
    g = _gaussian(np.random.default_rng(1), 3)
    g.cov = np.eye(4)  # reassigned after the check
    with pytest.raises(ShapeError):
        g.join_diagonal(np.zeros(2), np.ones(2))


def test_rows_finite_matches_isfinite():
    rng = np.random.default_rng(5)
    for _ in range(200):
        r, c, k = rng.integers(0, 12, 3)
        A, v = rng.standard_normal((r, c)) * 1e300, rng.standard_normal(k)
        for _ in range(rng.integers(0, 3)):
            bad = rng.choice([np.nan, np.inf, -np.inf])
            if rng.random() < 0.5 and A.size:
                A.flat[rng.integers(A.size)] = bad
            elif k:
                v[rng.integers(k)] = bad
        expected = bool(np.isfinite(A).all() and np.isfinite(v).all())
        assert bool(_kernels.rows_finite(A, v)) == expected


@pytest.mark.parametrize("which", ["G", "h", "A", "b"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("contiguous", [True, False])
def test_limits_rows_refuse_non_finite_entries(which, bad, contiguous):
    rng = np.random.default_rng(2)
    parts = {
        "G": rng.standard_normal((98, 59)),
        "h": rng.standard_normal(98),
        "A": rng.standard_normal((18, 59)),
        "b": rng.standard_normal(18),
    }
    ok = Limits(**parts)
    for name in parts:  # float64 C-contiguous rows are kept as given
        assert getattr(ok, name) is parts[name]
    arr = parts[which]
    arr.flat[arr.size // 2 + 1] = bad
    if not contiguous:  # the checked path of other layouts: the same error
        parts = {k: np.asfortranarray(v) if v.ndim == 2 else v[::-1] for k, v in parts.items()}
    with pytest.raises(NonFiniteError) as exc:
        Limits(**parts)
    assert exc.value.param == f"limits.{which}"


def test_limits_rows_of_a_wrong_length_are_refused():
    with pytest.raises(ShapeError) as exc:
        Limits(G=np.zeros((4, 3)), h=np.zeros(5))
    assert exc.value.param == "limits.h"


def _term(rng, name, m, k):
    B = rng.standard_normal((m, m))
    target = Gaussian(rng.standard_normal(m), B @ B.T + 0.1 * np.eye(m))
    return TaskTerm(name, rng.standard_normal((m, k)), rng.standard_normal(m), target)


def test_padded_problem_equals_the_problem_of_padded_terms():
    rng = np.random.default_rng(7)
    n = 9
    prior = _gaussian(rng, n)
    terms = [_term(rng, "a", 3, 6), _term(rng, "b", 2, n), _term(rng, "c", 4, 6)]
    padded = []
    for t in terms:  # the padding done by hand: zero columns for the last variables
        J = np.zeros((t.J.shape[0], n))
        J[:, : t.J.shape[1]] = t.J
        padded.append(TaskTerm(t.name, J, t.bias, t.target))
    lim = Limits(A=rng.standard_normal((2, n)), b=rng.standard_normal(2))
    p = Problem(prior, terms, lim, pad=True)
    ref = Problem(prior, padded, lim)
    for name in ("J", "b", "S", "offsets", "mu_q", "Sq"):
        assert np.array_equal(getattr(p, name), getattr(ref, name)), name
    assert p.task_names == ref.task_names and p.limits is lim
    for t, r in zip(p.tasks, ref.tasks):
        assert np.array_equal(t.J, r.J) and t.bias is r.bias and t.target is r.target
        assert t.J.shape == (t.dim, n)
        assert not t.J.flags.writeable or (t.J.shape[1] == n and t is terms[1])
    with pytest.raises(ValueError):
        p.tasks[0].J[0, 0] = 1.0  # the views are read only
    assert np.array_equal(p.task_errors(np.ones(n))["c"], ref.task_errors(np.ones(n))["c"])


def test_padded_problem_refuses_terms_over_more_variables():
    rng = np.random.default_rng(8)
    prior = _gaussian(rng, 5)
    with pytest.raises(ShapeError) as exc:
        Problem(prior, [_term(rng, "a", 2, 4), _term(rng, "b", 2, 6)], pad=True)
    assert exc.value.param == "tasks[1].J"
    with pytest.raises(ShapeError) as exc:  # without pad, fewer columns are refused too
        Problem(prior, [_term(rng, "a", 2, 4)])
    assert exc.value.param == "tasks[0].J"


def test_with_mean_is_the_gaussian_of_that_mean():
    rng = np.random.default_rng(9)
    g = _gaussian(rng, 4)
    mean = rng.standard_normal(4)
    w = g.with_mean(mean)
    ref = Gaussian(mean, g.cov)
    assert np.array_equal(w.mean, ref.mean) and w.cov is g.cov
    assert np.array_equal(g.with_mean([1, 2, 3, 4]).mean, [1.0, 2.0, 3.0, 4.0])  # converted
    big = np.full(4, 1e308)  # finite entries whose sum overflows: the full check accepts
    assert np.array_equal(g.with_mean(big).mean, big)
    for bad in (np.nan, np.inf, -np.inf):
        m = mean.copy()
        m[2] = bad
        with pytest.raises(NonFiniteError) as exc:
            g.with_mean(m, name="law")
        assert exc.value.param == "law.mean"
    with pytest.raises(ShapeError):
        g.with_mean(np.zeros(3), name="law")


def test_a_fixed_task_covariance_is_read_only_and_its_target_checked():
    from wbc.tasks import Attractor

    task = Attractor("hand", "tip", np.zeros(3), kp=10.0, cov=[1e-3, 2e-3, 3e-3])
    law_cov = task.cov(0.0)
    assert not law_cov.flags.writeable
    with pytest.raises(ValueError):
        law_cov[0, 0] = -1.0  # a checked covariance cannot be changed in place
    x, xd = np.array([0.1, -0.2, 0.3]), np.array([1.0, 0.0, -1.0])
    g = task.compute_target(0.0, x, xd)
    kd = 2.0 * np.sqrt(10.0)
    np.testing.assert_array_equal(g.mean, 10.0 * (np.zeros(3) - x) - kd * xd)
    np.testing.assert_array_equal(g.cov, np.diag([1e-3, 2e-3, 3e-3]))
    with pytest.raises(NonFiniteError) as exc:  # a state that overflows the law
        task.compute_target(0.0, np.array([1e308, 0.0, 0.0]) * -1, np.array([1e308, 0, 0]))
    assert exc.value.param == "hand.target.mean"


@pytest.mark.parametrize("pad", ["yes", 1, None])
def test_pad_takes_only_a_bool(pad):
    rng = np.random.default_rng(9)
    prior = _gaussian(rng, 5)
    with pytest.raises(InvalidInputError) as exc:
        Problem(prior, [_term(rng, "a", 2, 5)], pad=pad)
    assert exc.value.param == "pad"
