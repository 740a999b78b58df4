"""Priorities that follow the demonstrated accuracy (math.md §3.2, issue 7).

Two 1-D primitives on one point: ``A`` demonstrated precisely (sd 1 mm) at 0.3 s and loosely
(5 cm) at the end, ``B`` the reverse, with different means. The checks: the covariance each
hands to the solver is smaller where its demonstrations are tighter, by a wide margin, whatever
the fitting ridge ``cov_reg``; the literal ``Σ_u / dt`` does not have that property; and the
closed loop (a point mass under the ``bayesian`` combination, robust tracking on) meets each
primitive's mean where that primitive was demonstrated precisely.
"""

from __future__ import annotations

import numpy as np
import pytest

from experiments.priority_models import SLOPE, T_PRECISE, closed_loop, demonstrations
from wbc.errors import InvalidInputError, NotPSDError
from wbc.promp import PRIORITY_ABLATIONS, ProMP, ProMPController, ablate_priorities
from wbc.solvers import Gaussian, Problem, TaskTerm, weight_shares


# The 1-D toy of docs/math.md §3.2 (demonstrations and the point-mass closed loop) is the one
# experiments/priority_models.py measures; the tests check its claims.
def _promps(cov_reg, target="diagonal"):
    rng = np.random.default_rng(0)
    return {
        name: ProMP.fit(demonstrations(name, rng), 15, cov_reg=cov_reg, cov_reg_target=target)
        for name in ("A", "B")
    }


def _controllers(cov_reg, dt=1e-3, **kw):
    return {k: ProMPController(pm, dt, **kw) for k, pm in _promps(cov_reg).items()}


@pytest.mark.parametrize("cov_reg", [1e-2, 1e-4])
def test_tighter_task_weighs_more_whatever_the_ridge(cov_reg) -> None:
    """The demonstrated variance ratio is 2500 at each primitive's precise time; the priority
    of the precise one is at least 100× tighter there (it is about 500×)."""
    c = _controllers(cov_reg)
    for tight, loose in (("A", "B"), ("B", "A")):
        t = min(T_PRECISE[tight], 0.99)
        ratio = float(c[loose].priority_cov(t)[0, 0] / c[tight].priority_cov(t)[0, 0])
        assert ratio > 100.0, (tight, t, ratio)


def test_relative_weights_hardly_depend_on_the_ridge() -> None:
    """Changing cov_reg 100× changes the relative weight of the two tasks by < 2× (issue 7),
    with the default (diagonal) regularisation; the isotropic ridge does not have this."""
    ratios = {}
    for target in ("diagonal", "isotropic"):
        for reg in (1e-2, 1e-4):
            pms = _promps(reg, target)
            c = {k: ProMPController(pm, 1e-3) for k, pm in pms.items()}
            ratios[target, reg] = np.array(
                [c["B"].priority_cov(t)[0, 0] / c["A"].priority_cov(t)[0, 0] for t in (0.3, 0.99)]
            )
    change = ratios["diagonal", 1e-2] / ratios["diagonal", 1e-4]
    assert np.all((change > 0.5) & (change < 2.0)), change
    iso = ratios["isotropic", 1e-2] / ratios["isotropic", 1e-4]
    assert np.max(np.maximum(iso, 1 / iso)) > 3.0, iso  # the ridge sets the weights there


def test_literal_covariance_depends_on_the_ridge() -> None:
    """The literal Eq. 3 ``Σ_u / dt`` with the isotropic ridge gives the loose primitive at
    most a few times the covariance of the precise one at the precise time (at cov_reg 1e-4
    even less: the ordering is inverted), and its ratio moves with the ridge."""
    ratios = []
    for reg in (1e-2, 1e-4):
        pms = _promps(reg, "isotropic")
        c = {k: ProMPController(pm, 1e-3, priority="literal") for k, pm in pms.items()}
        ratios.append(float(c["B"].priority_cov(0.3)[0, 0] / c["A"].priority_cov(0.3)[0, 0]))
    assert max(ratios) < 3.0 and ratios[1] < 1.0, ratios


@pytest.mark.parametrize("cov_reg", [1e-2, 1e-4])
def test_closed_loop_meets_each_primitive_where_it_is_precise(cov_reg) -> None:
    """With the learned priorities and robust tracking the point passes within 1.5 cm of
    A's mean at 0.3 s and of B's mean at the end (they are 3 cm and 10 cm apart there);
    with equal priorities it misses the end by more than 3 cm."""
    c = _controllers(cov_reg, robust=True)
    xs = closed_loop(c)
    err_a = abs(xs[300] - SLOPE["A"] * 0.3)
    err_b = abs(xs[-1] - SLOPE["B"] * 1.0)
    assert err_a < 0.015 and err_b < 0.015, (err_a, err_b)
    eq = dict(zip(c, ablate_priorities(list(c.values()), "equal")))
    xs_eq = closed_loop(eq)
    assert abs(xs_eq[-1] - SLOPE["B"]) > 0.03


def test_weight_shares_follow_the_priorities() -> None:
    """At A's precise time A claims nearly all the weight, at the end B does; the shares of
    the tasks and the prior sum to 1 and equal the information-form fractions."""
    c = _controllers(1e-2)
    prior = Gaussian(np.zeros(1), np.array([[900.0]]))
    for t, winner in ((0.3, "A"), (0.99, "B")):
        tasks = [
            TaskTerm(k, np.ones((1, 1)), np.zeros(1), Gaussian(np.zeros(1), ctrl.priority_cov(t)))
            for k, ctrl in c.items()
        ]
        shares = weight_shares(Problem(prior, tasks))
        assert sum(shares.values()) == pytest.approx(1.0)
        prec = {k: 1.0 / ctrl.priority_cov(t)[0, 0] for k, ctrl in c.items()}
        total = sum(prec.values()) + 1.0 / 900.0
        for k in c:
            assert shares[k] == pytest.approx(prec[k] / total)
        assert shares[winner] > 0.95


def test_ablations() -> None:
    c = list(_controllers(1e-2).values())
    assert ablate_priorities(c, "learned") == c
    avg = ablate_priorities(c, "time_average")
    for orig, new in zip(c, avg):
        assert new.priority == "fixed"
        np.testing.assert_allclose(new.priority_cov(0.1), orig.priority_series().mean(axis=0))
        np.testing.assert_allclose(new.priority_cov(0.9), new.priority_cov(0.1))
        # Only the priority changes: the command mean is the same.
        y = orig.promp.mean(0.4) + 0.01
        np.testing.assert_allclose(new.acceleration(0.4, y).mean, orig.acceleration(0.4, y).mean)
    eq = ablate_priorities(c, "equal")
    np.testing.assert_allclose(eq[0].priority_cov(0.2), eq[1].priority_cov(0.7))
    scale = np.mean([np.trace(x.priority_series(), axis1=1, axis2=2).mean() for x in c])
    np.testing.assert_allclose(eq[0].priority_cov(0.2), [[scale]])
    lit = ablate_priorities(c, "literal")
    np.testing.assert_allclose(lit[0].priority_cov(0.5), c[0].command_cov(0.5))
    assert set(PRIORITY_ABLATIONS) == {"learned", "time_average", "equal", "literal"}
    with pytest.raises(InvalidInputError):
        ablate_priorities(c, "none")


def test_priority_models_and_their_errors() -> None:
    pm = _promps(1e-2)["A"]
    spread = ProMPController(pm, 1e-3)
    cmd = ProMPController(pm, 1e-3, priority="command")
    K, _, cov_u = cmd.gains(0.5)
    S = pm.cov(0.5)
    np.testing.assert_allclose(cmd.priority_cov(0.5), K @ S @ K.T + cov_u / 1e-3, rtol=1e-9)
    gains = ProMPController(pm, 1e-3, priority_gains=(100.0, 20.0))
    K_ref = np.array([[100.0, 20.0]])
    np.testing.assert_allclose(gains.priority_cov(0.5), K_ref @ S @ K_ref.T, rtol=1e-9)
    # Off the grid the same model is computed on demand.
    np.testing.assert_allclose(
        spread.priority_cov(0.50025),
        ProMPController(pm, 1e-3, precompute=False).priority_cov(0.50025),
    )
    np.testing.assert_allclose(spread.priority_series()[500], spread.priority_cov(0.5))
    for bad in ("accuracy", None, True):
        with pytest.raises(InvalidInputError) as err:
            ProMPController(pm, 1e-3, priority=bad)
        assert err.value.param == "priority"
    with pytest.raises(NotPSDError):
        ProMPController(pm, 1e-3, priority=np.zeros((1, 1)))
    for bad in ("no", 1, None):
        with pytest.raises(InvalidInputError) as err:
            ProMPController(pm, 1e-3, robust=bad)
        assert err.value.param == "robust"
    with pytest.raises(InvalidInputError):
        ProMPController(pm, 1e-3, priority_gains=(400.0,))
    with pytest.raises(InvalidInputError):
        ProMPController(pm, 1e-3, rng="seed")


def test_sampled_commands_have_the_command_covariance() -> None:
    """With ``rng`` the mean is drawn from N(K y + k, Σ_u / dt) (Monte Carlo, 4000 draws:
    the sample variance is within 10 % of Σ_u / dt); the covariance handed on stays the
    priority."""
    pm = _promps(1e-2)["A"]
    plain = ProMPController(pm, 1e-3)
    sampled = ProMPController(pm, 1e-3, rng=3)
    y = pm.mean(0.6)
    draws = np.array([sampled.acceleration(0.6, y).mean[0] for _ in range(4000)])
    mean = plain.acceleration(0.6, y).mean[0]
    var = float(plain.command_cov(0.6)[0, 0])
    assert abs(draws.mean() - mean) < 4 * np.sqrt(var / 4000)
    assert draws.var() == pytest.approx(var, rel=0.1)
    np.testing.assert_allclose(sampled.acceleration(0.6, y).cov, plain.acceleration(0.6, y).cov)
