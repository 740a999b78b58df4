"""Sec. V-A end to end in a reduced form (8 reproductions per case, the joint prior as
learned (× 1), and the literal-priority ablation of the two conditionings), one cell per
case as the app runs them, and the report built from the runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from experiments._app import CONF_DIR, Run
from experiments.v_a import EXPERIMENT, report, run
from wbc._io import _plain
from wbc.errors import InvalidInputError, UnknownNameError

REDUCED = ["n_reproductions=8", "prior_scales=[1.0]", "ablations=[literal]"]


def config(overrides=()):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="v_a", overrides=list(overrides))


def as_run(cfg, cell, record) -> Run:
    """A run as the app hands it to the report: config and record as plain JSON."""
    from omegaconf import OmegaConf

    plain = json.loads(json.dumps(_plain(record)))
    conf = OmegaConf.to_container(cfg, resolve=True)
    return Run(config=conf, record=plain, overrides=tuple(cell), folder=Path("."), seconds=0.0)


@pytest.fixture(scope="module")
def runs():
    base = config(REDUCED)
    out = []
    for cell in EXPERIMENT.cells(base, []):
        cfg = config([*REDUCED, *cell])
        out.append(as_run(cfg, cell, run.run_cell(cfg)))
    return out


@pytest.fixture(scope="module")
def cases(runs):
    """{case label: record (numpy arrays)}."""
    out = {}
    for r in runs:
        rec = {k: np.asarray(v) if isinstance(v, list) else v for k, v in r.record.items()}
        out[report.case_label(r.record)] = rec
    return out


def test_cells_are_the_cases_of_the_experiment():
    """The default config: the reproduction, 2 via-points × 2 prior scales, original and
    robust, and each of the 2 ablations on the reproduction and both conditionings."""
    base = config()
    cells = EXPERIMENT.cells(base, [])
    assert len(cells) == 13 == len({tuple(c) for c in cells})
    labels = {
        report.case_label(
            {
                "case": c.case,
                "via_index": c.via if c.case == "condition" else None,
                "prior_scale": c.prior_scale,
                "ablation": c.ablation,
            }
        )
        for c in (config(cell) for cell in cells)
    }
    assert "condition via 1 (joint prior × 100)" in labels
    assert "condition via 0, priority time_average" in labels
    assert {"reproduction", "original (perturbed start)", "robust (perturbed start)"} <= labels


def test_reproduction_follows_the_demonstrated_distribution(cases):
    r = cases["reproduction"]
    assert r["n_failed"] == 0
    # [m]; the standard error of a mean of 8 is up to 0.08 m / √8 ≈ 28 mm at the end of
    # the movement (the widest part)
    assert r["mean_error_avg"] < 0.04
    # the commands sampled by the controllers (rng)
    assert 0.6 < r["std_ratio_median"] < 1.2


def test_conditioned_task_passes_through_the_new_via_points(cases):
    """With the joint ProMP prior as learned: conditioning tightens the task's spread at
    0.66 s, so its priority (the spread through K_ref) outweighs the joint prior there."""
    rep = cases["reproduction"]
    for j in (0, 1):
        r = cases[f"condition via {j} (joint prior × 1)"]
        assert r["n_failed"] == 0
        assert r["via_error_mean"] < 0.03  # [m]; offsets are 0.35 m
        # the literal Σ_u/dt hardly changes with conditioning
        lit = cases[f"condition via {j}, priority literal"]
        assert lit["via_error_mean"] > 1.5 * r["via_error_mean"]
        # because the learned priority gives the conditioned task the ee acceleration near
        # 0.66 s (against 0.50 in the unconditioned reproduction, where the two primitives
        # come from the same demonstrations) and the literal one does not
        k = int(np.argmin(abs(r["share_times"] - 0.6)))
        assert r["task_share"][k] > 0.9 > 0.6 > lit["task_share"][k]
        assert 0.4 < rep["task_share"][k] < 0.6
        # the unconditioned reproduction is far from the via-point: conditioning did it
        k = int(round(0.66 / (r["times"][1] - r["times"][0])))
        assert abs(rep["mean"][k] - r["via_point"]).max() > 0.15


def test_robust_controller_recovers_from_a_perturbation(cases):
    """From the perturbed start the robust mean converges, then follows the ProMP and ends
    within 0.75 demonstrated sd of the demonstrated mean; the original ends > 5 sd off."""
    orig = cases["original (perturbed start)"]
    rob = cases["robust (perturbed start)"]
    assert rob["mean_error_avg"] < 0.3 * orig["mean_error_avg"]
    sd_end = float(np.max(np.asarray(rob["reference"]["std"])[-1]))  # [m]
    assert rob["mean_error"][-1] < 0.75 * sd_end and orig["mean_error"][-1] > 5 * sd_end


def test_report_writes_every_run_and_keeps_other_seeds_apart(runs, tmp_path):
    """The report of the runs, plus the same records under another seed's config: each
    group is its own block of rows, none dropped."""
    other = [Run({**r.config, "seed": 1}, r.record, r.overrides, r.folder, 0.0) for r in runs[:2]]
    paths = EXPERIMENT.report(config(REDUCED), [*runs, *other], tmp_path)
    for name in ("summary.json", "v_a.md", "fig3.png", "paths.png", "priority.png"):
        assert tmp_path / name in paths and (tmp_path / name).stat().st_size > 0
    table = (tmp_path / "v_a.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| bayesian")]
    assert len(rows) == len(runs) + len(other)
    assert sum("| bayesian, seed=1 |" in line for line in rows) == len(other)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [len(g["rows"]) for g in summary["groups"]] == [len(runs), len(other)]


def test_bad_config_raises_typed_errors():
    with pytest.raises(InvalidInputError) as exc:
        run.check(config([*REDUCED, "condition.time=2.0"]))
    assert exc.value.param == "condition.time"
    with pytest.raises(UnknownNameError) as exc:
        run.check(config([*REDUCED, "solver.name=nope"]))
    assert exc.value.param == "solver.name"
    with pytest.raises(UnknownNameError) as exc:
        EXPERIMENT.cells(config([*REDUCED, "ablations=[equal]"]), [])
    assert exc.value.param == "ablations[0]"
    with pytest.raises(InvalidInputError) as exc:
        run.check(config([*REDUCED, "priority=literal", "prior_scales=[100.0]"]))
    assert exc.value.param == "prior_scales[0]"
    with pytest.raises(InvalidInputError) as exc:
        run.check(config([*REDUCED, "priority=literal", "case=condition", "prior_scale=4.0"]))
    assert exc.value.param == "prior_scale"
    with pytest.raises(UnknownNameError) as exc:
        run.check(config([*REDUCED, "case=reproduce"]))
    assert exc.value.param == "case"
    with pytest.raises(InvalidInputError) as exc:
        run.check(config([*REDUCED, "case=condition", "via=2"]))
    assert exc.value.param == "via"
