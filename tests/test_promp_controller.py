"""Tests of wbc.promp.ProMPController: the closed loop reproduces the ProMP (Monte Carlo and
exact moment propagation), the dt → 0 limit, robust tracking, time handling, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.errors import InvalidInputError, NonFiniteError, NotPSDError, ShapeError
from wbc.promp import Gains, GaussianBasis, ProMP, ProMPController
from wbc.promp.lasa import load_shape


def synthetic_promp(d: int = 1, n: int = 15, duration: float = 1.0, seed: int = 0) -> ProMP:
    """A smooth mean and a full-rank, correlated weight covariance."""
    rng = np.random.default_rng(seed)
    mean_w = np.concatenate([np.sin(np.linspace(0, 3, n) + a) for a in range(d)])
    A = rng.standard_normal((d * n, d * n)) * 0.3
    cov_w = A @ A.T / n + 0.01 * np.eye(d * n)
    return ProMP(mean_w, cov_w, duration, GaussianBasis.uniform(n), d)


def psd_factor(S: np.ndarray) -> np.ndarray:
    lam, vec = np.linalg.eigh(S)
    return vec * np.sqrt(np.clip(lam, 0.0, None))


def zoh(d: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of the double integrator with the command held over a step."""
    I, Z = np.eye(d), np.zeros((d, d))
    return np.block([[I, dt * I], [Z, I]]), np.vstack([0.5 * dt**2 * I, dt * I])


def monte_carlo(ctrl: ProMPController, n: int, seed: int, n_checks: int = 30):
    """Roll out the double integrator under the controller, vectorised over ``n`` rollouts.

    The initial state is drawn from N(μ_0, Σ_0); each step the command is
    ``u = K_t y + k_t + ε_u``, ``ε_u ~ N(0, Σ_u / dt)``, held over the step (exact discrete
    double integrator). Returns the check times and the sample means and covariances there.
    """
    pm, dt = ctrl.promp, ctrl.dt
    d = pm.n_dims
    rng = np.random.default_rng(seed)
    n_steps = int(np.floor(pm.duration / dt + 1e-9))
    checks = set(np.linspace(0, n_steps, n_checks + 1).round().astype(int)[1:])
    Y = pm.sample_trajectories(n, 0.0, rng)  # (n, 2d)
    times, means, covs = [], [], []
    for j in range(n_steps):
        t = j * dt
        cov = ctrl.command_cov(t)  # Σ_u / dt, the same for every state
        U = ctrl.mean_acceleration(t, Y)  # (n, d)
        U = U + rng.standard_normal((n, d)) @ psd_factor(cov).T
        Y[:, :d] += dt * Y[:, d:] + 0.5 * dt**2 * U
        Y[:, d:] += dt * U
        if j + 1 in checks:
            times.append((j + 1) * dt)
            means.append(Y.mean(axis=0))
            covs.append(np.cov(Y, rowvar=False))
    return np.array(times), np.array(means), np.array(covs)


def propagate(ctrl: ProMPController):
    """Exact mean and covariance of the same discrete closed loop (no sampling error)."""
    pm, dt = ctrl.promp, ctrl.dt
    Ad, Bd = zoh(pm.n_dims, dt)
    mu, S = pm.mean(0.0), pm.cov(0.0)
    n_steps = int(np.floor(pm.duration / dt + 1e-9))
    means, covs = [], []
    for j in range(n_steps):
        K, k, cov_u = ctrl.gains(j * dt)
        F = Ad + Bd @ K
        mu = F @ mu + Bd @ k
        S = F @ S @ F.T + Bd @ (cov_u / dt) @ Bd.T
        means.append(mu)
        covs.append(S)
    return np.arange(1, n_steps + 1) * dt, np.array(means), np.array(covs)


def errors(pm: ProMP, t, means, covs) -> tuple[float, float]:
    """Largest mean error in ProMP standard deviations, and largest relative error of a
    standard deviation, over all times and state components."""
    sd = np.sqrt(np.diagonal(pm.cov(t), axis1=1, axis2=2))
    sd_hat = np.sqrt(np.diagonal(covs, axis1=1, axis2=2))
    return float(np.max(np.abs(means - pm.mean(t)) / sd)), float(np.max(np.abs(sd_hat / sd - 1)))


def whitened_error(pm: ProMP, t, covs) -> float:
    """Largest |sqrt(eig(Σ_t^-1/2 Σ̂ Σ_t^-1/2)) − 1|: the covariance error in every direction,
    correlations included."""
    worst = 0.0
    for S_ref, S in zip(pm.cov(t), covs):
        L = np.linalg.cholesky(S_ref)
        W = np.linalg.solve(L, np.linalg.solve(L, S).T)
        worst = max(worst, float(np.max(np.abs(np.sqrt(np.linalg.eigvalsh(W)) - 1))))
    return worst


# --------------------------------------------------------------------------- reproduction


def test_monte_carlo_reproduces_the_promp() -> None:
    """20000 rollouts at dt = 1e-3 over 1 s. Tolerance: the discretisation bias at this dt is
    1.2 % (test_moment_error_is_linear_in_dt) and the sampling error of a standard deviation
    is 1/sqrt(2n) = 0.5 %, of a mean 1/sqrt(n) = 0.7 % of a standard deviation; over 30 times ×
    2 components the largest sampling error is about 3 of those. 4 % leaves room for both and
    fails for any wrong factor in the gains (e.g. Σ_u instead of Σ_u / dt: 100 % error)."""
    pm = synthetic_promp()
    ctrl = ProMPController(pm, 1e-3)
    t, means, covs = monte_carlo(ctrl, n=20000, seed=1)
    assert t[-1] == pytest.approx(pm.duration)
    err_mean, err_sd = errors(pm, t, means, covs)
    assert err_mean < 0.04
    assert err_sd < 0.04
    assert whitened_error(pm, t, covs) < 0.05


def test_monte_carlo_reproduces_a_lasa_promp() -> None:
    """The same check on real demonstrations (LASA "Angle", d = 2, 7 demos, about 3 s) at
    dt = 1e-3 with 10000 rollouts. The discretisation bias is larger than for the synthetic
    primitive (2.2 % for the mean and the standard deviations, 2.5 % in the worst direction:
    the fitted covariance has rank 6 + a ridge, which makes the gains stiffer); sampling
    errors are 1 % (mean) and 0.7 % (sd) of a standard deviation, about 3.5 times that at the
    worst of 30 × 4 checks. Tolerances: 6 %, 6 %, 8 % (whitened, 4 directions)."""
    pm = ProMP.fit(load_shape("Angle"), n_basis=20)
    assert pm.n_dims == 2
    ctrl = ProMPController(pm, 1e-3)
    t, means, covs = monte_carlo(ctrl, n=10000, seed=2)
    err_mean, err_sd = errors(pm, t, means, covs)
    assert err_mean < 0.06
    assert err_sd < 0.06
    assert whitened_error(pm, t, covs) < 0.08


def test_moment_error_is_linear_in_dt() -> None:
    """Exact moment propagation of the discrete closed loop: about 1 % error at dt = 1e-3
    (math.md: 1–2 %), halving with dt."""
    pm = synthetic_promp()
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        t, means, covs = propagate(ProMPController(pm, dt))
        errs.append(max(*errors(pm, t, means, covs), whitened_error(pm, t[::20], covs[::20])))
    assert errs[-1] < 0.015
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), ratios


@pytest.mark.parametrize("d", [2, 3])
def test_reproduction_in_several_dimensions(d: int) -> None:
    """Any d: correlated dimensions, moments propagated exactly at dt = 1e-3."""
    pm = synthetic_promp(d=d, n=10, duration=1.3, seed=d)
    t, means, covs = propagate(ProMPController(pm, 1e-3))
    err_mean, err_sd = errors(pm, t, means, covs)
    assert err_mean < 0.02 and err_sd < 0.02
    assert whitened_error(pm, t[::25], covs[::25]) < 0.03


def test_gains_tend_to_the_conditional_of_the_acceleration() -> None:
    """dt → 0: K_t → Φ'' Σ_w Ψᵀ Σ_t⁻¹, Σ_u / dt → Cov(xdd | y), k_t → E[xdd] − K μ_t; the
    error shrinks linearly with dt."""
    pm = synthetic_promp(d=2, n=10, duration=1.3, seed=4)
    t = 0.41
    m, C = pm.marginal(t, (0, 1, 2))  # joint of [x; xd; xdd], (6,), (6, 6)
    Syy, Say, Saa = C[:4, :4], C[4:, :4], C[4:, 4:]
    K_inf = np.linalg.solve(Syy, Say.T).T  # (2, 4)
    cov_inf = Saa - K_inf @ Say.T
    k_inf = m[4:] - K_inf @ m[:4]
    errs = []
    for dt in (1e-2, 1e-3, 1e-4):
        K, k, cov_u = ProMPController(pm, dt, precompute=False).gains(t)
        errs.append(
            [
                np.abs(K - K_inf).max() / np.abs(K_inf).max(),
                np.abs(cov_u / dt - cov_inf).max() / np.abs(cov_inf).max(),
                np.abs(k - k_inf).max() / np.abs(k_inf).max(),
            ]
        )
    errs = np.array(errs)  # (3 dt, 3 quantities)
    assert np.all(errs[-1] < 5e-3), errs
    assert np.all(errs[:-1] / errs[1:] > 5), errs  # ≈ 10 per decade: linear in dt


def test_gains_match_the_formulas_of_math_md() -> None:
    """A second implementation: math.md §3 written out literally with explicit matrices."""
    pm = synthetic_promp(d=2, n=10, duration=1.3, seed=5)
    d, dt = 2, 1e-2
    ctrl = ProMPController(pm, dt)
    I, Z = np.eye(d), np.zeros((d, d))
    A = np.block([[Z, I], [Z, Z]])
    B = np.vstack([Z, I])
    Bp = np.hstack([Z, I])
    Sw, mw = pm.cov_w, pm.mean_w
    for t in (0.0, 0.2, 0.77, 1.25):
        P, Pn, Pd = pm.psi(t), pm.psi(t + dt), pm.psi(t, (1, 2))
        S, Sn = P @ Sw @ P.T, Pn @ Sw @ Pn.T
        C = P @ Sw @ Pn.T
        Ss = (Sn - C.T @ np.linalg.inv(S) @ C) / dt
        Ss = 0.5 * (Ss + Ss.T)
        K = Bp @ (Pd @ Sw @ P.T - A @ S - 0.5 * Ss) @ np.linalg.inv(S)
        k = Bp @ (Pd @ mw - (A + B @ K) @ (P @ mw))
        cov_u = Bp @ Ss @ Bp.T
        got = ctrl.gains(t)
        # The textbook Σ_s cancels two O(1) terms to an O(dt²) one: compare at its precision.
        np.testing.assert_allclose(got.K, K, rtol=1e-6, atol=1e-6 * np.abs(K).max())
        np.testing.assert_allclose(got.k, k, rtol=1e-6, atol=1e-6 * np.abs(k).max())
        np.testing.assert_allclose(got.cov_u, cov_u, rtol=1e-5, atol=1e-5 * np.abs(cov_u).max())


def test_acceleration_is_a_solvers_gaussian() -> None:
    from wbc.solvers import Gaussian

    pm = synthetic_promp(d=2, n=8)
    ctrl = ProMPController(pm, 2e-3)
    y = pm.mean(0.3) + 0.1
    g = ctrl.acceleration(0.3, y)
    assert isinstance(g, Gaussian)
    K, k, cov_u = ctrl.gains(0.3)
    np.testing.assert_allclose(g.mean, K @ y + k)
    # The covariance is the priority: by default K_ref Σ_t K_refᵀ, K_ref = [400 I, 40 I].
    K_ref = np.hstack([400.0 * np.eye(2), 40.0 * np.eye(2)])
    np.testing.assert_allclose(g.cov, K_ref @ pm.cov(0.3) @ K_ref.T, rtol=1e-9)
    np.testing.assert_allclose(ctrl.command_cov(0.3), cov_u / 2e-3)
    literal = ProMPController(pm, 2e-3, priority="literal").acceleration(0.3, y)
    np.testing.assert_allclose(literal.cov, cov_u / 2e-3)
    np.testing.assert_allclose(literal.mean, g.mean)
    assert g.mean.shape == (2,) and g.cov.shape == (2, 2)
    assert np.linalg.eigvalsh(g.cov)[0] > 0
    # Feed-forward plus feedback (math.md): u = xdd_demo(t) + K (y − μ_t).
    acc = pm.marginal(0.3, (2,))[0]
    np.testing.assert_allclose(g.mean, acc + K @ (y - pm.mean(0.3)), atol=1e-9)
    # Batches of states.
    Y = np.stack([y, y - 0.2])
    np.testing.assert_allclose(ctrl.mean_acceleration(0.3, Y)[0], g.mean)


def test_precomputed_gains_equal_computed_ones_and_time_clamping() -> None:
    pm = synthetic_promp(d=1, n=8, duration=1.0)
    dt = 0.01
    fast = ProMPController(pm, dt)
    slow = ProMPController(pm, dt, precompute=False)
    assert fast.grid.shape == (101,)
    for t in (0.0, 0.37, 0.5, 0.99, 1.0):
        for a, b in zip(fast.gains(t), slow.gains(t)):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    assert isinstance(fast.gains(0.5), Gains)
    # Off the grid: computed at that time, between its neighbours.
    K_mid = fast.gains(0.505).K
    assert not np.allclose(K_mid, fast.gains(0.5).K)
    # The last steps use the pair (T − dt, T); after the end the gains are held.
    for a, b in zip(fast.gains(1.0), fast.gains(0.99)):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(fast.gains(3.0), fast.gains(1.0)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InvalidInputError) as e:
        fast.gains(-0.1)
    assert e.value.param == "t"


# --------------------------------------------------------------------------- robust tracking


def offset_promp() -> ProMP:
    """Demonstrations that differ mostly by a constant offset (std 1): the plain controller
    keeps an initial offset for the whole movement, since shifted copies are what the ProMP
    has seen."""
    n = 12
    mean_w = np.sin(np.linspace(0, 4, n))
    cov_w = np.ones((n, n)) + 1e-3 * np.eye(n)
    return ProMP(mean_w, cov_w, 1.0, GaussianBasis.uniform(n), 1)


def deterministic_rollout(ctrl: ProMPController, y0: np.ndarray) -> np.ndarray:
    pm, dt = ctrl.promp, ctrl.dt
    Ad, Bd = zoh(pm.n_dims, dt)
    y = y0.copy()
    out = [y.copy()]
    for j in range(int(np.floor(pm.duration / dt + 1e-9))):
        y = Ad @ y + Bd @ ctrl.mean_acceleration(j * dt, y)
        out.append(y.copy())
    return np.array(out)  # (n_steps + 1, 2d)


def test_robust_equals_plain_inside_the_distribution() -> None:
    pm = offset_promp()
    plain = ProMPController(pm, 1e-3)
    robust = ProMPController(pm, 1e-3, robust=True)
    rng = np.random.default_rng(3)
    for t in (0.0, 0.3, 0.8):
        Y = pm.sample_trajectories(200, t, rng)  # (200, 2) states from the ProMP
        e = Y - pm.mean(t)
        m2 = np.einsum("ni,ij,nj->n", e, np.linalg.inv(pm.cov(t)), e)
        mask = m2 <= 2 * pm.n_dims  # within the mean squared distance of χ²(2d)
        inside, e = Y[mask], e[mask]
        gam = robust.gamma(t, inside)
        assert np.all(gam > 0.999)
        u_p, u_r = plain.mean_acceleration(t, inside), robust.mean_acceleration(t, inside)
        # Exactly u_r − u_p = (1 − γ)(K_SC (μ − y) − K (y − μ)).
        K = plain.gains(t).K
        bound = (1 - gam) * (np.abs(e @ robust.K_sc.T) + np.abs(e @ K.T))[:, 0]
        assert np.all(np.abs(u_r - u_p)[:, 0] <= bound + 1e-9)
        assert robust.gamma(t, pm.mean(t)) == pytest.approx(1 - 1e-4, rel=1e-9)
    # The covariance is the plain one.
    np.testing.assert_allclose(
        robust.acceleration(0.3, pm.mean(0.3)).cov, plain.acceleration(0.3, pm.mean(0.3)).cov
    )


def test_robust_pulls_back_from_far_outside() -> None:
    pm = offset_promp()
    plain = ProMPController(pm, 1e-3)
    robust = ProMPController(pm, 1e-3, robust=True)
    sd0 = np.sqrt(pm.cov(0.0)[0, 0])
    y0 = pm.mean(0.0) + np.array([30 * sd0, 0.0])  # 30 standard deviations off
    traj_p = deterministic_rollout(plain, y0)
    traj_r = deterministic_rollout(robust, y0)
    t = np.arange(traj_p.shape[0]) * 1e-3
    sd = np.sqrt(pm.cov(t)[:, 0, 0])
    err_p = np.abs(traj_p[:, 0] - pm.mean(t)[:, 0]) / sd
    err_r = np.abs(traj_r[:, 0] - pm.mean(t)[:, 0]) / sd
    # Plain: the time-varying gains treat the offset as a shifted demonstration and keep it.
    assert err_p[-1] > 25
    # Robust: K_SC (10 rad/s, critically damped) pulls the state back into the distribution
    # (past the χ²(2) 0.99 region, Mahalanobis distance ≈ 3, within the first half second).
    assert err_r[t >= 0.5].max() < 3
    assert err_r[-1] < 1


def test_gamma_follows_the_documented_parameters() -> None:
    from scipy.stats import chi2

    pm = offset_promp()
    ctrl = ProMPController(pm, 1e-3, robust=True)
    t = 0.4
    mu, S = pm.mean(t), pm.cov(t)
    q = chi2.ppf(0.99, 2)
    # A state at squared Mahalanobis distance q: γ = 0.5.
    v = np.linalg.cholesky(S) @ np.array([1.0, 0.0])
    assert ctrl.gamma(t, mu + np.sqrt(q) * v) == pytest.approx(0.5, abs=1e-6)
    # User α, β: the paper's Eq. 11 with the full log-density.
    ctrl2 = ProMPController(pm, 1e-3, robust=True, alpha=-2.0, beta=3.0)
    y = mu + 2.0 * v
    logp = -0.5 * (4.0 + np.log(np.linalg.det(2 * np.pi * S)))
    assert ctrl2.gamma(t, y) == pytest.approx(1 / (1 + np.exp(-(logp / 3.0 + 2.0))), rel=1e-9)


# --------------------------------------------------------------------------- bad input


def test_controller_rejects_bad_input() -> None:
    pm = synthetic_promp(d=2, n=8)
    with pytest.raises(InvalidInputError) as e:
        ProMPController(pm, 0.0)
    assert e.value.param == "dt"
    with pytest.raises(InvalidInputError) as e:
        ProMPController(pm, 2.0)
    assert e.value.param == "dt"
    with pytest.raises(InvalidInputError) as e:
        ProMPController("pm", 0.01)
    assert e.value.param == "promp"
    with pytest.raises(ShapeError) as e:
        ProMPController(pm, 0.01, robust=True, K_sc=np.eye(2))
    assert e.value.param == "K_sc"
    with pytest.raises(InvalidInputError) as e:
        ProMPController(pm, 0.01, robust=True, beta=-1.0)
    assert e.value.param == "beta"
    ctrl = ProMPController(pm, 0.01)
    with pytest.raises(ShapeError) as e:
        ctrl.acceleration(0.1, np.zeros(3))
    assert e.value.param == "y"
    with pytest.raises(ShapeError) as e:
        ctrl.mean_acceleration(0.1, np.zeros((5, 3)))
    assert e.value.param == "y"
    with pytest.raises(NonFiniteError) as e:
        ctrl.acceleration(0.1, [0.0, np.nan, 0.0, 0.0])
    assert e.value.param == "y"
    with pytest.raises(ShapeError) as e:
        ctrl.gains([0.1, 0.2])
    assert e.value.param == "t"


def test_controller_rejects_singular_state_covariance() -> None:
    """A ProMP conditioned exactly on a position has Σ_t singular there: a typed error, not
    garbage gains."""
    pm = synthetic_promp(d=1, n=8)
    exact = pm.condition(0.5, [0.3])
    with pytest.raises(NotPSDError) as e:
        ProMPController(exact, 0.01)
    assert e.value.param == "promp"
    ProMPController(pm.condition(0.5, [0.3], cov=[[1e-6]]), 0.01)  # a small cov is fine


def test_library_rollout_matches_exact_moment_propagation() -> None:
    """wbc.promp.rollout against the exact moments of the same discrete loop: 4000 rollouts,
    sampling error of a mean ≈ 1.6 % and of a standard deviation ≈ 1.1 % of a standard
    deviation; 6 % at the worst of the checked times."""
    from wbc.promp import rollout

    pm = synthetic_promp(d=2, n=10, duration=1.0, seed=6)
    ctrl = ProMPController(pm, 2e-3)
    times, Y = rollout(ctrl, 4000, np.random.default_rng(3))
    t_ex, means, covs = propagate(ctrl)
    assert Y.shape == (4000, times.shape[0], 4)
    np.testing.assert_allclose(times[1:], t_ex)
    idx = np.arange(24, t_ex.shape[0], 25)
    sd = np.sqrt(np.diagonal(covs[idx], axis1=1, axis2=2))  # (k, 4)
    mean_err = np.abs(Y[:, idx + 1].mean(axis=0) - means[idx]) / sd
    sd_err = np.abs(Y[:, idx + 1].std(axis=0) / sd - 1.0)
    assert mean_err.max() < 0.06 and sd_err.max() < 0.06
    # without noise and from the mean, the loop follows the ProMP mean (no spread)
    _, Y0 = rollout(ctrl, 2, y0=pm.mean(0.0), noise=False)
    np.testing.assert_allclose(Y0[0], Y0[1])
    assert np.abs(Y0[0, idx + 1] - means[idx]).max() < 1e-6 * (1 + np.abs(means).max())
