"""The LASA experiment (experiments/lasa_demo): one shape's cell, its report, its errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from experiments._app import CONF_DIR, Run
from experiments.lasa_demo import EXPERIMENT, check
from wbc._io import _plain
from wbc.errors import UnknownNameError


def config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="lasa_demo", overrides=list(overrides))


@pytest.fixture(scope="module")
def angle():
    cfg = config("shape=Angle", "n_rollouts=200", "dt=0.002")
    rec = json.loads(json.dumps(_plain(EXPERIMENT.run_cell(cfg, Path(".")))))
    return OmegaConf.to_container(cfg, resolve=True), rec


def test_rollouts_reproduce_the_learned_distribution(angle):
    """Monte Carlo (200 closed-loop rollouts) against the ProMP's analytic marginals: the
    mean within 0.3 sd (the standard error of a mean of 200 is 0.07 sd), the sd within 20 %
    (the standard error of an sd of 200 is 5 %), and the demonstrations inside ±2σ."""
    _, r = angle
    assert r["shape"] == "Angle" and r["n_demos"] == 7
    assert r["mean_error_in_sd"] < 0.3
    assert 0.8 < r["sd_ratio_min"] <= r["sd_ratio_max"] < 1.2
    assert r["demo_within_2sd"] > 0.9


def test_cells_and_report_keep_every_run(angle, tmp_path):
    conf, rec = angle
    assert EXPERIMENT.cells(config("shapes=[Angle,Sine]"), []) == [["shape=Angle"], ["shape=Sine"]]
    runs = [
        Run(conf, rec, ("shape=Angle",), Path("a"), 0.0),
        Run({**conf, "n_basis": 12}, rec, ("shape=Angle",), Path("b"), 0.0),
    ]
    paths = EXPERIMENT.report(config(), runs, tmp_path)
    assert {p.name for p in paths} == {"summary.json", "lasa.md", "lasa.png"}
    table = (tmp_path / "lasa.md").read_text()
    assert "| n_basis=20 | Angle |" in table and "| n_basis=12 | Angle |" in table
    assert len(json.loads((tmp_path / "summary.json").read_text())["rows"]) == 2


def test_unknown_shape_is_a_typed_error():
    with pytest.raises(UnknownNameError) as e:
        check(config("shape=Circle"))
    assert e.value.param == "shape"
    with pytest.raises(UnknownNameError) as e:
        EXPERIMENT.cells(config("shapes=[Angle,Circle]"), [])
    assert e.value.param == "shapes[1]"
