"""Humanoid Table III in a reduced form: one object, the library primitive alone against the
library combined with the avoidance primitive (bayesian), with learned and with ablated
priorities, on the standing iCub in MuJoCo; the report's rows against the records they come
from."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from experiments._app import CONF_DIR, Run
from experiments.humanoid_table3 import EXPERIMENT, library, report, run, scene
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.promp import ProMPController

ROW_KEYS = {
    "primitive": str,
    "method": str,
    "priority": str,
    "avoidance_rate": float,
    "final_error_cm_mean": float,
    "final_error_cm_std": float,
    "fall_rate": float,
    "n_reproductions": int,
}


def config(tmp, overrides=()):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(
            config_name="humanoid_table3", overrides=[f"out={tmp}", "library.n_demos=6", *overrides]
        )


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("humanoid_table3")


@pytest.fixture(scope="module")
def records(out):
    """One reproduction (bottle, object 0) before adaptation, under bayesian with the learned
    priorities and with their time average, and the damped cell; the library learned by the
    experiment's prepare step."""
    EXPERIMENT.prepare(config(out))
    recs = {}
    for key, method, solver, extra in (
        ("before", "before", "bayesian", []),
        ("bayesian", "bayesian", "bayesian", []),
        ("time_average", "bayesian", "bayesian", ["priority=time_average"]),
        ("damped", "damped", "damped", []),
    ):
        cell = ["primitive=bottle", f"method={method}", f"solver={solver}", "rep=0", *extra]
        recs[key] = EXPERIMENT.run_cell(config(out, cell), out)
    return recs


def test_cells_cover_primitives_methods_reps(out):
    cfg = config(out, ["n_reproductions=2", "primitives=[peg,button]"])
    cells = EXPERIMENT.cells(cfg, [])
    methods = run.methods_available()
    assert "damped" in methods and methods[0] == "before"
    # damped is refused by the controller: one cell per primitive, not one per reproduction;
    # bayesian also with each of the three priority ablations
    assert len(cells) == 2 * (2 * (len(methods) - 1) + 1) + 2 * 3 * 2
    assert ["primitive=peg", "method=before", "solver=bayesian", "rep=1"] in cells
    assert ["primitive=button", "method=qp", "solver=qp", "rep=0"] in cells
    for a in ("time_average", "equal", "literal"):
        cell = ["primitive=peg", "method=bayesian", "solver=bayesian", f"priority={a}", "rep=1"]
        assert cell in cells
    assert not any("priority=" in c for cell in cells for c in cell if "method=qp" in cell)
    if "placo" in methods:  # the peer uses no wbc solver
        assert ["primitive=peg", "method=placo", "rep=1"] in cells
    # methods=[bayesian] ablations=[]: the learned row alone
    only = EXPERIMENT.cells(config(out, ["methods=[bayesian]", "ablations=[]"]), [])
    assert len(only) == 3 * 10 and not any("priority=" in c for cell in only for c in cell)


def test_domain_checks(out):
    with pytest.raises(UnknownNameError, match="primitive"):
        run.check_config(config(out, ["primitive=cup"]))
    with pytest.raises(UnknownNameError, match="methods"):
        run.check_config(config(out, ["methods=[before,lqr]"]))
    with pytest.raises(InvalidInputError, match="solver"):
        run.check_config(config(out, ["method=qp", "solver=bayesian"]))
    with pytest.raises(UnknownNameError, match="priority"):
        run.check_config(config(out, ["priority=uniform"]))
    with pytest.raises(UnknownNameError, match="ablations"):
        run.check_config(config(out, ["ablations=[equal,flat]"]))
    if "placo" in run.methods_available():
        with pytest.raises(UnknownNameError, match="ablation_methods"):
            run.check_config(config(out, ["ablation_methods=[placo]"]))
        with pytest.raises(InvalidInputError, match="priority"):
            run.check_config(config(out, ["method=placo", "priority=equal"]))


@pytest.mark.parametrize("mode", ["time_average", "equal", "literal"])
def test_ablated_priorities_are_what_the_solver_gets(out, records, mode):
    """The covariance the controller's avoidance and library tasks hand the solver, on the
    ProMP controllers' grid: with ``priority=<mode>`` it is the ablation computed here from
    the learned controllers' own priorities (the time average of each one's series; c I
    with c the mean of tr/3; Σ_u/dt), and it differs from the learned one."""
    cell = ["primitive=bottle", "method=bayesian", "solver=bayesian", "rep=0"]
    cfg, cfg_a = config(out, cell), config(out, [*cell, f"priority={mode}"])
    robot = run.robot_of(run.ROBOT)
    q0 = scene.start_posture(robot)
    prims = run.library_of(cfg)
    _, _, lib = run.conditioned(cfg, prims)
    avoid = prims[library.AVOIDANCE]

    own = {
        name: ProMPController(pm, float(cfg.dt), robust=True)
        for name, pm in (("avoidance", avoid), ("library", lib))
    }
    series = {name: c.priority_series() for name, c in own.items()}  # (n_grid, 3, 3)
    # every ~50th time of each controller's own grid (the two durations differ)
    idx = {n: np.arange(0, c.grid.size, max(1, c.grid.size // 50)) for n, c in own.items()}

    def task_covs(c) -> dict[str, np.ndarray]:
        """The covariance of each ProMP task's command at its grid times idx (k, 3, 3)."""
        tasks = {t.name: t for t in run.build_controller(c, robot, q0, lib, avoid).tasks}
        return {
            n: np.stack(
                [tasks[n].controller.acceleration(pc.grid[j], np.zeros(6)).cov for j in idx[n]]
            )
            for n, pc in own.items()
        }

    learned, ablated = task_covs(cfg), task_covs(cfg_a)
    scale = np.mean([np.trace(s, axis1=1, axis2=2).mean() / 3 for s in series.values()])
    for name in own:
        cov_l, cov_a = learned[name], ablated[name]
        np.testing.assert_allclose(cov_l, series[name][idx[name]], rtol=1e-10, atol=1e-14)
        if mode == "time_average":
            expect = np.broadcast_to(series[name].mean(axis=0), cov_a.shape)
        elif mode == "equal":
            expect = np.broadcast_to(scale * np.eye(3), cov_a.shape)
        else:
            expect = np.stack([own[name].command_cov(own[name].grid[j]) for j in idx[name]])
        np.testing.assert_allclose(cov_a, expect, rtol=1e-9, atol=1e-14)
        # not a no-op: somewhere on the grid the covariance differs by more than half
        rel = np.linalg.norm(cov_a - cov_l, axis=(1, 2)) / np.linalg.norm(cov_l, axis=(1, 2))
        assert rel.max() > 0.5, (name, rel.max())


def test_library_through_and_over_the_wall(out, records):
    """The library primitives' mean passes through the wall's volume at mid-time, the
    avoidance primitive's over its top, and the avoidance primitive is precise there and
    loose at its end (where the library, conditioned on the target, is precise)."""
    cfg = config(out)
    prims = run.library_of(cfg)
    (wx, wy, wz), (hx, _, hz) = scene.WALL_POS, scene.WALL_HALF
    for name in scene.PRIMITIVES:
        pm = prims[name]
        mid, _ = pm.marginal(np.array([0.5 * pm.duration]))
        x = mid[0, :3]
        assert wx - hx < x[0] < wx + hx and x[2] < wz + hz - 0.02  # inside, 2 cm below top
        assert abs(x[1] - wy) < 0.015
    av = prims[library.AVOIDANCE]
    t = av.duration * np.array([0.5, 1.0])
    mean, cov = av.marginal(t)
    assert mean[0, 2] > wz + hz + 0.07  # the palm 7 cm over the top (the hand below it)
    var_mid, var_end = np.trace(cov[0][:3, :3]), np.trace(cov[1][:3, :3])
    assert var_end > 30 * var_mid
    _, goal, lib = run.conditioned(config(out, ["primitive=bottle"]), prims)
    m_end, c_end = lib.marginal(np.array([lib.duration]))
    np.testing.assert_allclose(m_end[0, :3], goal, atol=2e-3)
    assert np.trace(c_end[0][:3, :3]) < 1e-3 * var_end


def test_bayesian_avoids_where_the_library_alone_hits(records):
    before, bayes = records["before"], records["bayesian"]
    assert not before["failure"] and not bayes["failure"]
    assert before["contact"] and "r_hand" in before["contact_bodies"]
    assert not bayes["contact"]
    assert not before["fell"] and not bayes["fell"]
    assert before["base_drop_m"] < 0.01 and bayes["base_drop_m"] < 0.01
    # the library alone is stopped by the wall; combined it reaches the target
    assert before["final_error_cm"] > 5.0
    assert bayes["final_error_cm"] < 1.5
    # the final error is the distance of the recorded final position to the target
    err = 100 * np.linalg.norm(np.asarray(bayes["final_position"]) - bayes["target"])
    assert bayes["final_error_cm"] == pytest.approx(err)
    assert np.asarray(bayes["path"]).max(axis=0)[2] > scene.WALL_POS[2] + scene.WALL_HALF[2]


def test_time_averaged_priorities_change_the_reproduction(records):
    """The same object and scene with the priorities averaged over time: the avoidance
    primitive's mid-movement precision is gone, the palm takes another path and ends
    elsewhere (the ablation is not a no-op in the closed loop)."""
    bayes, avg = records["bayesian"], records["time_average"]
    assert bayes["priority"] == "learned" and avg["priority"] == "time_average"
    assert not avg["failure"]
    np.testing.assert_array_equal(avg["object"], bayes["object"])
    p, q = np.asarray(bayes["path"]), np.asarray(avg["path"])
    assert p.shape == q.shape
    assert np.abs(p - q).max() > 0.02  # paths 2 cm apart somewhere
    assert abs(avg["final_error_cm"] - bayes["final_error_cm"]) > 0.5


def test_damped_is_refused_with_the_reason(records):
    rec = records["damped"]
    assert rec["refused"].startswith("InvalidInputError: solver:")
    assert "floating base" in rec["refused"]


def test_summary_rows_fit_the_schema(out, records, tmp_path):
    runs = []
    for i, rec in enumerate(records.values()):
        cfg = {
            "primitive": "bottle",
            "method": rec["method"],
            "priority": rec["priority"],
            "rep": 0,
            "seed": 0,
            "methods": [],
        }
        runs.append(
            Run(config=cfg, record=rec, overrides=(), folder=tmp_path / str(i), seconds=1.0)
        )
    # a second reproduction under bayesian, as if of another object, with another error
    second = {**records["bayesian"], "rep": 1, "final_error_cm": 3.0, "contact": True}
    runs.append(
        Run(
            # asked for by another command (methods=[bayesian]): not a variant of its own
            config={
                "primitive": "bottle",
                "method": "bayesian",
                "priority": "learned",
                "rep": 1,
                "seed": 0,
                "methods": ["bayesian"],
            },
            record=second,
            overrides=(),
            folder=tmp_path / "x",
            seconds=1.0,
        )
    )
    paths = EXPERIMENT.report(config(out), runs, tmp_path)
    assert all(p.exists() for p in paths)
    from wbc._io import load_json

    summary = load_json(
        tmp_path / "summary.json", kind=report.SUMMARY_KIND, version=report.SUMMARY_VERSION
    )
    rows = {(r["method"], r["priority"]): r for r in summary["rows"]}
    assert set(rows) == {
        ("before", "learned"),
        ("bayesian", "learned"),
        ("bayesian", "time_average"),
        ("damped", "learned"),
    }
    for name in rows:
        for key, typ in ROW_KEYS.items():
            if name[0] != "damped":
                assert isinstance(rows[name][key], typ), (name, key)
    rows = {m if p == "learned" else p: r for (m, p), r in rows.items()}
    b, a = rows["bayesian"], rows["time_average"]
    # the ablated row is its one reproduction, not merged into the learned row
    assert a["n_reproductions"] == 1
    assert a["final_error_cm_mean"] == pytest.approx(records["time_average"]["final_error_cm"])
    assert a["avoidance_rate"] == float(not records["time_average"]["contact"])
    # the ablation table: the learned row, then the ablated one, with the same numbers
    lines = summary["ablation_markdown"].splitlines()
    assert (
        lines[2].startswith("| bayesian: learned") and f"{b['final_error_cm_mean']:.2f}" in lines[2]
    )
    assert lines[3].startswith("| bayesian: time average") and (
        f"{a['final_error_cm_mean']:.2f}" in lines[3]
    )
    assert len(lines) == 4 and (tmp_path / report.ABLATION_FIGURE).exists()
    errs = [records["bayesian"]["final_error_cm"], 3.0]
    assert b["n_reproductions"] == 2 and b["avoidance_rate"] == 0.5
    assert b["final_error_cm_mean"] == pytest.approx(np.mean(errs))
    assert b["final_error_cm_std"] == pytest.approx(np.std(errs))
    assert rows["before"]["avoidance_rate"] == 0.0 and rows["before"]["fall_rate"] == 0.0
    d = rows["damped"]
    assert d["n_reproductions"] == 0 and d["avoidance_rate"] is None
    assert d["status"].startswith("refused:")


def test_media_replays_the_recorded_motion(records, tmp_path):
    """The frames are the recorded configurations replayed: the rollout has the record's
    q_path at k · path_dt, the palm's motion changes the picture, the two methods' end
    states differ, and a record without a motion (refused) gets no frames or video."""
    from experiments.humanoid_table3 import media

    robot = run.robot_of(run.ROBOT)
    rec = records["bayesian"]
    plant = robot.plant()
    try:
        roll = media.record_rollout(rec, plant.joint_names)
    finally:
        plant.close()
    np.testing.assert_array_equal(roll.q, np.asarray(rec["q_path"]))
    assert roll.floating and roll.qd.shape == (roll.q.shape[0], roll.q.shape[1] - 1)
    end = float(rec["path_dt"]) * (roll.q.shape[0] - 1)
    np.testing.assert_allclose(roll.times[-1], end)
    start, last = media.render(robot, rec, [0.0, end])
    (before_last,) = media.render(robot, records["before"], [end])
    assert start.shape == (media.HEIGHT, media.WIDTH, 3)
    assert np.abs(start.astype(int) - last).mean() > 0.5  # the arm moved
    assert np.abs(before_last.astype(int) - last).mean() > 0.2  # over the wall vs behind it
    assert "q_path" not in records["damped"]
    written = media.write_media(
        robot, {"bayesian": rec, "damped": records["damped"]}, "bottle", tmp_path
    )
    assert [p.name for p in written] == ["frames_bottle.png", "bottle_bayesian.mp4"]
    assert all(p.stat().st_size > 1000 for p in written)
