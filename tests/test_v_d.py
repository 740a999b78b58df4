"""Sec. V-D (Table II) reduced: one contact × object combination, fewer demonstrations.

The qualitative result: the left hand touches the table while both hands end within a few
centimetres of their targets (the paper: 2–4 cm). The priority ablation and the stochastic
switch reach the solver."""

from __future__ import annotations

import numpy as np
import pytest

from experiments._common import compose_config
from experiments.v_d import report, run
from experiments.v_d.__main__ import variants
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.robots import get_robot

BOUND_CM = 5.0  # both task errors at the end of the primitives


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """One output folder for the module: the library is learned once."""
    return tmp_path_factory.mktemp("v_d")


def _cfg(tmp_path, *overrides):
    return compose_config(
        "v_d", [f"out={tmp_path}", "demos.n_demos=5", "n_reproductions=2", *overrides]
    )


def test_left_hand_touches_table_and_both_reach(out):
    cfg = _cfg(out, "contact=blue", "object=marker", "solver=qp")
    records = run.run(cfg, quiet=True)
    assert len(records) == 2
    for r in records:
        assert r["failure"] == ""
        assert r["hand_table_contact"], "the left hand never touched the table"
        assert r["left_error_cm"] < BOUND_CM
        assert r["right_error_cm"] < BOUND_CM
    # resume: a second run reads the saved reproductions instead of simulating again
    again = run.run(cfg, quiet=True)
    assert [r["left_error_cm"] for r in again] == [r["left_error_cm"] for r in records]
    # another priority variant is another file, not the saved one
    other = run.rep_path(_cfg(out, "contact=blue", "object=marker", "priorities=equal"), 0)
    assert other != run.rep_path(cfg, 0)


def _problem(cfg, robot, prims, i=0, t=1.0):
    ctrl = run._controller(cfg, robot, *run.build(cfg, prims, i))
    return ctrl.problem(t, robot.q_home, np.zeros(robot.model.nv))


def test_priority_ablation_and_sampling_change_what_the_solver_receives(out):
    robot = get_robot("icub")
    cell = ["contact=green", "object=cake", "dt=0.05"]  # no simulation: a coarse grid
    base = _cfg(out, *cell)
    prims = run.load_library(base, robot)
    t = 1.0
    covs = {}
    for mode in ("learned", "time_average", "equal", "literal"):
        p = _problem(_cfg(out, *cell, f"priorities={mode}"), robot, prims)
        covs[mode] = {term.name: term.target.cov for term in p.tasks}
        prior_cov = p.prior.cov
        if mode == "learned":
            ref_prior, ref_means = prior_cov, {term.name: term.target.mean for term in p.tasks}
        # the prior is never ablated, the means never change
        np.testing.assert_allclose(prior_cov, ref_prior)
        for term in p.tasks:
            np.testing.assert_allclose(term.target.mean, ref_means[term.name])
    left = prims["left_green"]
    from wbc.promp import ProMPController

    ctrl = ProMPController(left, float(base.dt))
    np.testing.assert_allclose(covs["learned"]["left"], ctrl.priority_cov(t))
    np.testing.assert_allclose(covs["literal"]["left"], ctrl.command_cov(t))
    np.testing.assert_allclose(covs["time_average"]["left"], ctrl.priority_series().mean(axis=0))
    np.testing.assert_allclose(covs["equal"]["left"], covs["equal"]["right"])
    np.testing.assert_allclose(covs["equal"]["left"], covs["equal"]["left"][0, 0] * np.eye(3))
    for a, b in (("learned", "time_average"), ("learned", "equal"), ("learned", "literal")):
        assert not np.allclose(covs[a]["left"], covs[b]["left"], rtol=0.1)
    # sampled commands: seeded per reproduction, away from the mean command
    s = _cfg(out, *cell, "stochastic=true")
    m0 = _problem(s, robot, prims, 0).tasks[0].target.mean
    m0_again = _problem(s, robot, prims, 0).tasks[0].target.mean
    m1 = _problem(s, robot, prims, 1).tasks[0].target.mean
    np.testing.assert_array_equal(m0, m0_again)
    assert not np.allclose(m0, m1)
    assert not np.allclose(m0, ref_means["left"])


def test_markdown_counts_cells_above_the_paper():
    rows = [
        {
            "contact": c,
            "object": o,
            "n_reproductions": 1,
            "n_failed": 0,
            "n_touched": 1,
            "n_contact_at_end": 0,
            "other_contacts": [],
            "left_error_cm_mean": report.PAPER[(c, o)][0][0] + d,
            "left_error_cm_std": 0.1,
            "right_error_cm_mean": report.PAPER[(c, o)][1][0] - d,
            "right_error_cm_std": 0.1,
        }
        for (c, o), d in zip(report.PAPER, (0.5, 0.5, -0.5, 0.5, 0.5, 0.5, 0.5, 0.5, -0.5))
    ]
    assert "left 7/9, right 2/9 cells" in report.markdown(rows)


def test_bad_config_is_a_named_error(tmp_path):
    with pytest.raises(UnknownNameError, match="contact"):
        run.run(_cfg(tmp_path, "contact=purple"), quiet=True)
    with pytest.raises(UnknownNameError) as e:
        run.check_config(_cfg(tmp_path, "priorities=greedy"))
    assert e.value.param == "priorities"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(_cfg(tmp_path, "prior_scale=-1"))
    assert e.value.param == "prior_scale"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(_cfg(tmp_path, "stochastic=often"))
    assert e.value.param == "stochastic"
    with pytest.raises(UnknownNameError) as e:
        run.check_config(_cfg(tmp_path, "prior_demos=some"))
    assert e.value.param == "prior_demos"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(_cfg(tmp_path, "robust=maybe"))
    assert e.value.param == "robust"
    with pytest.raises(UnknownNameError):
        variants(["learned", "greedy"], True)
    assert variants(["learned", "equal"], True) == [
        ("learned", False),
        ("equal", False),
        ("learned", True),
    ]


def test_own_prior_takes_each_arm_from_its_own_demonstrations(out):
    """``prior_demos=own``: the left arm's joints move as the left primitive's joint ProMP
    says and the right arm's as the right one's (same phase), and the torso is the Gaussian
    of the two sets of demonstrations together (checked by sampling both primitives)."""
    robot = get_robot("icub")
    prims = run.load_library(_cfg(out), robot)
    left, right = prims["joint_left_red"], prims["joint_right_ball"]
    own = run.own_prior(left, right)
    for z in (0.2, 0.6, 1.0):
        m = own.mean(z * own.duration)[: robot.model.nv]
        c = own.cov(z * own.duration)[: robot.model.nv, : robot.model.nv]
        for pm, ix in ((left, run.LEFT_ARM), (right, run.RIGHT_ARM)):
            np.testing.assert_allclose(m[ix], pm.mean(z * pm.duration)[ix], atol=1e-9)
            cp = pm.cov(z * pm.duration)
            np.testing.assert_allclose(c[np.ix_(ix, ix)], cp[np.ix_(ix, ix)], atol=1e-9)
        # the two arms are independent in the prior
        np.testing.assert_allclose(c[np.ix_(run.LEFT_ARM, run.RIGHT_ARM)], 0.0, atol=1e-12)
    # torso: Monte-Carlo of the union of the two primitives (equal numbers of samples)
    rng = np.random.default_rng(3)
    z, n, N = 0.6, 20000, left.n_basis
    phi = left.psi(z * left.duration, (0,))[0, :N]  # position basis row of one dimension (N,)
    samples = []
    for pm in (left, right):
        w = pm.sample(n, rng=rng)  # (n, d N)
        samples.append(np.stack([w[:, j * N : (j + 1) * N] @ phi for j in run.TORSO], axis=1))
    x = np.concatenate(samples)
    mt = own.mean(z * own.duration)[run.TORSO]
    ct = own.cov(z * own.duration)[np.ix_(run.TORSO, run.TORSO)]
    np.testing.assert_allclose(x.mean(axis=0), mt, atol=0.05 * np.sqrt(np.diag(ct)).max())
    np.testing.assert_allclose(np.cov(x, rowvar=False), ct, rtol=0.1, atol=0.05 * ct.max())
    # reaches the solver: the prior of a run with prior_demos=own is this ProMP's
    cfg = _cfg(out, "contact=red", "object=ball", "prior_demos=own", "dt=0.05")
    prior, tasks = run.build(cfg, prims, 0)
    assert prior.controller.promp.duration == own.duration
    np.testing.assert_array_equal(prior.controller.promp.mean_w, own.mean_w)
    assert all(t.controller.robust for t in tasks)  # the default: robust tracking
    _, plain = run.build(
        _cfg(out, "contact=red", "object=ball", "robust=false", "dt=0.05"), prims, 0
    )
    assert not any(t.controller.robust for t in plain)
