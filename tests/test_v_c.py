"""Sec. V-C in a reduced form: prioritised hand primitives beat per-combination ones; the
priority ablation and the stochastic switch reach the solver; the cells and the report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException
from omegaconf import OmegaConf

from experiments._app import CONF_DIR, Run
from experiments.v_c import EXPERIMENT, run
from experiments.v_c.report import stats
from wbc._io import _plain
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError
from wbc.promp import ProMPController
from wbc.robots import get_robot

TRIAL = ["n_demos=[5]", "n_trials=1", "dt=0.01", "priorities=[learned,equal]"]


def cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="v_c", overrides=list(overrides))


@pytest.fixture(scope="module")
def records():
    """One trial, 5 demonstrations per combination, all nine combinations, the three methods
    and one ablation row."""
    return EXPERIMENT.run_cell(cfg(*TRIAL, "part=trial", "trial=0"), Path("."))["records"]


@pytest.fixture(scope="module")
def small():
    """A reduced demonstration set (3 per combination), the primitives of combination
    (0, 1) and their deterministic controllers."""
    c = cfg("dt=0.01")
    robot = get_robot(run.ROBOT)
    pool = run.demonstrations(c, robot, np.random.default_rng(0), 3)
    prims = run.learn(c, pool)
    keys = [("left_hand", 0), ("right_hand", 1)]
    prims = {
        "joint": prims["joint"],
        "hand": {k: prims["hand"][k] for k in keys},
        "combo_hand": {},
        "combo_joint": {},
    }
    return c, robot, prims, run.controllers(c, prims)


def test_prioritisation_beats_both_per_combination_baselines_at_5_demos(records):
    assert len(records) == 4 * 9 and not any(r["failure"] for r in records)
    rows = {r["row"]: r for r in stats(records)}
    assert set(rows) == {
        "joint_per_combination",
        "task_per_combination",
        "prioritised",
        "prioritised/equal",
    }
    ours = rows["prioritised"]
    for base in ("joint_per_combination", "task_per_combination"):
        assert ours["score_mean"] > rows[base]["score_mean"]
        assert ours["score_median_combination"] > rows[base]["score_median_combination"]
    assert ours["rms_hand_error_m"] < 0.25  # both hands near their true end-points (≈ 0.16)
    for r in records:  # the right hand ends on the +x side, the left on the -x side
        if r["method"] == "prioritised":
            assert r["final"][0][0] < 0 < r["final"][1][0]


def _task_covs(c, robot, ctrls, mode, t):
    prior, tasks = run.build(ctrls, (0, 1), "prioritised", mode)
    ctrl = run._controller(robot, c, prior, tasks)
    problem = ctrl.problem(t, robot.q_home, np.zeros(robot.model.nv))
    return {term.name: term for term in problem.tasks}, problem


def test_priority_ablation_changes_what_the_solver_receives(small):
    c, robot, prims, ctrls = small
    dt = float(c.dt)
    pms = [prims["hand"][("left_hand", 0)], prims["hand"][("right_hand", 1)]]
    fresh = [ProMPController(pm, dt) for pm in pms]
    for t in (0.3, 0.9):
        learned, _ = _task_covs(c, robot, ctrls, "learned", t)
        equal, _ = _task_covs(c, robot, ctrls, "equal", t)
        literal, _ = _task_covs(c, robot, ctrls, "literal", t)
        avg, _ = _task_covs(c, robot, ctrls, "time_average", t)
        for name, ctrl, pm in zip(run.HANDS, fresh, pms):
            np.testing.assert_allclose(learned[name].target.cov, ctrl.priority_cov(t))
            K_ref = np.hstack([400.0 * np.eye(2), 40.0 * np.eye(2)])  # the default model
            np.testing.assert_allclose(
                learned[name].target.cov, K_ref @ pm.cov(t) @ K_ref.T, rtol=1e-8
            )
            np.testing.assert_allclose(literal[name].target.cov, ctrl.command_cov(t))
            np.testing.assert_allclose(
                avg[name].target.cov, ctrl.priority_series().mean(axis=0), rtol=1e-10
            )
            # the means (what is asked) are those of the learned controllers
            np.testing.assert_allclose(equal[name].target.mean, learned[name].target.mean)
        # equal: both hands the same multiple of the identity
        a, b = (equal[h].target.cov for h in run.HANDS)
        np.testing.assert_allclose(a, b)
        np.testing.assert_allclose(a, a[0, 0] * np.eye(2))
    # the learned priority follows the spread: it changes over the motion, the average not
    l1, _ = _task_covs(c, robot, ctrls, "learned", 0.05)
    l2, _ = _task_covs(c, robot, ctrls, "learned", 0.5)
    a1, _ = _task_covs(c, robot, ctrls, "time_average", 0.05)
    a2, _ = _task_covs(c, robot, ctrls, "time_average", 0.5)
    # demonstrated near q_home at the start (sd < 2 cm), loosely at mid-time (sd ≈ 20 cm)
    ratio = np.trace(l2["left_hand"].target.cov) / np.trace(l1["left_hand"].target.cov)
    assert ratio > 20
    np.testing.assert_allclose(a1["left_hand"].target.cov, a2["left_hand"].target.cov)


def test_prior_scale_scales_only_the_prior_priority(small):
    c, robot, prims, ctrls = small
    scaled = run.controllers(cfg("dt=0.01", "prior_scale=4.0"), prims)
    _, p1 = _task_covs(c, robot, ctrls, "learned", 0.5)
    _, p4 = _task_covs(c, robot, scaled, "learned", 0.5)
    np.testing.assert_allclose(p4.prior.cov, 4.0 * p1.prior.cov, rtol=1e-9)
    np.testing.assert_allclose(p4.prior.mean, p1.prior.mean, rtol=1e-9, atol=1e-9)
    for a, b in zip(p1.tasks, p4.tasks):
        np.testing.assert_allclose(a.target.cov, b.target.cov)


def test_stochastic_switch_samples_the_commands_around_the_mean(small):
    """Sampled commands: seeded (same seed, same draw), around the deterministic mean with
    the controller's command covariance (Monte Carlo vs analytic)."""
    c, robot, prims, det_ctrls = small
    t = 0.5
    det, _ = _task_covs(c, robot, det_ctrls, "learned", t)
    rng = np.random.default_rng(3)
    ctrls = run.controllers(c, prims, rng)
    prior, tasks = run.build(ctrls, (0, 1), "prioritised", "learned")
    ctrl = run._controller(robot, c, prior, tasks)
    draws = []
    for _ in range(1500):
        p = ctrl.problem(t, robot.q_home, np.zeros(robot.model.nv))
        draws.append(p.tasks[0].target.mean)
        np.testing.assert_allclose(p.tasks[0].target.cov, det["left_hand"].target.cov)
    draws = np.array(draws)
    cov_u = tasks[0].controller.command_cov(t)
    se = np.sqrt(np.diag(cov_u) / len(draws))
    assert np.all(np.abs(draws.mean(axis=0) - det["left_hand"].target.mean) < 5 * se)
    np.testing.assert_allclose(np.cov(draws.T), cov_u, rtol=0.15, atol=0.05 * np.abs(cov_u).max())
    r1 = run._rng(cfg("stochastic=true"), 1, 2)
    r2 = run._rng(cfg("stochastic=true"), 1, 2)
    assert r1.standard_normal() == r2.standard_normal()
    assert run._rng(cfg(), 1, 2) is None


def test_demonstrations_reach_noisy_end_points():
    c = cfg()
    robot = get_robot("planar_two_arm")
    pool = run.demonstrations(c, robot, np.random.default_rng(0), 2)
    assert set(pool) == set(run.combinations(c)) and len(pool) == 9
    tg = run.targets(c)
    for (i, j), ds in pool.items():
        for d in ds:
            assert np.linalg.norm(d["left_hand"][-1] - tg["left_hand"][i]) < 0.5
            assert np.linalg.norm(d["right_hand"][-1] - tg["right_hand"][j]) < 0.5
            np.testing.assert_allclose(d["q"][0], robot.q_home, atol=1e-4)


def test_cells_are_the_trace_and_every_trial():
    cells = EXPERIMENT.cells(cfg("n_trials=3"), [])
    assert cells == [["part=trace", "trial=0"]] + [["part=trial", f"trial={k}"] for k in range(3)]


def test_report_keeps_every_group_of_runs(records, tmp_path):
    """The trial's run, and the same records under a ``stochastic=true`` config: two
    groups, each with its own rows (none merged, none dropped); stats over the trial."""
    conf = OmegaConf.to_container(cfg(*TRIAL, "part=trial", "trial=0"), resolve=True)
    rec = json.loads(json.dumps(_plain({"part": "trial", "trial": 0, "records": records})))
    runs = [
        Run(conf, rec, ("part=trial", "trial=0"), Path("a"), 0.0),
        Run({**conf, "stochastic": True}, rec, ("part=trial", "trial=0"), Path("b"), 0.0),
    ]
    paths = EXPERIMENT.report(cfg(*TRIAL), runs, tmp_path)
    assert {p.name for p in paths} == {"summary.json", "v_c.md", "fig7.png"}  # no trace run
    lines = (tmp_path / "v_c.md").read_text().splitlines()
    assert sum(line.startswith("| bayesian, stochastic=False | 5 |") for line in lines) == 4
    assert sum(line.startswith("| bayesian, stochastic=True | 5 |") for line in lines) == 4
    summary = json.loads((tmp_path / "summary.json").read_text())
    rows = {r["row"]: r for r in summary["groups"][0]["rows"]}
    mine = [r["score"] for r in records if r["row"] == "prioritised"]
    assert rows["prioritised"]["score_mean"] == pytest.approx(np.mean(mine))
    assert rows["prioritised"]["n_trials"] == 1


def test_malformed_config():
    with pytest.raises(InvalidInputError) as e:
        run.check(cfg("n_demos=[1]"))
    assert e.value.param == "n_demos"
    with pytest.raises(ShapeError) as e:
        run.check(cfg("targets.left=[[1.0,2.0,3.0]]"))
    assert e.value.param == "targets.left"
    with pytest.raises(UnknownNameError) as e:
        run.check(cfg("solver.name=simplex"))
    assert e.value.param == "solver.name"
    with pytest.raises(InvalidInputError) as e:
        run.check(cfg("n_trials=0"))
    assert e.value.param == "n_trials"
    for bad in ("priorities=[learned,greedy]", "priorities=[]", "priorities=[equal,equal]"):
        with pytest.raises(InvalidInputError) as e:
            run.check(cfg(bad))
        assert e.value.param == "priorities"
    with pytest.raises(InvalidInputError) as e:
        run.check(cfg("prior_scale=0"))
    assert e.value.param == "prior_scale"
    with pytest.raises(InvalidInputError) as e:
        run.check(cfg("trace.combination=[3,0]"))
    assert e.value.param == "trace.combination"
    with pytest.raises(UnknownNameError) as e:
        run.check(cfg("part=both"))
    assert e.value.param == "part"
    # a value of the wrong type is the schema's error, naming the key
    with pytest.raises(HydraException) as e:
        cfg("stochastic=maybe")
    assert "stochastic" in str(e.value) and "bool" in str(e.value.__cause__)
