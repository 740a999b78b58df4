"""Table I / Sec. IV end to end in a reduced form: strict hierarchy vs Bayesian."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.singularity import report, run
from experiments.singularity.__main__ import config
from wbc.errors import InvalidInputError, UnknownNameError

REDUCED = [
    "reaches=[2.99,3.05]",
    "lambdas=[0.01]",
    "include_config_solver=false",
    "~methods.nullspace_Minv",
    "~methods.bayesian_Minv",
]


@pytest.fixture(scope="module")
def results():
    return run.run(config(REDUCED), quiet=True)


def test_strict_hierarchy_breaks_past_the_singularity_and_bayesian_does_not(results):
    runs = results["runs"]
    ns, by = runs[(3.05, "nullspace_I")], runs[(3.05, "bayesian_I")]
    assert not by["failure"] and np.isfinite(by["peak_qdd"])
    # the strict hierarchy either blows up (caught and counted) or commands far more
    assert ns["failure"].startswith("SimulationError") or ns["peak_qdd"] > 10 * by["peak_qdd"]


def test_near_the_singularity_strict_commands_more_and_all_run(results):
    runs = results["runs"]
    assert not any(r["failure"] for (reach, _), r in runs.items() if reach == 2.99)
    assert runs[(2.99, "nullspace_I")]["peak_qdd"] > 1.05 * runs[(2.99, "bayesian_I")]["peak_qdd"]
    # damped ignores the priorities: the posture wins and the end effector stays far behind
    assert (
        runs[(2.99, "damped_0.01")]["ee_error_rms"] > 5 * runs[(2.99, "bayesian_I")]["ee_error_rms"]
    )


def test_table_and_figure_are_written(results, tmp_path):
    norms = run.pseudo_inverse_norms(results["robot"], 1e-2, np.geomspace(0.5, 1e-4, 10))
    # Table I: the un-regularised inverses grow without bound, the Bayesian one does not
    assert norms["J+"][-1] > 100 * norms["J+"][0] and norms["Bayesian"].max() < 20
    norms["lam"] = 1e-2
    summary = report.write(tmp_path, results["runs"], norms, {"test": True})
    assert (tmp_path / "singularity.png").exists() and "SimulationError" in summary["markdown"]


def test_bad_config_raises_typed_errors():
    with pytest.raises(UnknownNameError):
        run.run(config([*REDUCED, "methods.bayesian_I=[bayesian,diagonal]"]), quiet=True)
    with pytest.raises(InvalidInputError) as exc:
        run.run(config([*REDUCED, "reaches=[]"]), quiet=True)
    assert exc.value.param == "reaches"
