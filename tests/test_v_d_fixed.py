"""Sec. V-D (Table II) reduced: one contact × object combination, fewer demonstrations.

The qualitative result: the left hand touches the table while both hands end within a few
centimetres of their targets (the paper: 2–4 cm). The priority ablation and the stochastic
switch reach the solver. The experiment's cells, its schema and its report (every run in the
folder, grouped by the config values that differ) are checked through ``EXPERIMENT``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from experiments._app import CONF_DIR, Run
from experiments.v_d_fixed import EXPERIMENT, report, run, scene
from wbc._io import _plain
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.promp import PRIORITY_ABLATIONS
from wbc.robots import get_robot

BOUND_CM = 5.0  # both task errors at the end of the primitives


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """One output folder for the module: the library is learned once."""
    return tmp_path_factory.mktemp("v_d_fixed")


def _compose(*overrides):
    """The v_d_fixed schema composed with the shared groups and ``overrides``, as the runner
    does."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose("v_d_fixed", overrides=list(overrides))


def _cfg(tmp_path, *overrides):
    return _compose(f"out={tmp_path}", "demos.n_demos=5", "n_reproductions=2", *overrides)


def _run(cfg, record) -> Run:
    conf = OmegaConf.to_container(cfg, resolve=True)
    plain = json.loads(json.dumps(_plain(record), allow_nan=False))  # as saved
    return Run(config=conf, record=plain, overrides=(), folder=Path("."), seconds=0.0, reused=False)


def test_left_hand_touches_table_and_both_reach(out):
    """Two reproductions, and the first filmed (a media cell, small and at a low rate
    here): the same simulation, so the same errors; the report puts the cells in the
    table, the frames in ``frames.png`` and copies the video unchanged."""
    cells = [_cfg(out, "contact=blue", "object=marker", "solver=qp", f"rep={i}") for i in (0, 1)]
    EXPERIMENT.prepare(cells[0])
    records = [EXPERIMENT.run_cell(c, out) for c in cells]
    for r in records:
        assert r["failure"] == ""
        assert r["hand_table_contact"], "the left hand never touched the table"
        assert r["left_error_cm"] < BOUND_CM
        assert r["right_error_cm"] < BOUND_CM
        # the first touch is on the table top, at the contact location (within 3 cm)
        p = np.asarray(r["first_contact_point"])
        assert np.linalg.norm(p[:2] - scene.contact_target("blue")[:2]) < 0.03
    assert records[0]["left_error_cm"] != records[1]["left_error_cm"]  # two starts
    # the film of reproduction 0: deterministic, the same run as the reproduction cell
    film = _cfg(out, "contact=blue", "object=marker", "solver=qp", "kind=media")
    folder = out / "media_run"
    rec = run.media(film, folder, 0, fps=4.0, size=(160, 120))
    assert rec["left_error_cm"] == records[0]["left_error_cm"]
    assert rec["right_error_cm"] == records[0]["right_error_cm"]
    data = np.load(folder / "frames.npz")
    assert data["frames"].shape == (len(run.MEDIA_TIMES), 120, 160, 3)
    assert data["frames"].dtype == np.uint8
    np.testing.assert_allclose(data["times"][:-1], run.MEDIA_TIMES[:-1])
    assert data["times"][-1] <= run.MEDIA_TIMES[-1]
    # the robot moved between the first and the last frame
    assert np.abs(data["frames"][0].astype(int) - data["frames"][-1]).mean() > 1.0
    # one video frame every 1/4 s of the run, from t = 0 to its last tick (about 2 s)
    assert 1.9 < rec["end_s"] < 2.1
    assert rec["n_video_frames"] == int(np.floor(rec["end_s"] * 4.0 + 1e-9)) + 1
    video = (folder / "reproduction.mp4").read_bytes()
    assert video[4:8] == b"ftyp"  # an MP4 container
    # the report of these runs
    runs = [_run(c, r) for c, r in zip(cells, records)]
    media_run = _run(film, {"kind": "media", **rec})
    runs.append(Run(media_run.config, media_run.record, (), folder, 0.0))
    paths = EXPERIMENT.report(cells[0], runs, out / "report")
    names = {p.relative_to(out / "report").as_posix() for p in paths}
    assert names == {"table2.md", "paths.png", "frames.png", "videos/learned.mp4", "summary.json"}
    assert (out / "report" / "videos" / "learned.mp4").read_bytes() == video
    text = (out / "report" / "table2.md").read_text()
    mean = np.mean([r["left_error_cm"] for r in records])
    assert f"| Blue — Marker | {mean:.2f} ± " in text
    assert "3 runs in 1 setup(s)" in text


def test_library_is_keyed_by_what_it_is_learned_from(out):
    base = _cfg(out)
    assert run.library_folder(base) == run.library_folder(_cfg(out, "rep=3", "solver=qp"))
    for change in ("demos.target_noise=0.02", "init_noise=0.03", "demos.duration=2.5"):
        assert run.library_folder(_cfg(out, change)) != run.library_folder(base), change
    assert _cfg(out, "init_noise=0.03").demos.start_noise == 0.03


def test_cells_cover_every_variant_combination_and_reproduction(out):
    n_variants = len(PRIORITY_ABLATIONS) + 1  # + the learned priorities sampled
    cells = EXPERIMENT.cells(_cfg(out, "n_reproductions=3"), [])
    # + the two priority traces + one film per variant
    assert len(cells) == n_variants * 9 * 3 + 2 + n_variants
    assert len({tuple(ov) for ov in cells}) == len(cells)
    cells = EXPERIMENT.cells(_cfg(out, "n_reproductions=1"), [])
    keys = set()
    for ov in cells:
        c = _compose(f"out={out}", *ov)  # every cell composes on the base config
        keys.add((c.kind, c.priorities, c.stochastic, c.contact, c.object, c.rep))
    assert len(keys) == len(cells)
    assert {k[1:3] for k in keys if k[0] == "reproduction"} == {
        *((p, False) for p in PRIORITY_ABLATIONS),
        ("learned", True),
    }
    assert {k[1] for k in keys if k[0] == "trace"} == {"learned", "time_average"}
    films = {k[1:] for k in keys if k[0] == "media"}
    assert {k[:2] for k in films} == {k[1:3] for k in keys if k[0] == "reproduction"}
    assert {k[2:] for k in films} == {("green", "ball", 0)}
    only = ["n_reproductions=1", "ablations=[equal]", "sampled=false", "trace=false", "media=false"]
    few = EXPERIMENT.cells(_cfg(out, *only), [])
    assert len(few) == 9 and all("priorities=equal" in ov for ov in few)
    with pytest.raises(UnknownNameError) as e:
        EXPERIMENT.cells(_cfg(out, "ablations=[learned,greedy]"), [])
    assert e.value.param == "ablations"
    for key in ("n_reproductions", "ablations", "sampled", "trace", "media"):
        assert key in EXPERIMENT.not_in_key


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

    ctrl = ProMPController(left, base.dt)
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


def _fake(cfg_overrides, left, right, tmp_path, failure=""):
    """A finished reproduction run with the given errors [cm] (no simulation)."""
    cfg = _cfg(tmp_path, *cfg_overrides)
    t = np.linspace(0.0, 2.0, 5)
    goal = scene.contact_target(cfg.contact)
    path = np.linspace(goal + [0, 0, 0.2], goal, 5)
    rec = {
        "kind": "reproduction",
        "failure": failure,
        "left_error_cm": None if failure else left,
        "right_error_cm": None if failure else right,
        "hand_table_contact": not failure,
        "contact_at_end": False,
        "first_contact_s": None if failure else 1.5,
        "first_contact_point": None if failure else path[-1],
        "other_contacts": [],
        "saturated_ticks": 0,
    }
    if not failure:
        rec.update(times=t, left_path=path, right_path=path - [0, 0.4, 0])
    return _run(cfg, rec)


def test_report_keeps_every_run_grouped_by_the_values_that_differ(tmp_path):
    """Runs of two seeds and two solvers in one folder: one setup per (seed, solver), each
    its own Table II section and ablation rows; nothing dropped; the failed run counted."""
    runs, lefts = [], {}
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        for solver in ("bayesian", "qp"):
            for i in range(3):
                for prio in ("learned", "equal"):
                    left, right = rng.uniform(1, 5, 2)
                    ov = [f"seed={seed}", f"solver={solver}", f"priorities={prio}", f"rep={i}"]
                    runs.append(_fake(ov, float(left), float(right), tmp_path))
                    lefts.setdefault((seed, solver, prio), []).append(float(left))
    runs.append(_fake(["seed=1", "solver=qp", "rep=3"], 0, 0, tmp_path, failure="SolverError"))
    base = _cfg(tmp_path)
    groups = report.group_runs(runs, base)
    labels = [g["label"] for g in groups]
    setups = [(s, v) for s in (0, 1) for v in ("bayesian", "qp")]
    assert len(set(labels)) == len(setups)
    label_of = {}
    for s, v in setups:  # each setup's label names its seed and solver
        (label,) = [x for x in labels if f"seed={s} " in x and f"solver.name={v}" in x]
        label_of[(s, v)] = label
    assert labels[0] == label_of[(0, "bayesian")]  # the base config's setup first
    assert sum(g["n_runs"] for g in groups) == len(runs)
    EXPERIMENT.report(base, runs, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_runs"] == len(runs)
    by_label = {s["label"]: s for s in summary["setups"]}
    for (seed, solver, prio), values in lefts.items():
        a = by_label[label_of[(seed, solver)]]["variants"][prio]["all"]
        np.testing.assert_allclose(a["left_error_cm_mean"], np.mean(values))
        failed = int((seed, solver, prio) == (1, "qp", "learned"))
        assert a["n_reproductions"] == len(values) + failed
    assert by_label[label_of[(1, "qp")]]["variants"]["learned"]["all"]["n_failed"] == 1
    text = (tmp_path / "table2.md").read_text()
    for label in labels:
        assert f"## {label}: Table II" in text
        assert sum(line.startswith(f"| {label} |") for line in text.splitlines()) == 2
    # one setup only: no setup column, the solver in the header
    assert EXPERIMENT.describe(runs[-1]).endswith("FAILED SolverError")
    assert "left" in EXPERIMENT.describe(runs[0]) and "touched yes" in EXPERIMENT.describe(runs[0])
    one = [r for r in runs if r.config["seed"] == 0 and r.config["solver"]["name"] == "qp"]
    EXPERIMENT.report(base, one, tmp_path / "one")
    text = (tmp_path / "one" / "table2.md").read_text()
    assert "solver qp (backend=daqp)" in text and "| setup |" not in text


def test_bad_config_is_a_named_error(tmp_path):
    # the schema's defaults compose, with any solver of the group
    assert _compose("out=x").experiment == "v_d_fixed"
    for solver in ("qp", "damped", "nullspace", "hqp"):
        assert _compose("out=x", f"solver={solver}").solver.name == solver
    for bad, param, error in (
        ("contact=purple", "contact", UnknownNameError),
        ("priorities=greedy", "priorities", UnknownNameError),
        ("prior_demos=some", "prior_demos", UnknownNameError),
        ("prior=flat", "prior", UnknownNameError),
        ("kind=movie", "kind", UnknownNameError),
        ("prior_scale=-1", "prior_scale", InvalidInputError),
        ("rep=-1", "rep", InvalidInputError),
        ("dt=0", "dt", InvalidInputError),
        ("init_noise=-0.1", "init_noise", InvalidInputError),
    ):
        with pytest.raises(error) as e:
            EXPERIMENT.run_cell(_cfg(tmp_path, bad), tmp_path)
        assert e.value.param == param
    # the types are the schema's: refused before anything runs
    for bad in ("stochastic=often", "robust=maybe", "rep=1.5", "dt=abc", "contacts=blue"):
        with pytest.raises((HydraException, OmegaConfBaseException)):
            _cfg(tmp_path, bad)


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
