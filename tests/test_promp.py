"""Tests of wbc.promp.ProMP: learning, marginals, sampling, conditioning, saving, bad input."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from wbc.errors import (
    FileFormatError,
    InvalidInputError,
    NonFiniteError,
    NotPSDError,
    ShapeError,
)
from wbc.promp import FORMAT_NAME, FORMAT_VERSION, GaussianBasis, ProMP


def random_promp(rng: np.random.Generator, d: int = 2, n: int = 8, duration: float = 1.5) -> ProMP:
    """A ProMP with a full-rank random weight covariance."""
    basis = GaussianBasis.uniform(n)
    mean_w = rng.standard_normal(d * n)
    A = rng.standard_normal((d * n, d * n))
    cov_w = A @ A.T / (d * n) + 0.05 * np.eye(d * n)
    return ProMP(mean_w, cov_w, duration, basis, d)


def demos_from(pm: ProMP, weights: np.ndarray, rng: np.random.Generator):
    """One demonstration per weight vector, with its own length, start time and duration."""
    demos = []
    d, n = pm.n_dims, pm.n_basis
    for w in weights:
        T_i = int(rng.integers(40, 200))
        t0 = float(rng.uniform(-1.0, 1.0))
        dur = float(rng.uniform(0.5, 2.0))
        t = t0 + dur * np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, T_i - 2)]))
        z = (t - t0) / dur
        pos = pm.basis(z) @ w.reshape(d, n).T  # (T_i, d)
        demos.append((t, pos))
    return demos


# --------------------------------------------------------------------------- learning


def test_fit_recovers_the_weight_distribution() -> None:
    rng = np.random.default_rng(1)
    true = random_promp(rng)
    n_demos = 400
    W = true.sample(n_demos, rng)  # (M, dN)
    demos = demos_from(true, W, rng)
    pm = ProMP.fit(demos, n_basis=true.n_basis, ridge=1e-12, cov_reg=0.0)
    assert (pm.n_dims, pm.n_basis, pm.n_weights) == (2, 8, 16)
    # 1) Same basis, noise-free data: the regression returns the weights, so the fit equals
    #    the sample statistics of the drawn weights up to the (tiny) ridge bias.
    np.testing.assert_allclose(pm.mean_w, W.mean(axis=0), rtol=0, atol=1e-6)
    np.testing.assert_allclose(pm.cov_w, np.cov(W, rowvar=False), rtol=0, atol=1e-6)
    # 2) ...which agree with the true distribution within the sampling error: the standard
    #    error of a mean is sqrt(Σ_ii / M), of a covariance entry sqrt((Σ_ii Σ_jj + Σ_ij²)/M);
    #    5 standard errors over 16 + 136 entries essentially never fail by chance.
    S = true.cov_w
    se_mean = np.sqrt(np.diag(S) / n_demos)
    assert np.all(np.abs(pm.mean_w - true.mean_w) < 5 * se_mean)
    se_cov = np.sqrt((np.outer(np.diag(S), np.diag(S)) + S**2) / n_demos)
    assert np.all(np.abs(pm.cov_w - S) < 5 * se_cov)
    # 3) The state distribution ("state tolerance"): the true weight distribution played over
    #    the fitted duration against the fit, same 5-standard-error bounds in state space.
    ref = ProMP(true.mean_w, true.cov_w, pm.duration, true.basis, true.n_dims)
    t = np.linspace(0, pm.duration, 7)
    C = ref.cov(t)  # (7, 4, 4)
    var = np.diagonal(C, axis1=1, axis2=2)
    assert np.all(np.abs(pm.mean(t) - ref.mean(t)) < 5 * np.sqrt(var / n_demos))
    se = np.sqrt((var[:, :, None] * var[:, None, :] + C**2) / n_demos)
    assert np.all(np.abs(pm.cov(t) - C) < 5 * se)
    # The duration is the mean demonstration duration.
    np.testing.assert_allclose(pm.duration, np.mean([t[-1] - t[0] for t, _ in demos]))


@pytest.mark.parametrize("target", ["diagonal", "isotropic"])
def test_fit_regularisation_is_the_documented_ridge(target) -> None:
    rng = np.random.default_rng(2)
    true = random_promp(rng, d=2, n=6)
    demos = demos_from(true, true.sample(5, rng), rng)
    plain = ProMP.fit(demos, n_basis=6, cov_reg=0.0)
    reg = ProMP.fit(demos, n_basis=6, cov_reg=1e-2, cov_reg_target=target)
    diff = reg.cov_w - plain.cov_w
    for a in range(2):
        sl = slice(6 * a, 6 * a + 6)
        var = np.diag(plain.cov_w[sl, sl])
        if target == "isotropic":
            expected = 1e-2 * np.trace(plain.cov_w[sl, sl]) / 6 * np.eye(6)
        else:  # shrinkage towards the diagonal of the sample covariance
            expected = 1e-2 * np.diag(np.maximum(var, 1e-6 * var.mean()))
        np.testing.assert_allclose(diff[sl, sl], expected, atol=1e-12)
    np.testing.assert_allclose(diff[:6, 6:], 0.0, atol=1e-12)
    # 5 demonstrations, 12 weights: the sample covariance is singular, the fitted one is not.
    assert np.linalg.matrix_rank(plain.cov_w) == 4
    assert np.linalg.eigvalsh(reg.cov_w)[0] > 0
    assert np.linalg.eigvalsh(reg.cov(np.linspace(0, reg.duration, 50)))[:, 0].min() > 0


def test_fit_unknown_regularisation_target() -> None:
    demos = [(np.linspace(0, 1, 10), np.zeros((10, 1)) + i) for i in range(3)]
    with pytest.raises(InvalidInputError) as err:
        ProMP.fit(demos, n_basis=4, cov_reg_target="ridge")
    assert err.value.param == "cov_reg_target"


def test_fit_single_demo_and_duration_override() -> None:
    t = np.linspace(0, 2, 50)
    pos = np.c_[np.sin(t), np.cos(t)]
    pm = ProMP.fit([(t, pos)], n_basis=10, duration=4.0)
    assert pm.duration == 4.0
    assert np.linalg.eigvalsh(pm.cov_w)[0] > 0  # the floor of the regularisation
    np.testing.assert_allclose(pm.mean(np.array([0.0, 4.0]))[:, :2], pos[[0, -1]], atol=1e-3)


# --------------------------------------------------------------------------- marginals


def test_marginals_shapes_and_values() -> None:
    rng = np.random.default_rng(3)
    pm = random_promp(rng, d=3, n=7, duration=2.0)
    t = np.array([0.0, 0.3, 2.0])
    assert pm.mean(0.3).shape == (6,)
    assert pm.cov(0.3).shape == (6, 6)
    assert pm.mean(t).shape == (3, 6)
    assert pm.cov(t).shape == (3, 6, 6)
    psi = pm.psi(0.3)  # (2d, dN)
    np.testing.assert_allclose(pm.mean(0.3), psi @ pm.mean_w)
    np.testing.assert_allclose(pm.cov(0.3), psi @ pm.cov_w @ psi.T)
    np.testing.assert_allclose(pm.mean(t)[1], pm.mean(0.3))
    # Acceleration and the joint [x; xd; xdd] marginal agree with the state marginal.
    m_all, c_all = pm.marginal(t, (0, 1, 2))
    m_acc, c_acc = pm.marginal(t, (2,))
    assert m_all.shape == (3, 9) and c_all.shape == (3, 9, 9)
    np.testing.assert_allclose(m_all[:, :6], pm.mean(t))
    np.testing.assert_allclose(c_all[:, :6, :6], pm.cov(t))
    np.testing.assert_allclose(m_all[:, 6:], m_acc)
    np.testing.assert_allclose(c_all[:, 6:, 6:], c_acc)


def test_sampling_matches_the_distribution() -> None:
    rng = np.random.default_rng(4)
    pm = random_promp(rng, d=1, n=6)
    w = pm.sample(20000, rng)
    assert w.shape == (20000, 6)
    # 20000 samples: standard error of a covariance entry <= sqrt(2/20000) Σ = 1 % of its scale.
    scale = np.sqrt(np.outer(np.diag(pm.cov_w), np.diag(pm.cov_w)))
    assert np.all(np.abs(np.cov(w, rowvar=False) - pm.cov_w) < 0.05 * scale)
    traj = pm.sample_trajectories(3, np.linspace(0, pm.duration, 11), rng=7)
    assert traj.shape == (3, 11, 2)
    np.testing.assert_allclose(
        traj, pm.sample_trajectories(3, np.linspace(0, pm.duration, 11), rng=7)
    )
    assert pm.sample_trajectories(2, 0.5, rng=0).shape == (2, 2)


# --------------------------------------------------------------------------- conditioning


def brute_force_condition(pm: ProMP, t, obs, noise, H):
    """Textbook Gaussian conditioning on the explicitly built joint of weights and
    observations: p(w, o) with o = blockdiag(H Ψ_t1, ...) w + ε."""
    G = np.vstack([H @ pm.psi(tj) for tj in t])  # (mk, dN)
    mu_o = G @ pm.mean_w
    joint_mean = np.r_[pm.mean_w, mu_o]
    Sww = pm.cov_w
    Swo = Sww @ G.T
    Soo = G @ Sww @ G.T + noise
    joint_cov = np.block([[Sww, Swo], [Swo.T, Soo]])
    nw = pm.n_weights
    A, B, C = joint_cov[:nw, :nw], joint_cov[:nw, nw:], joint_cov[nw:, nw:]
    inv = np.linalg.inv(C)
    mean = joint_mean[:nw] + B @ inv @ (np.ravel(obs) - joint_mean[nw:])
    cov = A - B @ inv @ B.T
    return mean, cov


def test_conditioning_equals_brute_force() -> None:
    rng = np.random.default_rng(5)
    pm = random_promp(rng, d=2, n=8)
    d = 2
    # Two position via-points with noise.
    t = np.array([0.4, 1.1])
    obs = rng.standard_normal((2, d))
    noise = np.array([0.01 * np.eye(d), np.array([[0.02, 0.005], [0.005, 0.01]])])
    pm2 = pm.condition(t, obs, cov=noise)
    H = np.hstack([np.eye(d), np.zeros((d, d))])
    big = np.zeros((4, 4))
    big[:2, :2], big[2:, 2:] = noise
    mean, cov = brute_force_condition(pm, t, obs, big, H)
    np.testing.assert_allclose(pm2.mean_w, mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(pm2.cov_w, cov, rtol=1e-8, atol=1e-10)
    # A full-state observation (H = I), exact.
    y = pm.mean(0.7) + 0.3
    pm3 = pm.condition(0.7, state=y)
    mean, cov = brute_force_condition(pm, [0.7], y, np.zeros((4, 4)), np.eye(2 * d))
    np.testing.assert_allclose(pm3.mean_w, mean, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(pm3.cov_w, cov, rtol=1e-7, atol=1e-9)
    assert pm2.duration == pm.duration and pm2.basis == pm.basis


def test_sequential_equals_batch() -> None:
    rng = np.random.default_rng(6)
    pm = random_promp(rng, d=2, n=8)
    t = [0.2, 0.9, 1.4]
    obs = rng.standard_normal((3, 2))
    cov = 1e-3 * np.eye(2)
    batch = pm.condition(t, obs, cov=cov)
    seq = pm
    for tj, oj in zip(t, obs):
        seq = seq.condition(tj, oj, cov=cov)
    np.testing.assert_allclose(seq.mean_w, batch.mean_w, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(seq.cov_w, batch.cov_w, rtol=1e-7, atol=1e-10)
    # Exact conditioning, too.
    batch = pm.condition(t, obs)
    seq = pm.condition(t[0], obs[0]).condition(t[1], obs[1]).condition(t[2], obs[2])
    np.testing.assert_allclose(seq.mean_w, batch.mean_w, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(seq.cov_w, batch.cov_w, rtol=1e-6, atol=1e-8)


def test_exact_conditioning_passes_through_the_via_point() -> None:
    rng = np.random.default_rng(7)
    pm = random_promp(rng, d=2, n=8)
    x = np.array([1.5, -2.0])
    pm2 = pm.condition(0.6, x)
    np.testing.assert_allclose(pm2.mean(0.6)[:2], x, atol=1e-9)
    prior_var = np.diag(pm.cov(0.6))[:2]
    assert np.all(np.abs(pm2.cov(0.6)[:2, :2]) < 1e-9 * prior_var.max())
    # The velocity there is still uncertain, and other times are less affected.
    assert np.all(np.diag(pm2.cov(0.6))[2:] > 1e-3 * np.diag(pm.cov(0.6))[2:])
    assert np.all(np.diag(pm2.cov(1.5))[:2] > 1e-2 * np.diag(pm.cov(1.5))[:2])
    # Conditioning exactly twice on the same point (a singular innovation) still works.
    pm3 = pm2.condition(0.6, x)
    np.testing.assert_allclose(pm3.mean(0.6)[:2], x, atol=1e-8)


# --------------------------------------------------------------------------- save / load


def test_save_load_roundtrip(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    pm = random_promp(rng, d=3, n=5, duration=2.7).condition(0.5, np.ones(3), cov=np.eye(3))
    path = tmp_path / "prim"  # no suffix: used as given
    pm.save(path)
    assert sorted(os.listdir(tmp_path)) == ["prim"]  # no temporary file left behind
    back = ProMP.load(path)
    assert back.n_dims == pm.n_dims and back.duration == pm.duration
    assert back.basis == pm.basis
    np.testing.assert_array_equal(back.mean_w, pm.mean_w)
    np.testing.assert_array_equal(back.cov_w, pm.cov_w)
    # Overwriting works, and loads the new content.
    pm2 = random_promp(rng, d=1, n=4)
    pm2.save(str(path))
    assert ProMP.load(str(path)).n_dims == 1
    # No pickle: every field loads with allow_pickle=False.
    with np.load(path, allow_pickle=False) as data:
        assert str(data["format"]) == FORMAT_NAME and int(data["version"]) == FORMAT_VERSION


def _fields(pm: ProMP) -> dict:
    return dict(
        format=np.array(FORMAT_NAME),
        version=np.array(FORMAT_VERSION),
        n_dims=np.array(pm.n_dims),
        duration=np.array(pm.duration),
        basis_centers=pm.basis.centers,
        basis_width=np.array(pm.basis.width),
        mean_w=pm.mean_w,
        cov_w=pm.cov_w,
    )


def test_load_corrupt_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.npz"
    path.write_bytes(b"this is not an archive\x00\x01" * 10)
    with pytest.raises(FileFormatError) as e:
        ProMP.load(path)
    assert e.value.path == path
    # A truncated archive.
    good = tmp_path / "good.npz"
    random_promp(np.random.default_rng(0)).save(good)
    path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(FileFormatError) as e:
        ProMP.load(path)
    assert str(path) in str(e.value)
    # Inconsistent content (a covariance of the wrong size).
    f = _fields(random_promp(np.random.default_rng(0)))
    f["cov_w"] = np.eye(3)
    np.savez(path, **f)
    with pytest.raises(FileFormatError, match="cov_w"):
        ProMP.load(path)


def test_load_wrong_version_or_kind(tmp_path: Path) -> None:
    pm = random_promp(np.random.default_rng(0))
    path = tmp_path / "p.npz"
    f = _fields(pm)
    f["version"] = np.array(FORMAT_VERSION + 1)
    np.savez(path, **f)
    with pytest.raises(FileFormatError, match="version") as e:
        ProMP.load(path)
    assert e.value.path == path
    f = _fields(pm)
    f["format"] = np.array("wbc.something.Else")
    np.savez(path, **f)
    with pytest.raises(FileFormatError, match=re.escape("wbc.something.Else")):
        ProMP.load(path)
    np.save(tmp_path / "array.npy", np.zeros(3))
    with pytest.raises(FileFormatError):
        ProMP.load(tmp_path / "array.npy")


def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match="no such file") as e:
        ProMP.load(tmp_path / "nope.npz")
    assert e.value.path == tmp_path / "nope.npz"


# --------------------------------------------------------------------------- bad input


def _demo(T: int = 20, d: int = 2):
    t = np.linspace(0.0, 1.0, T)
    return t, np.c_[[np.sin(t * (a + 1)) for a in range(d)]].T


def test_fit_rejects_empty_demos() -> None:
    with pytest.raises(InvalidInputError) as e:
        ProMP.fit([])
    assert e.value.param == "demos"
    with pytest.raises(InvalidInputError) as e:
        ProMP.fit(np.zeros((3, 10, 2)))
    assert e.value.param == "demos"


def test_fit_rejects_mismatched_dimensions() -> None:
    with pytest.raises(ShapeError) as e:
        ProMP.fit([_demo(d=2), _demo(d=3)])
    assert e.value.param == "demos[1].positions"


def test_fit_rejects_bad_demos() -> None:
    t, x = _demo()
    with pytest.raises(InvalidInputError) as e:
        ProMP.fit([(t[:1], x[:1])])
    assert e.value.param == "demos[0]"
    t_bad = t.copy()
    t_bad[5] = t_bad[4]
    with pytest.raises(InvalidInputError) as e:
        ProMP.fit([(t, x), (t_bad, x)])
    assert e.value.param == "demos[1].times"
    with pytest.raises(ShapeError) as e:
        ProMP.fit([(t, x[:-1])])
    assert e.value.param == "demos[0].positions"
    with pytest.raises(ShapeError) as e:
        ProMP.fit([(t, x[:, 0])])
    assert e.value.param == "demos[0].positions"
    with pytest.raises(InvalidInputError) as e:
        ProMP.fit([(t, x, x)])
    assert e.value.param == "demos[0]"


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_fit_rejects_non_finite(bad: float) -> None:
    t, x = _demo()
    x = x.copy()
    x[3, 1] = bad
    with pytest.raises(NonFiniteError) as e:
        ProMP.fit([_demo(), (t, x)])
    assert e.value.param == "demos[1].positions"
    t = t.copy()
    t[2] = bad
    with pytest.raises(NonFiniteError) as e:
        ProMP.fit([(t, _demo()[1])])
    assert e.value.param == "demos[0].times"


def test_wrong_shapes_and_times() -> None:
    pm = random_promp(np.random.default_rng(0), d=2, n=5, duration=1.0)
    with pytest.raises(ShapeError) as e:
        pm.mean(np.zeros((2, 2)))
    assert e.value.param == "t"
    with pytest.raises(InvalidInputError, match="duration") as e:
        pm.cov(1.5)
    assert e.value.param == "t"
    with pytest.raises(ShapeError) as e:
        pm.condition(0.5, np.zeros(3))
    assert e.value.param == "position"
    with pytest.raises(ShapeError) as e:
        pm.condition([0.2, 0.5], np.zeros((3, 2)))
    assert e.value.param == "position"
    with pytest.raises(ShapeError) as e:
        pm.condition(0.5, state=np.zeros(2))
    assert e.value.param == "state"
    with pytest.raises(ShapeError) as e:
        pm.condition(0.5, np.zeros(2), cov=np.eye(3))
    assert e.value.param == "cov"
    with pytest.raises(ShapeError) as e:
        ProMP(np.zeros(7), np.eye(10), 1.0, GaussianBasis.uniform(5), 2)
    assert e.value.param == "mean_w"
    with pytest.raises(InvalidInputError) as e:
        pm.marginal(0.5, (3,))
    assert e.value.param == "derivatives"


def test_condition_rejects_non_finite() -> None:
    pm = random_promp(np.random.default_rng(0), d=2, n=5)
    with pytest.raises(NonFiniteError) as e:
        pm.condition(0.5, [np.nan, 0.0])
    assert e.value.param == "position"
    with pytest.raises(NonFiniteError) as e:
        pm.condition(0.5, [0.0, 0.0], cov=[[np.inf, 0], [0, 1]])
    assert e.value.param == "cov"
    with pytest.raises(NonFiniteError) as e:
        pm.mean(np.nan)
    assert e.value.param == "t"


def test_condition_rejects_non_symmetric_cov() -> None:
    pm = random_promp(np.random.default_rng(0), d=2, n=5)
    with pytest.raises(NotPSDError, match="symmetric") as e:
        pm.condition(0.5, [0.0, 0.0], cov=[[1.0, 0.5], [0.0, 1.0]])
    assert e.value.param == "cov"


def test_condition_rejects_indefinite_cov() -> None:
    pm = random_promp(np.random.default_rng(0), d=2, n=5)
    with pytest.raises(NotPSDError, match="semi-definite") as e:
        pm.condition(0.5, [0.0, 0.0], cov=[[1.0, 2.0], [2.0, 1.0]])
    assert e.value.param == "cov"
    with pytest.raises(NotPSDError) as e:
        pm.condition([0.2, 0.5], np.zeros((2, 2)), cov=[np.eye(2), -np.eye(2)])
    assert e.value.param == "cov[1]"
    with pytest.raises(NotPSDError) as e:
        ProMP(np.zeros(5), -np.eye(5), 1.0, GaussianBasis.uniform(5), 1)
    assert e.value.param == "cov_w"


def test_condition_needs_one_observation() -> None:
    pm = random_promp(np.random.default_rng(0), d=2, n=5)
    with pytest.raises(InvalidInputError) as e:
        pm.condition(0.5)
    assert e.value.param == "position"
    with pytest.raises(InvalidInputError) as e:
        pm.condition(0.5, np.zeros(2), state=np.zeros(4))
    assert e.value.param == "position"


def test_sample_rejects_bad_arguments() -> None:
    pm = random_promp(np.random.default_rng(0), d=1, n=5)
    with pytest.raises(InvalidInputError) as e:
        pm.sample(-1)
    assert e.value.param == "n"
    with pytest.raises(InvalidInputError) as e:
        pm.sample(2, rng="seed")
    assert e.value.param == "rng"
