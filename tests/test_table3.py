"""Table III end to end in a reduced form: the qualitative result it exists to show."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from omegaconf import OmegaConf

from experiments._common import compose_config
from experiments.table3 import library, mismatch, report, run, scene
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.promp import ProMPController
from wbc.robots import get_robot

SMALL = ("primitive=bottle", "library.n_demos=6")


def cfg(tmp_path, *overrides):
    return compose_config("table3", [f"out={tmp_path}", "n_reproductions=1", *overrides])


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """One reproduction of the bottle primitive per method (library of 6 demonstrations);
    damped at two λ on the tuning seed 1 and at one on the scored seed 0."""
    out = tmp_path_factory.mktemp("table3")
    runs = {}
    for ov in (
        ["adapt=false"],
        ["solver=bayesian"],
        ["solver=qp"],
        ["solver=nullspace"],
        ["solver=damped", "solver.options.lam=1e-4"],
        ["solver=damped", "solver.options.lam=1e-4", "seed=1"],
        ["solver=damped", "solver.options.lam=100", "seed=1"],
        ["solver=bayesian", "mismatch.enabled=true"],
        ["solver=bayesian", "stochastic=true"],
        ["solver=bayesian", "priority=equal"],
    ):
        c = cfg(out, *SMALL, *ov)
        runs[("bottle", run.run_key(c))] = run.run(c, quiet=True)
    return out, runs


def _by(runs, **want):
    want = {"sampled": False, "priority": "learned", **want}
    for recs in runs.values():
        v = report.variant(recs)
        if all(v.get(k) == x for k, x in want.items()):
            return recs[0]
    raise KeyError(want)


def test_prioritised_avoidance_primitive_adapts_the_library(results):
    _, runs = results
    by = {m: _by(runs, method=m, mismatch=False, seed=0) for m in report.METHODS}
    assert by["before"]["contact"] is True  # the library primitive alone hits the wall
    for method in ("bayesian", "qp"):  # combined with the avoidance primitive: no contact,
        assert by[method]["contact"] is False  # and on target
        assert by[method]["final_error_cm"] < 1.0
    np.testing.assert_allclose(
        by["qp"]["final_error_cm"], by["bayesian"]["final_error_cm"], atol=1e-3
    )  # same objective, no limits: the same motion
    # fixed priorities cannot do it: both standard approaches end far from the target
    assert by["damped"]["final_error_cm"] > 2.0
    assert by["nullspace"]["final_error_cm"] > 2.0
    # equal priorities for the two ProMP tasks (same controllers otherwise): far worse
    equal = _by(runs, method="bayesian", priority="equal")
    assert equal["final_error_cm"] > 5 * by["bayesian"]["final_error_cm"]


def test_sampled_reproduction_differs_and_still_adapts(results):
    _, runs = results
    det = _by(runs, method="bayesian", mismatch=False, seed=0)
    smp = _by(runs, method="bayesian", sampled=True)
    np.testing.assert_array_equal(smp["object"], det["object"])
    assert smp["contact"] is False and smp["final_error_cm"] < 1.5
    assert np.max(np.abs(np.subtract(smp["final_position"], det["final_position"]))) > 1e-6


def _controllers(tmp_path, *overrides, i=0):
    robot = get_robot("panda")
    c = cfg(tmp_path, *SMALL, *overrides)
    prims = run.load_library(c, robot)
    _, _, lib = run.conditioned_library(c, prims, i)
    return c, robot, prims, lib


def test_priority_ablation_changes_the_covariances_handed_to_the_solver(tmp_path):
    """The covariances in the solver's problem, per ablation, against what each ablation
    means, computed here from the plain ProMP controllers of the two primitives."""
    c, robot, prims, lib = _controllers(tmp_path)
    plain = {
        "library": ProMPController(lib, float(c.dt)),
        "avoidance": ProMPController(prims[library.AVOIDANCE], float(c.dt)),
    }
    times = (0.3, 0.95, 1.5, 1.85)
    q, qd = robot.q_home, np.zeros(7)

    def handed(priority):
        ctrl = run.build_controller(
            OmegaConf.merge(c, {"priority": priority}), robot, prims, lib, 0
        )
        out = {}
        for t in times:
            for term in ctrl.problem(t, q, qd).tasks:
                out.setdefault(term.name, []).append(term.target.cov)
        return {n: np.array(v) for n, v in out.items()}

    learned = handed("learned")
    for n, ctrl in plain.items():  # the learned priority is the controller's own
        want = np.array([ctrl.priority_cov(t) for t in times])
        np.testing.assert_allclose(learned[n], want, rtol=1e-10)
        assert np.ptp(learned[n][:, 2, 2]) > 0.5 * learned[n][:, 2, 2].max()  # time-varying
    # the learned ordering follows the demonstrated spread in z: the tighter task weighs more
    checked = 0
    for k, t in enumerate(times):
        sd = {
            n: np.sqrt(ctrl.promp.marginal(np.array([t]), (0,))[1][0, 2, 2])
            for n, ctrl in plain.items()
        }
        tighter = min(sd, key=sd.get)
        looser = max(sd, key=sd.get)
        if sd[looser] > 2 * sd[tighter]:
            assert learned[tighter][k, 2, 2] < learned[looser][k, 2, 2]
            checked += 1
    assert checked >= 2  # at the wall the avoidance task, at the end the library
    avg = handed("time_average")
    for n, ctrl in plain.items():  # constant: the time average of the learned series
        want = ctrl.priority_series().mean(axis=0)
        for cov in avg[n]:
            np.testing.assert_allclose(cov, want, rtol=1e-10)
    equal = handed("equal")
    scale = np.mean(
        [np.trace(ct.priority_series(), axis1=1, axis2=2).mean() / 3 for ct in plain.values()]
    )
    for n in plain:  # the same c I for both tasks at every time
        for cov in equal[n]:
            np.testing.assert_allclose(cov, scale * np.eye(3), rtol=1e-10)
    literal = handed("literal")
    for n, ctrl in plain.items():  # Σ_u/dt, the command noise of Eq. 3
        want = np.array([ctrl.command_cov(t) for t in times])
        np.testing.assert_allclose(literal[n], want, rtol=1e-10)
        assert not np.allclose(literal[n], learned[n], rtol=0.1)


def test_stochastic_switch_samples_seeded_commands(tmp_path):
    """``stochastic``: each task controller gets its own generator seeded from (seed, i):
    the same reproduction draws the same commands, another draws others, the covariance
    handed on is the deterministic one, and the draws average to the mean command."""
    c, _, prims, lib = _controllers(tmp_path, "stochastic=true")
    det = run.task_controllers(OmegaConf.merge(c, {"stochastic": False}), prims, lib, 0)
    a = run.task_controllers(c, prims, lib, 0)
    b = run.task_controllers(c, prims, lib, 0)
    other = run.task_controllers(c, prims, lib, 1)
    t = 0.95
    y = np.concatenate([lib.marginal(np.array([t]), (0, 1))[0][0]])
    for n in ("library", "avoidance"):
        assert det[n].rng is None and a[n].rng is not None
        ua, ub, uo = (x[n].acceleration(t, y).mean for x in (a, b, other))
        np.testing.assert_array_equal(ua, ub)
        assert not np.allclose(ua, uo)
        np.testing.assert_array_equal(a[n].acceleration(t, y).cov, det[n].acceleration(t, y).cov)
        draws = np.array([a[n].acceleration(t, y).mean for _ in range(4000)])
        mean = det[n].acceleration(t, y).mean
        sd = np.sqrt(np.diag(a[n].command_cov(t)))
        assert np.all(np.abs(draws.mean(axis=0) - mean) < 5 * sd / np.sqrt(4000))
        np.testing.assert_allclose(draws.std(axis=0), sd, rtol=0.08)
    assert not np.allclose(
        a["library"].acceleration(t, y).mean - det["library"].acceleration(t, y).mean,
        a["avoidance"].acceleration(t, y).mean - det["avoidance"].acceleration(t, y).mean,
    )  # two generators, not one shared stream


def test_model_mismatch_is_scored_on_the_true_state(results):
    """The mismatched plant moves the hand elsewhere than the nominal one, and its error is
    measured from the plant's true joint positions (forward kinematics of the logged q),
    not from the noisy measurements."""
    _, runs = results
    nominal = _by(runs, method="bayesian", mismatch=False)
    mm = _by(runs, method="bayesian", mismatch=True)
    assert mm["mismatch"] is True and mm["mismatch_drawn"] is not None
    np.testing.assert_array_equal(mm["object"], nominal["object"])  # same object
    assert mm["final_error_cm"] > nominal["final_error_cm"] + 0.05
    err = 100.0 * np.linalg.norm(np.asarray(mm["final_position"]) - np.asarray(mm["target"]))
    np.testing.assert_allclose(mm["final_error_cm"], err)


def test_summary_tunes_lambda_on_the_tuning_seed_only(results):
    out, runs = results
    summary = report.write(out, runs, {"test": True, "tune_seed": 1})
    # scored rows: seed 0 only; the λ sweep: seed 1 only
    assert {r["seed"] for r in summary["rows"]} == {0}
    assert {s["seed"] for s in summary["lambda_sweep"]} == {1}
    sweep = {s["lam"]: s["final_error_cm_mean"] for s in summary["lambda_sweep"]}
    best = min(sweep, key=sweep.get)  # chosen from the tuning reproductions' errors
    assert summary["lambda_chosen"] == [{"primitive": "bottle", "mismatch": False, "lam": best}]
    rows = {(r["method"], r["mismatch"]): r for r in summary["rows"]}
    assert set(rows) == {(m, False) for m in report.METHODS} | {("bayesian", True)}
    for r in rows.values():
        assert set(r) >= {
            "primitive",
            "method",
            "priority",
            "sampled",
            "avoidance_rate",
            "final_error_cm_mean",
            "final_error_cm_std",
            "n_reproductions",
        }
    assert (out / "summary.json").exists() and (out / "paths.png").exists()
    text = (out / "table3.md").read_text()
    assert "Before adaptation" in text and "DefaultPrior" in text
    # damped was scored at λ = 1e-4 only: if the tuning chose another λ, no damped cell
    damped = report.find(summary, "bottle", "damped")
    assert (damped is not None) == (best == 1e-4)


def test_tuning_picks_the_smallest_mean_error():
    """tune_lambda against a hand-made sweep (records with known errors)."""

    def recs(lam, errors, mm=False):
        return [
            {
                "method": "damped",
                "options": {"lam": lam},
                "mismatch": mm,
                "seed": 1,
                "contact": False,
                "final_error_cm": e,
            }
            for e in errors
        ]

    runs = {
        ("peg", "a"): recs(0.1, [3.0, 5.0]),
        ("peg", "b"): recs(1.0, [3.9, 4.0]),  # mean 3.95 < 4.0
        ("peg", "c"): recs(10.0, [1.0, float("nan")]),  # failed reproduction: nan mean
        ("peg", "d"): recs(0.1, [2.0, 2.0], mm=True),
    }
    runs[("peg", "c")][1]["contact"] = None
    best, sweep = report.tune_lambda(runs)
    assert best[("peg", False)] == 10.0  # nan excluded from the mean: mean 1.0
    assert best[("peg", True)] == 0.1
    assert len(sweep) == 4


def test_a_finished_reproduction_is_not_redone(results, monkeypatch):
    out, _ = results
    c = cfg(out, *SMALL, "solver=bayesian")
    monkeypatch.setattr(run, "reproduce", lambda *a: pytest.fail("recomputed a saved run"))
    (rec,) = run.run(c, quiet=True)
    assert rec["contact"] is False


def test_library_demonstrations_are_seeded_and_differ():
    robot = get_robot("panda")
    a = library.demonstrations(robot, "peg", 2, np.random.default_rng(1))
    b = library.demonstrations(robot, "peg", 2, np.random.default_rng(1))
    np.testing.assert_array_equal(a[0].q, b[0].q)
    assert np.linalg.norm(a[0].x[-1] - a[1].x[-1]) > 1e-3  # different objects
    goal = a[0].context["target"]
    np.testing.assert_allclose(a[0].x[-1], goal, atol=1e-9)


def test_malformed_config(tmp_path):
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg(tmp_path, "primitive=vase"))
    assert e.value.param == "primitive"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg(tmp_path, "n_reproductions=0"))
    assert e.value.param == "n_reproductions"
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg(tmp_path, "solver.name=simplex"))
    assert e.value.param == "solver.name"
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg(tmp_path, "priority=loudest"))
    assert e.value.param == "priority"
    with pytest.raises(InvalidInputError) as e:  # mean tracking has no ProMP priorities
        run.check_config(cfg(tmp_path, "solver=damped", "priority=equal"))
    assert e.value.param == "priority"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg(tmp_path, "solver=nullspace", "stochastic=true"))
    assert e.value.param == "stochastic"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg(tmp_path, "mismatch.enabled=true", "mismatch.mass=1.5"))
    assert e.value.param == "mismatch.mass"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg(tmp_path, "mismatch.enabled=true", "mismatch.q_noise=-1"))
    assert e.value.param == "mismatch.q_noise"


def test_mismatch_edits_the_plant_within_its_bounds():
    robot = get_robot("panda")
    settings = compose_config("table3").mismatch
    nominal = robot.mj_model()
    spec = scene.build_spec(robot, obstacle=True)
    plant, drawn = mismatch.mismatched_plant(
        robot, spec, 0.002, settings, np.random.default_rng([0, 0, 2])
    )
    m = plant.model
    nz = nominal.body_mass > 0
    ratio = m.body_mass[nz] / nominal.body_mass[nz]
    assert np.all(np.abs(ratio - 1.0) <= settings.mass) and np.ptp(ratio) > 0.02
    np.testing.assert_allclose(m.body_mass[nz], nominal.body_mass[nz] * drawn["mass_factor"][nz])
    r_in = m.body_inertia[nz] / nominal.body_inertia[nz]
    np.testing.assert_allclose(r_in, np.repeat(r_in[:, :1], 3, axis=1))  # one factor a body
    assert np.all(np.abs(r_in - 1.0) <= settings.inertia)
    lo, hi = 0.5 * settings.damping, 1.5 * settings.damping
    assert np.all((m.dof_damping >= lo) & (m.dof_damping <= hi))
    assert np.all(m.dof_frictionloss >= 0.5 * settings.frictionloss)
    # mj_setConst has seen the edit: the subtree mass of the base is the sum of the new masses
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "panda_link0")
    np.testing.assert_allclose(m.body_subtreemass[base], m.body_mass[base:].sum())
    # seeded: the same generator seed draws the same plant
    _, again = mismatch.mismatched_plant(
        robot,
        scene.build_spec(robot, obstacle=True),
        0.002,
        settings,
        np.random.default_rng([0, 0, 2]),
    )
    np.testing.assert_array_equal(again["mass_factor"], drawn["mass_factor"])


def test_noisy_plant_reads_the_state_with_the_stated_noise():
    """Monte Carlo: the sd of many reads of q and q̇ matches q_noise and qd_noise, the mean
    is the true state, and the true state is logged at every read of q."""
    robot = get_robot("panda")
    model = robot.mj_model()
    plant = mismatch.NoisyPlant(
        model,
        robot.model.joint_names,
        dt=0.002,
        rng=np.random.default_rng(3),
        q_noise=1e-3,
        qd_noise=2e-2,
    )
    plant.reset(robot.q_home, np.full(7, 0.1))
    q = np.array([plant.q for _ in range(4000)])
    qd = np.array([plant.qd for _ in range(4000)])
    np.testing.assert_allclose(q.std(axis=0), 1e-3, rtol=0.06)
    np.testing.assert_allclose(qd.std(axis=0), 2e-2, rtol=0.06)
    np.testing.assert_allclose(q.mean(axis=0), robot.q_home, atol=1e-4)
    np.testing.assert_allclose(qd.mean(axis=0), 0.1, atol=2e-3)
    assert len(plant.q_log) == 4000
    np.testing.assert_array_equal(plant.q_log[-1], plant.true_q)


def test_scene_targets_are_in_the_area():
    rng = np.random.default_rng(0)
    for _ in range(20):
        obj = scene.sample_object(rng)
        assert np.all(np.abs(obj - scene.AREA_CENTER) <= scene.AREA_HALF)


def test_command_line_entry_point_composes_the_config(tmp_path):
    """``python -m experiments.table3.run``: Hydra finds the configs and a bad value is a
    one-line error with status 2 (no simulation is started)."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "experiments.table3.run", "primitive=vase", f"out={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "primitive: unknown name 'vase'" in proc.stderr


def test_whole_table_refuses_to_tune_on_the_scored_seed(tmp_path, capsys):
    from experiments.table3.__main__ import main

    assert main(["--tune-seed", "0", "--out", str(tmp_path)]) == 2
    assert "--tune-seed" in capsys.readouterr().err


def test_a_saved_reproduction_of_another_config_is_redone(results):
    """A setting outside the folder name (the prior's damping) is in the record's config: the
    saved reproduction is not reused for it."""
    out, _ = results
    c = cfg(out, *SMALL, "solver=bayesian", "prior.kd=8")
    assert run.rep_path(c, 0).exists()  # the same file as the default prior's reproduction
    calls = []
    real = run.reproduce

    def counting(*a):
        calls.append(a[-1])
        return real(*a)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run, "reproduce", counting)
        (rec,) = run.run(c, quiet=True)
    assert calls == [0]  # kd 8 is not the saved kd 5: computed anew
    (kd5,) = run.run(cfg(out, *SMALL, "solver=bayesian"), quiet=True)
    np.testing.assert_array_equal(rec["object"], kd5["object"])  # the same object,
    assert np.max(np.abs(np.subtract(rec["final_position"], kd5["final_position"]))) > 1e-9
