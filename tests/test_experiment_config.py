"""Experiment overrides checked against the config's defaults: typed one-line errors, status 2.

OmegaConf reads ``adapt=no`` as the string ``"no"`` (truthy), ``seed=abc`` as a string and
``+solver.options.eps_abss=1`` as a new key; each is refused before anything runs.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from experiments._common import compose_config
from wbc.errors import InvalidInputError, UnknownNameError

# v_d has a schema (experiments/v_d/__init__.py), checked in tests/test_v_d.py
EXPERIMENTS = ("icub_v_b", "singularity", "table3", "v_a", "v_b", "v_c")


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_default_config_passes(name):
    assert compose_config(name).experiment == name
    for solver in ("qp", "damped", "nullspace") if name == "table3" else ("qp",):
        assert compose_config(name, [f"solver={solver}"]).solver.name == solver


@pytest.mark.parametrize(
    "overrides, error, param",
    [
        (["adapt=no"], InvalidInputError, "adapt"),  # the string "no", truthy
        (["adapt=1"], InvalidInputError, "adapt"),
        (["seed=abc"], InvalidInputError, "seed"),
        (["seed=1.5"], InvalidInputError, "seed"),
        (["n_reproductions=true"], InvalidInputError, "n_reproductions"),
        (["library.n_basis=2.5"], InvalidInputError, "library.n_basis"),
        (["primitive=3"], InvalidInputError, "primitive"),
        (["prior=3"], InvalidInputError, "prior"),
        (["solver=damped", "solver.options.lam=true"], InvalidInputError, "solver.options.lam"),
        (["sed=3"], InvalidInputError, "overrides"),  # Hydra: not in the config
        (["seed=[1"], InvalidInputError, "overrides"),  # not an override
        (["+sed=3"], UnknownNameError, "sed"),
        (["+prior.kp=3.0"], UnknownNameError, "prior.kp"),
        (["+solver.options.eps_abss=1"], UnknownNameError, "solver.options.eps_abss"),
        (["solver=qp", "+solver.options.eps_abss=1"], UnknownNameError, "solver.options.eps_abss"),
        (["~seed"], InvalidInputError, "seed"),
    ],
)
def test_bad_overrides_are_typed_errors(overrides, error, param):
    with pytest.raises(error) as err:
        compose_config("table3", overrides)
    assert err.value.param == param
    assert "\n" not in str(err.value)  # one line


def test_good_overrides_pass():
    assert compose_config("table3", ["dt=1"]).dt == 1  # an integer is a number
    assert compose_config("table3", ["adapt=false"]).adapt is False
    c = compose_config("table3", ["solver=damped", "solver.options.lam=1e-4"])
    assert c.solver.options.lam == 1e-4
    # An option of the solver that its yaml does not list: the solver checks it.
    assert compose_config("table3", ["+solver.options.max_condition=1e8"]).solver.options
    # A backend's own settings go in backend_options (qp only).
    c = compose_config("table3", ["solver=qp", "+solver.options.backend_options.eps_abs=1e-9"])
    assert c.solver.options.backend_options.eps_abs == 1e-9
    with pytest.raises(UnknownNameError):  # bayesian has no backend
        compose_config("table3", ["+solver.options.backend_options.eps_abs=1e-9"])


def test_named_entries_may_be_added_and_removed():
    """``methods`` and ``case_defs`` are mappings of named entries of one form: an entry may
    be removed (``~``) or added (``+``), checked against its siblings."""
    c = compose_config("singularity", ["~methods.bayesian_Minv", "+methods.qp_I=[qp,identity]"])
    assert "bayesian_Minv" not in c.methods and list(c.methods.qp_I) == ["qp", "identity"]
    with pytest.raises(InvalidInputError) as err:
        compose_config("singularity", ["+methods.qp_I=[qp,1]"])
    assert err.value.param == "methods.qp_I[1]"
    with pytest.raises(InvalidInputError) as err:
        compose_config("singularity", ["lambdas=[a]"])
    assert err.value.param == "lambdas[0]"


@pytest.mark.parametrize(
    "override, message",
    [
        ("seed=abc", "error: seed: expected an integer"),
        ("sed=3", "error: overrides: Could not override 'sed'"),
        ("adapt=no", "error: adapt: expected a boolean"),
    ],
)
def test_table3_driver_one_line_error_status_2(tmp_path, capsys, override, message):
    from experiments.table3.__main__ import main

    assert main(["--out", str(tmp_path), "--reproductions", "1", override]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "library").exists()  # nothing was started


def test_hydra_entry_refuses_an_unknown_option_and_caches_nothing(tmp_path):
    """``+solver.options.eps_abss=1`` went to the backend, failed every tick and was saved as
    a failed reproduction with status 0; now it stops before anything runs."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.table3.run",
            "solver=qp",
            "+solver.options.eps_abss=1",
            f"out={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "solver.options.eps_abss: unknown name 'eps_abss'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()
