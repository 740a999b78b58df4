"""Humanoid Table III in a reduced form: one object, the library primitive alone against the
library combined with the avoidance primitive (bayesian), on the standing iCub in MuJoCo;
the report's rows against the records they come from."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from experiments._app import CONF_DIR, Run
from experiments.humanoid_table3 import EXPERIMENT, library, report, run, scene
from wbc.errors import InvalidInputError, UnknownNameError

ROW_KEYS = {
    "primitive": str,
    "method": str,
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
    """One reproduction (bottle, object 0) before adaptation and under bayesian, and the
    damped cell; the library learned by the experiment's prepare step."""
    EXPERIMENT.prepare(config(out))
    recs = {}
    for method, solver in (("before", "bayesian"), ("bayesian", "bayesian"), ("damped", "damped")):
        cell = ["primitive=bottle", f"method={method}", f"solver={solver}", "rep=0"]
        recs[method] = EXPERIMENT.run_cell(config(out, cell), out)
    return recs


def test_cells_cover_primitives_methods_reps(out):
    cfg = config(out, ["n_reproductions=2", "primitives=[peg,button]"])
    cells = EXPERIMENT.cells(cfg, [])
    methods = run.methods_available()
    assert "damped" in methods and methods[0] == "before"
    # damped is refused by the controller: one cell per primitive, not one per reproduction
    assert len(cells) == 2 * (2 * (len(methods) - 1) + 1)
    assert ["primitive=peg", "method=before", "solver=bayesian", "rep=1"] in cells
    assert ["primitive=button", "method=qp", "solver=qp", "rep=0"] in cells
    if "placo" in methods:  # the peer uses no wbc solver
        assert ["primitive=peg", "method=placo", "rep=1"] in cells


def test_domain_checks(out):
    with pytest.raises(UnknownNameError, match="primitive"):
        run.check_config(config(out, ["primitive=cup"]))
    with pytest.raises(UnknownNameError, match="methods"):
        run.check_config(config(out, ["methods=[before,lqr]"]))
    with pytest.raises(InvalidInputError, match="solver"):
        run.check_config(config(out, ["method=qp", "solver=bayesian"]))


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


def test_damped_is_refused_with_the_reason(records):
    rec = records["damped"]
    assert rec["refused"].startswith("InvalidInputError: solver:")
    assert "floating base" in rec["refused"]


def test_summary_rows_fit_the_schema(out, records, tmp_path):
    runs = []
    for i, (method, rec) in enumerate(records.items()):
        cfg = {"primitive": "bottle", "method": method, "rep": 0, "seed": 0, "methods": []}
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
    rows = {r["method"]: r for r in summary["rows"]}
    assert set(rows) == {"before", "bayesian", "damped"}
    for name in ("before", "bayesian"):
        for key, typ in ROW_KEYS.items():
            assert isinstance(rows[name][key], typ), (name, key)
    b = rows["bayesian"]
    errs = [records["bayesian"]["final_error_cm"], 3.0]
    assert b["n_reproductions"] == 2 and b["avoidance_rate"] == 0.5
    assert b["final_error_cm_mean"] == pytest.approx(np.mean(errs))
    assert b["final_error_cm_std"] == pytest.approx(np.std(errs))
    assert rows["before"]["avoidance_rate"] == 0.0 and rows["before"]["fall_rate"] == 0.0
    d = rows["damped"]
    assert d["n_reproductions"] == 0 and d["avoidance_rate"] is None
    assert d["status"].startswith("refused:")
