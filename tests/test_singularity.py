"""Table I / Sec. IV end to end in a reduced form: strict hierarchy vs Bayesian, and the
Σ_q = I against M⁻¹ weighting where the tasks leave joints free (7-link arm)."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException

from experiments._app import CONF_DIR
from experiments.singularity import EXPERIMENT, report, run
from wbc.errors import InvalidInputError, UnknownNameError


def config(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="singularity", overrides=list(overrides))


def run_all(overrides) -> dict:
    """Every cell of the reduced experiment, as the app runs them (one config per cell)."""
    base = config(overrides)
    runs, robots = {}, {}
    for cell in EXPERIMENT.cells(base, []):
        cfg = config([*overrides, *cell])
        runs[(cfg.case, cfg.reach, cfg.method)] = run.run_cell(cfg)
        spec = cfg.case_defs[cfg.case].robot
        robots[str(cfg.case)] = run.robot_of(spec.name, dict(spec.options))
    return {"runs": runs, "robots": robots}


REDUCED = [
    "cases=[planar3]",
    "case_defs.planar3.reaches=[2.99,3.05]",
    "lambdas=[0.01]",
    "include_config_solver=false",
    "~methods.nullspace_Minv",
    "~methods.bayesian_Minv",
]
#: the 7-link arm at 6.97 m (of 7): 2 + 1 task rows, 4 joints left to the prior metric
REDUCED7 = [
    "cases=[planar7]",
    "case_defs.planar7.reaches=[6.97]",
    "lambdas=[0.01]",
    "include_config_solver=false",
    "~methods.bayesian_I",
    "~methods.bayesian_Minv",
]


@pytest.fixture(scope="module")
def results():
    return run_all(REDUCED)


@pytest.fixture(scope="module")
def results7():
    return run_all(REDUCED7)


def test_strict_hierarchy_breaks_past_the_singularity_and_bayesian_does_not(results):
    runs = results["runs"]
    ns, by = runs[("planar3", 3.05, "nullspace_I")], runs[("planar3", 3.05, "bayesian_I")]
    assert not by["failure"] and np.isfinite(by["peak_qdd"])
    # the strict hierarchy either blows up (caught and counted) or commands far more
    assert ns["failure"].startswith("SimulationError") or ns["peak_qdd"] > 10 * by["peak_qdd"]


def test_near_the_singularity_strict_commands_more_and_all_run(results):
    runs = {(reach, m): r for (_, reach, m), r in results["runs"].items()}
    assert not any(r["failure"] for (reach, _), r in runs.items() if reach == 2.99)
    # observed peak |q̈| 13.5 (strict) against 9.5 rad/s² (bayesian)
    assert runs[(2.99, "nullspace_I")]["peak_qdd"] > 1.05 * runs[(2.99, "bayesian_I")]["peak_qdd"]
    # damped ignores the priorities: the posture wins and the end effector stays far behind
    # (observed 110 against 11 mm rms); bayesian weighs the end effector by its priority
    assert (
        runs[(2.99, "damped_0.01")]["ee_error_rms"] > 5 * runs[(2.99, "bayesian_I")]["ee_error_rms"]
    )


def test_weighting_changes_the_strict_solution_on_the_redundant_arm(results7):
    runs = results7["runs"]
    ident, inert = runs[("planar7", 6.97, "nullspace_I")], runs[("planar7", 6.97, "nullspace_Minv")]
    assert not ident["failure"] and not inert["failure"]
    # full run: peak |τ| 1225 (Σ_q = I) against 284 N m (M⁻¹), rms τ 170 against 113 N m
    assert inert["peak_tau"] < 0.5 * ident["peak_tau"]
    assert inert["tau_rms"] < 0.85 * ident["tau_rms"]
    # M⁻¹ moves the heavy base less (peak |q̈| of joint 1: 9.5 against 36.3 rad/s²) and
    # shifts the motion towards the light distal joints: joint 7 over joint 1, 1.8 against 0.4
    qi, qm = np.asarray(ident["peak_qdd_per_joint"]), np.asarray(inert["peak_qdd_per_joint"])
    assert qm[0] < 0.5 * qi[0] and qm[-1] / qm[0] > 2 * qi[-1] / qi[0]
    # both keep the priorities: the end effector within 10 cm rms (observed 11, 16 mm), the
    # middle joint held (0.001 rad)
    for r in (ident, inert):
        assert r["ee_error_rms"] < 0.1 and r["task2_error_rms"] < 0.01


def test_table_and_figure_are_written(results, results7, tmp_path):
    norms = {}
    for case, robot in {**results["robots"], **results7["robots"]}.items():
        norms[case] = run.pseudo_inverse_norms(robot, 1e-2, np.geomspace(0.5, 1e-4, 10))
        norms[case]["lam"] = 1e-2
    nm = norms["planar3"]
    # Table I: the un-regularised inverses grow without bound, the Bayesian one does not
    assert nm["J+"][-1] > 100 * nm["J+"][0] and nm["Bayesian"].max() < 20
    runs = {**results["runs"], **results7["runs"]}
    summary = report.write(tmp_path, runs, norms, {"test": True})
    assert (tmp_path / "singularity.png").exists() and "SimulationError" in summary["markdown"]
    assert {r["case"] for r in summary["rows"]} == {"planar3", "planar7"}
    assert "nullspace_Minv" in summary["weighting_markdown"]


def test_bad_config_raises_typed_errors():
    with pytest.raises(UnknownNameError):
        run_all([*REDUCED, "methods.bayesian_I=[bayesian,diagonal]"])
    with pytest.raises(InvalidInputError) as exc:
        run_all([*REDUCED, "case_defs.planar3.reaches=[]"])
    assert exc.value.param == "case_defs.planar3.reaches"
    with pytest.raises(UnknownNameError):
        run_all([*REDUCED, "cases=[planar5]"])
    with pytest.raises(HydraException, match="robust"):  # the schema: a boolean
        config([*REDUCED, "task1.robust=maybe"])
