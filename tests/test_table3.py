"""Table III end to end in a reduced form: the qualitative result it exists to show."""

from __future__ import annotations

import numpy as np
import pytest

from experiments._common import compose_config
from experiments.table3 import library, report, run, scene
from wbc.errors import InvalidInputError, UnknownNameError
from wbc.robots import get_robot


def cfg(tmp_path, *overrides):
    return compose_config("table3", [f"out={tmp_path}", "n_reproductions=1", *overrides])


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """One reproduction of the bottle primitive per method (library of 6 demonstrations)."""
    out = tmp_path_factory.mktemp("table3")
    runs = {}
    for ov in (
        ["adapt=false"],
        ["solver=bayesian"],
        ["solver=qp"],
        ["solver=nullspace"],
        ["solver=damped", "solver.options.lam=1e-4"],
    ):
        c = cfg(out, "primitive=bottle", "library.n_demos=6", *ov)
        runs[("bottle", run.run_key(c))] = run.run(c, quiet=True)
    return out, runs


def test_prioritised_avoidance_primitive_adapts_the_library(results):
    _, runs = results
    by = {key.split("__")[0]: recs[0] for (_, key), recs in runs.items()}
    assert by["before"]["contact"] is True  # the library primitive alone hits the wall
    for method in ("bayesian", "qp"):  # combined with the avoidance primitive: no contact,
        assert by[method]["contact"] is False  # and on target
        assert by[method]["final_error_cm"] < 1.0
    np.testing.assert_allclose(
        by["qp"]["final_error_cm"], by["bayesian"]["final_error_cm"], atol=1e-3
    )  # same objective, no limits: the same motion
    # fixed priorities cannot do it: both standard approaches end far from the target
    assert by["damped"]["final_error_cm"] > 2.0
    assert by["nullspace"]["final_error_cm"] > 2.0


def test_summary_has_the_documented_rows(results):
    out, runs = results
    summary = report.write(out, runs, {"test": True})
    rows = {(r["primitive"], r["method"]): r for r in summary["rows"]}
    assert set(rows) == {("bottle", m) for m in report.METHODS}
    for r in rows.values():
        assert set(r) >= {
            "primitive",
            "method",
            "avoidance_rate",
            "final_error_cm_mean",
            "final_error_cm_std",
            "n_reproductions",
        }
    assert rows[("bottle", "damped")]["lam"] == 1e-4
    assert (out / "summary.json").exists() and (out / "paths.png").exists()
    assert "Before adaptation" in (out / "table3.md").read_text()


def test_a_finished_reproduction_is_not_redone(results, monkeypatch):
    out, _ = results
    c = cfg(out, "primitive=bottle", "library.n_demos=6", "solver=bayesian")
    monkeypatch.setattr(run, "reproduce", lambda *a: pytest.fail("recomputed a saved run"))
    (rec,) = run.run(c, quiet=True)
    assert rec["contact"] is False


def test_library_demonstrations_are_seeded_and_differ():
    robot = get_robot("panda")
    a = library.demonstrations(robot, "peg", 2, np.random.default_rng(1))
    b = library.demonstrations(robot, "peg", 2, np.random.default_rng(1))
    np.testing.assert_array_equal(a[0].q, b[0].q)
    assert np.linalg.norm(a[0].x[-1] - a[1].x[-1]) > 1e-3  # different objects
    goal = a[0].context["target"]
    np.testing.assert_allclose(a[0].x[-1], goal, atol=1e-9)


def test_malformed_config(tmp_path):
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg(tmp_path, "primitive=vase"))
    assert e.value.param == "primitive"
    with pytest.raises(InvalidInputError) as e:
        run.check_config(cfg(tmp_path, "n_reproductions=0"))
    assert e.value.param == "n_reproductions"
    with pytest.raises(UnknownNameError) as e:
        run.check_config(cfg(tmp_path, "solver.name=simplex"))
    assert e.value.param == "solver.name"


def test_scene_targets_are_in_the_area():
    rng = np.random.default_rng(0)
    for _ in range(20):
        obj = scene.sample_object(rng)
        assert np.all(np.abs(obj - scene.AREA_CENTER) <= scene.AREA_HALF)


def test_command_line_entry_point_composes_the_config(tmp_path):
    """``python -m experiments.table3.run``: Hydra finds the configs and a bad value is a
    one-line error with status 2 (no simulation is started)."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "experiments.table3.run", "primitive=vase", f"out={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "primitive: unknown name 'vase'" in proc.stderr


def test_a_saved_reproduction_of_another_config_is_redone(results):
    out, _ = results
    c = cfg(out, "primitive=bottle", "library.n_demos=6", "solver=bayesian", "seed=7")
    calls = []
    real = run.reproduce

    def counting(*a):
        calls.append(a[-1])
        return real(*a)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run, "reproduce", counting)
        (rec,) = run.run(c, quiet=True)
    assert calls == [0]  # seed 7 is not the saved seed 0: computed anew
    (seed0,) = run.run(
        cfg(out, "primitive=bottle", "library.n_demos=6", "solver=bayesian"), quiet=True
    )
    assert not np.allclose(rec["object"], seed0["object"])  # another object: really redone
