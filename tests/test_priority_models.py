"""The priority-model grid (experiments/priority_models): its cells, one grid point's
record against the claims of docs/math.md §3.2, and the report with a second solver."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from experiments._app import CONF_DIR, Run
from experiments.priority_models import EXPERIMENT, check
from wbc._io import _plain
from wbc.errors import InvalidInputError, UnknownNameError


def config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="priority_models", overrides=list(overrides))


def run(*overrides) -> Run:
    cfg = config(*overrides)
    rec = json.loads(json.dumps(_plain(EXPERIMENT.run_cell(cfg, Path(".")))))
    return Run(OmegaConf.to_container(cfg, resolve=True), rec, tuple(overrides), Path("."), 0.0)


@pytest.fixture(scope="module")
def spread():
    return {s: run("priority=spread", f"solver={s}") for s in ("bayesian", "qp")}


def test_the_grid_is_every_target_ridge_and_model():
    cells = EXPERIMENT.cells(config(), [])
    assert len(cells) == 2 * 2 * 5 == len({tuple(c) for c in cells})
    assert ["cov_reg_target=isotropic", "cov_reg=0.0001", "priority=equal"] in cells


def test_spread_weighs_the_precise_primitive_and_the_loop_meets_it(spread):
    """The demonstrated variance ratio is 2500 at each precise time: the spread priority is
    > 100× tighter for the precise primitive; with robust tracking the point passes within
    2 mm of A's mean at 0.3 s and 5 mm of B's at the end."""
    r = spread["bayesian"].record
    assert r["ratio_at_0.3"] > 100 and r["ratio_at_end"] > 100
    assert r["err_A_0.3_cm_robust"] < 0.2 and r["err_B_end_cm_robust"] < 0.5


def test_report_shows_a_second_solver_as_its_own_rows(spread, tmp_path):
    """qp solves the same objective as bayesian (a second formulation): the same closed
    loop, in its own rows."""
    b, q = spread["bayesian"].record, spread["qp"].record
    np.testing.assert_allclose(q["x_robust"], b["x_robust"], atol=1e-7)
    EXPERIMENT.report(config(), list(spread.values()), tmp_path)
    table = (tmp_path / "priority_models.md").read_text()
    assert "| bayesian | diagonal | 1e-02 | spread |" in table
    assert "| qp | diagonal | 1e-02 | spread |" in table
    assert (tmp_path / "priority_models.png").stat().st_size > 0


def test_bad_grid_values_are_typed_errors():
    with pytest.raises(UnknownNameError) as e:
        check(config("priorities=[spread,accuracy]"))
    assert e.value.param == "priorities[1]"
    with pytest.raises(InvalidInputError) as e:
        check(config("cov_regs=[0.0]"))
    assert e.value.param == "cov_regs[0]"
    with pytest.raises(InvalidInputError) as e:
        check(config("dt=0.007"))
    assert e.value.param == "dt"
