"""Table III end to end in a reduced form: the qualitative result it exists to show, the
staged cells, the report of every run in a folder, the media."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from experiments import _app
from experiments._app import CONF_DIR, Run
from experiments.table3 import (
    EXPERIMENT,
    cells,
    check_experiment,
    library,
    mismatch,
    report,
    run,
    scene,
)
from wbc._io import load_json
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.promp import ProMPController
from wbc.robots import get_robot

SMALL = ("library.n_demos=6",)


def config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="table3", overrides=list(overrides))


def cfg(out, *overrides):
    return config(f"out={out}", "n_reproductions=1", *SMALL, *overrides)


def launch(out, *overrides, exp=EXPERIMENT) -> Run:
    """One cell as the app runs it: composed, computed in its hash-named run folder, saved
    (or reused from there)."""
    c = cfg(out, *overrides)
    conf = OmegaConf.to_container(c, resolve=True)
    folder = out / "runs" / exp.folder_name(conf, overrides)
    return _app.run_cell_in(exp, c, folder, list(overrides))


B = "primitive=bottle"
CELLS = (
    (B, "adapt=false", "solver=bayesian"),
    (B, "solver=bayesian"),
    (B, "solver=qp"),
    (B, "solver=qp", "solver.options.backend=osqp"),  # an extra run: another backend (fails)
    (B, "solver=nullspace"),
    (B, "solver=damped", "solver.options.lam=0.0001"),
    (B, "solver=damped", "solver.options.lam=0.0001", "seed=1"),  # the tuning seed
    (B, "solver=damped", "solver.options.lam=100.0", "seed=1"),
    (B, "solver=bayesian", "mismatch.enabled=true"),
    (B, "solver=bayesian", "stochastic=true"),
    (B, "solver=bayesian", "priority=equal"),
    (B, "solver=bayesian", "prior.kd=8.0"),  # an extra run: another prior
)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """One reproduction of the bottle primitive per cell (library of 6 demonstrations);
    damped at two λ on the tuning seed 1 and at one on the scored seed 0."""
    out = tmp_path_factory.mktemp("table3")
    EXPERIMENT.prepare(cfg(out))
    return out, {c: launch(out, *c) for c in CELLS}


def rec(results, *overrides) -> dict:
    return results[1][(B, *overrides)].record


def test_prioritised_avoidance_primitive_adapts_the_library(results):
    before = rec(results, "adapt=false", "solver=bayesian")
    assert before["contact"] is True  # the library primitive alone hits the wall
    by = {s: rec(results, f"solver={s}") for s in ("bayesian", "qp", "nullspace")}
    for method in ("bayesian", "qp"):  # combined with the avoidance primitive: no contact,
        assert by[method]["contact"] is False  # and on target
        assert by[method]["final_error_cm"] < 1.0
    np.testing.assert_allclose(
        by["qp"]["final_error_cm"], by["bayesian"]["final_error_cm"], atol=1e-3
    )  # same objective, no limits: the same motion
    osqp = rec(results, "solver=qp", "solver.options.backend=osqp")  # refuses the problem
    assert osqp["contact"] is None and "ill-conditioned" in osqp["failure"]
    # fixed priorities cannot do it: both standard approaches end far from the target
    assert rec(results, "solver=damped", "solver.options.lam=0.0001")["final_error_cm"] > 2.0
    assert by["nullspace"]["final_error_cm"] > 2.0
    # equal priorities for the two ProMP tasks (same controllers otherwise): far worse
    equal = rec(results, "solver=bayesian", "priority=equal")
    assert equal["final_error_cm"] > 5 * by["bayesian"]["final_error_cm"]


def test_the_record_keeps_the_motion_and_where_the_wall_was_touched(results):
    """``q`` and ``path`` are the same ticks (forward kinematics of q is the path), and the
    contact points of the run that hit the wall lie on the wall."""
    robot = get_robot("panda")
    before = rec(results, "adapt=false", "solver=bayesian")
    q, path = np.asarray(before["q"]), np.asarray(before["path"])
    assert q.shape == (path.shape[0], 7) and path.shape[0] > 50
    np.testing.assert_allclose(run.true_path(robot, q), path, atol=1e-9)
    np.testing.assert_allclose(before["path_dt"], run.PATH_STRIDE * 0.002)
    pts = np.asarray(before["contact_points"])
    assert 0 < pts.shape[0] <= run.MAX_CONTACT_POINTS and before["n_contact_ticks"] > 0
    lo = scene.WALL_POS - scene.WALL_HALF - 0.01
    hi = scene.WALL_POS + scene.WALL_HALF + 0.01
    assert np.all((pts >= lo) & (pts <= hi))
    assert rec(results, "solver=bayesian")["contact_points"] == []


def test_sampled_reproduction_differs_and_still_adapts(results):
    det = rec(results, "solver=bayesian")
    smp = rec(results, "solver=bayesian", "stochastic=true")
    np.testing.assert_array_equal(smp["object"], det["object"])
    assert smp["contact"] is False and smp["final_error_cm"] < 1.5
    assert np.max(np.abs(np.subtract(smp["final_position"], det["final_position"]))) > 1e-6


def test_model_mismatch_is_scored_on_the_true_state(results):
    """The mismatched plant moves the hand elsewhere than the nominal one, and its error is
    measured from the plant's true joint positions (forward kinematics of the logged q),
    not from the noisy measurements."""
    nominal = rec(results, "solver=bayesian")
    mm = rec(results, "solver=bayesian", "mismatch.enabled=true")
    assert mm["mismatch_drawn"] is not None
    np.testing.assert_array_equal(mm["object"], nominal["object"])  # same object
    assert mm["final_error_cm"] > nominal["final_error_cm"] + 0.05
    err = 100.0 * np.linalg.norm(np.asarray(mm["final_position"]) - np.asarray(mm["target"]))
    np.testing.assert_allclose(mm["final_error_cm"], err)
    robot = get_robot("panda")
    np.testing.assert_allclose(run.true_path(robot, np.asarray(mm["q"])), mm["path"], atol=1e-9)


def test_report_has_a_row_for_every_run_and_tunes_on_the_tuning_seed(results):
    out, runs = results
    base = cfg(out)
    paths = report.write(base, list(runs.values()), out, media=False, priorities=False)
    assert {p.name for p in paths} == {"summary.json", "table3.md", "paths.png"}
    summary = load_json(out / "summary.json", kind=report.SUMMARY_KIND, version=3)
    rows = summary["rows"]
    assert len(rows) == len(runs) and sum(len(r["reps"]) for r in rows) == len(runs)
    labels = {r["label"] for r in rows}
    assert len(labels) == len(rows)  # every row named apart
    assert {"before", "bayesian", "qp", "qp backend=osqp", "bayesian prior.kd=8.0"} <= labels
    (osqp,) = [r for r in rows if r["label"] == "qp backend=osqp"]  # failed: still its row
    assert osqp["n_failed"] == 1 and osqp["config"]["solver.options.backend"] == "osqp"
    assert {"damped lam=0.0001", "damped lam=0.0001 seed=1", "damped lam=100 seed=1"} <= labels
    # the paper's layout: seed 0 (the asked base) first, then the prior kd = 8 one
    (t0, t1) = summary["tables"]
    assert (t0["seed"], t0["tune_seed"], t0["base"].get("prior.kd", 5.0)) == (0, 1, 5.0)
    assert t1["base"]["prior.kd"] == 8.0
    # the λ sweep: the seed-1 runs only; λ chosen by their errors
    tuning = {
        lam: rec(results, "solver=damped", f"solver.options.lam={lam}", "seed=1")
        for lam in ("0.0001", "100.0")
    }
    sweep = {s["lam"]: s["final_error_cm_mean"] for s in t0["lambda_sweep"]}
    assert sweep == {float(k): v["final_error_cm"] for k, v in tuning.items()}
    best = min(sweep, key=sweep.get)
    assert t0["lambda_chosen"] == [{"primitive": "bottle", "mismatch": False, "lam": best}]
    # damped was scored at λ = 1e-4 only: if the tuning chose another λ, no damped cell
    (t,) = [
        t
        for t in report.tables(report.groups(runs.values()), base)
        if t.base["seed"] == 0 and t.base["prior.kd"] == 5.0
    ]
    assert (t.find("bottle", "damped") is not None) == (best == 1e-4)
    assert t.find("bottle", "qp").runs[0].record == rec(results, "solver=qp")  # daqp: the row
    text = (out / "table3.md").read_text()
    for want in (
        "Before adaptation",
        "DefaultPrior",
        "## All rows",
        "backend=osqp",
        "## Seed 0 (prior.kd=8.0)",
    ):
        assert want in text
    assert (out / "paths.png").stat().st_size > 10_000


def test_cells_are_staged_on_a_complete_tuning_sweep():
    """Stage 1: the sweep on the tuning seed and the scored cells that need no λ; stage 2:
    damped at the λ with the smallest mean error (failed reproductions left out of the
    mean) for each (primitive, plant) whose sweep is complete."""
    over = ("n_reproductions=2", "lambdas=[0.1,1.0]", "solvers=[bayesian,damped]")
    base = config(*over)
    first = cells(base, [])
    tune = [c for c in first if "seed=1" in c]
    assert len(tune) == 3 * 2 * 2 * 2  # primitives × plants × λ × reps
    assert all("solver=damped" in c for c in tune)
    assert not [c for c in first if "solver=damped" in c and "seed=1" not in c]
    # scored per primitive: before, bayesian (det, sampled, 3 ablations), not robust (+3):
    # 10 nominal; 7 on the mismatched plant; × 2 reps
    assert len(first) - len(tune) == 3 * 17 * 2

    def error(prim, mm, lam, rep):
        if prim == "bottle" and not mm and lam == 1.0 and rep == 0:
            return None  # a failed reproduction: left out of λ = 1's mean (then 0.5)
        low = 0.1 if (prim == "peg") != mm else 1.0
        return 0.5 if lam == low else 2.0 + rep

    done = []
    for c in tune:
        if c[0] == "primitive=peg" and "mismatch.enabled=true" in c and c[-1] == "rep=1":
            if "solver.options.lam=1.0" in c:
                continue  # the peg's mismatched sweep is not complete
        k = config(*over, *c)
        e = error(k.primitive, k.mismatch.enabled, k.solver.options.lam, k.rep)
        record = {"contact": None if e is None else False, "final_error_cm": e}
        done.append(Run(OmegaConf.to_container(k, resolve=True), record, tuple(c), None, 0.0))
    second = cells(base, done)
    seen = {tuple(c) for c in first}
    assert seen <= {tuple(c) for c in second}  # stage 1 + stage 2
    new = [c for c in second if tuple(c) not in seen]
    got = {(c[0], "mismatch.enabled=true" in c, c[2]) for c in new}
    want = {
        (f"primitive={p}", mm, f"solver.options.lam={0.1 if (p == 'peg') != mm else 1.0}")
        for p in scene.PRIMITIVES
        for mm in (False, True)
        if (p, mm) != ("peg", True)
    }
    assert got == want and len(new) == 2 * len(want)
    assert all(c[1] == "solver=damped" and "seed=1" not in c for c in new)
    assert cells(base, done) == second  # no new cell: the experiment is complete


def test_a_finished_cell_is_not_redone(results, monkeypatch):
    out, runs = results
    monkeypatch.setattr(run, "reproduce", lambda *a: pytest.fail("recomputed a saved run"))
    again = launch(out, B, "solver=bayesian")
    assert again.reused and again.record == runs[(B, "solver=bayesian")].record


def test_another_config_is_another_folder_and_another_record(results):
    """A setting outside the overrides' names (the prior's damping) is in the folder's hash:
    its own folder, its own reproduction of the same object."""
    _, runs = results
    kd5, kd8 = runs[(B, "solver=bayesian")], runs[(B, "solver=bayesian", "prior.kd=8.0")]
    assert kd5.folder != kd8.folder
    np.testing.assert_array_equal(kd8.record["object"], kd5.record["object"])
    diff = np.subtract(kd8.record["final_position"], kd5.record["final_position"])
    assert np.max(np.abs(diff)) > 1e-9


def test_media_show_each_method_and_differ_between_them(results, tmp_path):
    """Frames and an MP4 per method from the recorded joint positions: the video has one
    frame per 1/25 s of the motion, and the methods' frames differ where their paths do."""
    import imageio_ffmpeg

    from experiments.table3 import media

    out, runs = results
    keep = [runs[c] for c in CELLS[:2]]  # before, bayesian
    (t,) = report.tables(report.groups(keep), cfg(out))
    paths = report.render_media(t, ["bayesian"], tmp_path)
    names = sorted(p.relative_to(tmp_path).as_posix() for p in paths)
    assert names == ["frames_bottle.png", "videos/bottle_bayesian.mp4", "videos/bottle_before.mp4"]
    video = tmp_path / "videos" / "bottle_before.mp4"
    assert video.read_bytes()[4:8] == b"ftyp"
    before = rec(results, "adapt=false", "solver=bayesian")
    end = before["path_dt"] * (len(before["q"]) - 1)  # [s] the last recorded state
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert n_frames == int(np.floor(end * media.VIDEO_FPS + 1e-9)) + 1
    np.testing.assert_allclose(seconds, n_frames / media.VIDEO_FPS, atol=0.05)
    robot = get_robot("panda")
    roll = media.record_rollout(before, robot.plant().joint_names)
    np.testing.assert_array_equal(roll.q, before["q"])
    np.testing.assert_allclose(roll.times[-1], end)
    at = [0.9, 0.9]  # near the wall: before touches it, bayesian passes over it
    img_before = media.render(robot, before, "bottle", at)
    img_bay = media.render(robot, rec(results, "solver=bayesian"), "bottle", at)
    np.testing.assert_array_equal(img_bay[0], img_bay[1])  # deterministic
    changed = np.mean(np.any(img_before[0] != img_bay[0], axis=2))
    assert changed > 0.01  # the arm is elsewhere in a visible part of the image


def _controllers(tmp_path, *overrides, i=0):
    robot = get_robot("panda")
    c = cfg(tmp_path, B, *overrides)
    prims = run.load_library(c)
    _, _, lib = run.conditioned_library(c, prims, i)
    return c, robot, prims, lib


def test_priority_ablation_changes_the_covariances_handed_to_the_solver(tmp_path):
    """The covariances in the solver's problem, per ablation, against what each ablation
    means, computed here from the plain ProMP controllers of the two primitives."""
    c, robot, prims, lib = _controllers(tmp_path)
    plain = {
        "library": ProMPController(lib, c.dt),
        "avoidance": ProMPController(prims[library.AVOIDANCE], c.dt),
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


@pytest.mark.parametrize(
    "overrides, error, param",
    [
        (["primitive=vase"], UnknownNameError, "primitive"),
        (["primitive=3"], UnknownNameError, "primitive"),  # a string to the schema
        (["solver.name=simplex"], UnknownNameError, "solver.name"),
        (["priority=loudest"], UnknownNameError, "priority"),
        (["tracking=exact"], UnknownNameError, "tracking"),
        (["solver=damped", "priority=equal"], InvalidInputError, "priority"),  # mean tracking
        (["solver=nullspace", "stochastic=true"], InvalidInputError, "stochastic"),
        (["mismatch.enabled=true", "mismatch.mass=1.5"], InvalidInputError, "mismatch.mass"),
        (["mismatch.enabled=true", "mismatch.q_noise=-1"], InvalidInputError, "mismatch.q_noise"),
        (["rep=-1"], InvalidInputError, "rep"),
        (["dt=0"], InvalidInputError, "dt"),
        (["library.n_basis=1"], InvalidInputError, "library.n_basis"),
    ],
)
def test_a_malformed_cell_is_a_typed_error(tmp_path, overrides, error, param):
    with pytest.raises(error) as e:
        EXPERIMENT.run_cell(cfg(tmp_path, *overrides), tmp_path)
    assert e.value.param == param


@pytest.mark.parametrize(
    "overrides, error, param",
    [
        (["tune_seed=0"], InvalidInputError, "tune_seed"),  # λ is tuned on other objects
        (["seed=3", "tune_seed=3"], InvalidInputError, "tune_seed"),
        (["n_reproductions=0"], InvalidInputError, "n_reproductions"),
        (["lambdas=[]"], InvalidInputError, "lambdas"),
        (["lambdas=[0.1,-1.0]"], InvalidInputError, "lambdas"),
        (["solvers=[bayesian,simplex]"], UnknownNameError, "solvers"),
        (["solvers=[qp,qp]"], InvalidInputError, "solvers"),
    ],
)
def test_a_malformed_experiment_is_a_typed_error_before_any_cell(overrides, error, param):
    with pytest.raises(error) as e:
        cells(config(*overrides), [])
    assert e.value.param == param
    check_experiment(config())  # the defaults pass


@pytest.mark.parametrize(
    "override",
    [
        "seed=abc",
        "seed=1.5",
        "n_reproductions=true",
        "library.n_basis=2.5",
        "prior=3",
        "sed=3",
        "lambdas=[a]",
    ],
)
def test_the_schema_refuses_a_value_of_another_type_or_an_unknown_key(override):
    with pytest.raises((HydraException, OmegaConfBaseException)):
        config(override)


def test_the_schema_takes_the_config_groups():
    c = config("solver=damped", "solver.options.lam=1e-4")
    assert c.solver.name == "damped" and c.solver.options.lam == 1e-4
    assert config("dt=1").dt == 1.0  # an integer is a number
    assert config("adapt=no").adapt is False  # a boolean, not the (truthy) string "no"
    assert config().robot.name == "panda" and config().solver.options.form == "one_step"
    assert set(EXPERIMENT.not_in_key) == {"n_reproductions", "solvers", "lambdas", "tune_seed"}


def test_a_bad_cell_on_the_command_line_is_one_line_and_saves_nothing(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments",
            "table3",
            "cell",
            "primitive=vase",
            f"out={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "primitive: unknown name 'vase'" in proc.stderr and "Traceback" not in proc.stderr
    assert not list(tmp_path.glob("runs/*/record.json"))


def test_library_demonstrations_are_seeded_and_differ():
    robot = get_robot("panda")
    a = library.demonstrations(robot, "peg", 2, np.random.default_rng(1))
    b = library.demonstrations(robot, "peg", 2, np.random.default_rng(1))
    np.testing.assert_array_equal(a[0].q, b[0].q)
    assert np.linalg.norm(a[0].x[-1] - a[1].x[-1]) > 1e-3  # different objects
    goal = a[0].context["target"]
    np.testing.assert_allclose(a[0].x[-1], goal, atol=1e-9)


def test_mismatch_edits_the_plant_within_its_bounds():
    robot = get_robot("panda")
    settings = config().mismatch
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
