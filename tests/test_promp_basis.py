"""Tests of wbc.promp._basis: the normalised Gaussian basis and its analytic derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbc.errors import InvalidInputError, NonFiniteError
from wbc.promp import GaussianBasis, ProMP

# Phases inside [0, 1], at the ends and outside (the controller evaluates near the ends).
Z = np.concatenate([np.linspace(-0.3, 1.3, 41), [0.0, 1.0]])


@pytest.mark.parametrize("n_basis", [2, 5, 20])
@pytest.mark.parametrize("width_factor", [0.5, 1.0, 2.0])
def test_derivatives_match_finite_differences(n_basis: int, width_factor: float) -> None:
    basis = GaussianBasis.uniform(n_basis, width_factor=width_factor)
    phi, dphi, ddphi = basis.evaluate(Z)  # each (len(Z), N)
    h = 1e-5
    fd1 = (basis(Z + h) - basis(Z - h)) / (2 * h)
    fd2 = (basis(Z + h, 1) - basis(Z - h, 1)) / (2 * h)
    # Central differences: truncation O(h²·φ''') and round-off O(eps/h); both far below 1e-6
    # of the derivative's scale.
    np.testing.assert_allclose(dphi, fd1, rtol=0, atol=1e-6 * np.abs(dphi).max())
    np.testing.assert_allclose(ddphi, fd2, rtol=0, atol=1e-6 * np.abs(ddphi).max())
    np.testing.assert_array_equal(phi, basis(Z))


def test_uniform_layout_reaches_past_the_phase_interval() -> None:
    basis = GaussianBasis.uniform(20)
    c = basis.centers
    assert c.shape == (20,)
    margin = 2.0 / 19
    np.testing.assert_allclose([c[0], c[-1]], [-margin, 1 + margin])
    assert np.sum(c < 0) == 2 and np.sum(c > 1) == 2
    spacing = c[1] - c[0]
    assert basis.width == pytest.approx(spacing**2)
    # Not flat at the ends: the controller needs φ' and φ'' there.
    assert np.abs(basis([0.0, 1.0], 1)).max() > 1.0


@settings(max_examples=50, deadline=None)
@given(z=st.floats(-2.0, 3.0), n=st.integers(2, 30))
def test_partition_of_unity(z: float, n: int) -> None:
    phi, dphi, ddphi = GaussianBasis.uniform(n).evaluate(np.array([z]))
    assert np.all(phi >= 0)
    assert phi.sum() == pytest.approx(1.0, abs=1e-12)
    scale = 1.0 + np.abs(dphi).max() + np.abs(ddphi).max()
    assert abs(dphi.sum()) < 1e-9 * scale
    assert abs(ddphi.sum()) < 1e-9 * scale


def test_far_outside_is_finite() -> None:
    out = GaussianBasis.uniform(10).evaluate(np.array([-50.0, 60.0]))
    assert np.all(np.isfinite(out))


def test_promp_features_use_the_chain_rule() -> None:
    """ProMP.psi rows (1, 2) are the time derivatives of rows (0, 1): check against finite
    differences in time for a primitive of duration 2.5 s."""
    pm = ProMP(np.zeros(2 * 8), np.eye(16), 2.5, GaussianBasis.uniform(8), 2)
    t = np.linspace(0.1, 2.4, 7)
    h = 1e-5
    fd = (pm.psi(t + h, (0, 1)) - pm.psi(t - h, (0, 1))) / (2 * h)
    exact = pm.psi(t, (1, 2))
    np.testing.assert_allclose(exact, fd, rtol=0, atol=1e-6 * np.abs(exact).max())


def test_bad_basis_arguments() -> None:
    with pytest.raises(InvalidInputError) as e:
        GaussianBasis.uniform(1)
    assert e.value.param == "n_basis"
    with pytest.raises(InvalidInputError) as e:
        GaussianBasis([0.0, 0.5, 0.2], 0.1)
    assert e.value.param == "centers"
    with pytest.raises(InvalidInputError) as e:
        GaussianBasis([0.0, 1.0], -1.0)
    assert e.value.param == "width"
    with pytest.raises(NonFiniteError) as e:
        GaussianBasis.uniform(5)(np.array([0.1, np.nan]))
    assert e.value.param == "z"
    with pytest.raises(InvalidInputError) as e:
        GaussianBasis.uniform(5)(0.1, derivative=3)
    assert e.value.param == "derivative"
