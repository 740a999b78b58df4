"""Sec. V-A end to end in a reduced form (8 reproductions per case, the joint prior as
learned (× 1), and the literal-priority ablation of the two conditionings)."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.v_a import report, run
from experiments.v_a.__main__ import config
from wbc.errors import InvalidInputError, UnknownNameError

REDUCED = ["n_reproductions=8", "condition.prior_scales=[1.0]", "ablations=[literal]"]


@pytest.fixture(scope="module")
def results():
    return run.run(config(REDUCED), quiet=True)


def test_reproduction_follows_the_demonstrated_distribution(results):
    r = results["cases"]["reproduction"]
    assert r["n_failed"] == 0
    # [m]; observed 12.5 mm (11 mm with 20 reproductions); the standard error of a mean of 8
    # is up to 0.08 m / √8 ≈ 28 mm at the end of the movement (the widest part)
    assert r["mean_error_avg"] < 0.04
    # the commands sampled by the controllers (rng): observed 0.71 (0.85 with 20)
    assert 0.6 < r["std_ratio_median"] < 1.2


def test_conditioned_task_passes_through_the_new_via_points(results):
    """With the joint ProMP prior as learned: conditioning tightens the task's spread at
    0.66 s, so its priority (the spread through K_ref) outweighs the joint prior there."""
    for j in (0, 1):
        r = results["cases"][f"condition_{j}_scale1"]
        assert r["n_failed"] == 0
        assert r["via_error_mean"] < 0.03  # [m]; observed 19.5, 20.1 mm; offsets are 0.35 m
        # the literal Σ_u/dt hardly changes with conditioning: observed 45, 75 mm
        lit = results["cases"][f"condition_{j}_scale1_literal"]
        assert lit["via_error_mean"] > 1.5 * r["via_error_mean"]
        # because the learned priority gives the conditioned task the ee acceleration near
        # 0.66 s (share observed 0.99, against 0.50 in the unconditioned reproduction, where
        # the two primitives come from the same demonstrations) and the literal one does not
        # (observed 0.48)
        k = int(np.argmin(abs(results["share_times"] - 0.6)))
        assert r["task_share"][k] > 0.9 > 0.6 > lit["task_share"][k]
        assert 0.4 < results["cases"]["reproduction"]["task_share"][k] < 0.6
        # the unconditioned reproduction is far from the via-point: conditioning did it
        k = int(round(0.66 / (results["times"][1] - results["times"][0])))
        far = abs(results["cases"]["reproduction"]["mean"][k] - r["via_point"]).max()
        assert far > 0.15


def test_robust_controller_recovers_from_a_perturbation(results):
    """From the perturbed start the robust mean converges (4 mm at 0.5 s), then the bundle,
    collapsed onto one path, follows the ProMP from there and ends 46 mm (37 mm with 20
    reproductions) from the demonstrated mean, half of the demonstrated sd there (≈ 85 mm);
    the original ends 0.81 m off (≈ 10 sd)."""
    orig, rob = results["cases"]["original"], results["cases"]["robust"]
    assert rob["mean_error_avg"] < 0.3 * orig["mean_error_avg"]  # observed 28 vs 298 mm
    sd_end = float(results["reference"]["std"][-1].max())  # [m]
    assert rob["mean_error"][-1] < 0.75 * sd_end and orig["mean_error"][-1] > 5 * sd_end


def test_summary_and_figures_are_written(results, tmp_path):
    summary = report.write(tmp_path, results, {"solver": {"name": "bayesian"}})
    assert (tmp_path / "summary.json").exists() and (tmp_path / "fig3.png").exists()
    assert (tmp_path / "priority.png").exists()
    assert "reproduction" in summary["markdown"]


def test_bad_config_raises_typed_errors():
    with pytest.raises(InvalidInputError) as exc:
        run.run(config([*REDUCED, "condition.time=2.0"]), quiet=True)
    assert exc.value.param == "condition.time"
    with pytest.raises(UnknownNameError):
        run.run(config([*REDUCED, "solver.name=nope"]), quiet=True)
    with pytest.raises(UnknownNameError) as exc:
        run.run(config([*REDUCED, "ablations=[equal]"]), quiet=True)
    assert exc.value.param == "ablations"
    with pytest.raises(InvalidInputError) as exc:
        run.run(
            config([*REDUCED, "priority=literal", "condition.prior_scales=[100.0]"]), quiet=True
        )
    assert exc.value.param == "condition.prior_scales"
