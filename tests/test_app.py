"""The experiment app (experiments/_app.py, hydra_plugins/wbc_experiments): one command
line, results keyed by their config, sweeps that keep every seed, resume, report.

The experiment driven here is the real ``singularity`` one, reduced to two fast cells per
seed (bayesian and damped on the 3-link arm near full extension)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from experiments import _app
from wbc.errors import FileFormatError, UnknownNameError

ROOT = Path(__file__).resolve().parents[1]
#: In-process, one cell after another: for the tests that are not about parallel runs.
SERIAL = "hydra/launcher=basic"
SMALL = [
    "cases=[planar3]",
    "case_defs.planar3.reaches=[2.99]",
    "lambdas=[0.01]",
    "include_config_solver=false",
    "~methods.nullspace_I",
    "~methods.nullspace_Minv",
    "~methods.bayesian_Minv",
    "hydra.launcher.n_jobs=2",
]


def app(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "experiments", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def records(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*/record.json"))]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A two-seed sweep, launched twice at once on the same folder (two drivers, each with
    two joblib workers): every cell computed once, none corrupted, both seeds kept."""
    out = tmp_path_factory.mktemp("sweep")
    args = ["singularity", "-m", "seed=0,1", *SMALL, f"out={out}"]
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "experiments", *args]
    procs = [
        subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (o, e) in zip(procs, outs):
        assert p.returncode == 0, (o.decode(), e.decode())
    return out, [o.decode() for o, _ in outs]


def test_a_parallel_two_seed_sweep_keeps_both_seeds_intact(swept):
    out, _ = swept
    exp = _app.get_experiment("singularity")
    runs = _app.load_runs(out, exp)  # each one's digest and format checked
    assert len(runs) == 4 == len(records(out))  # 2 seeds × (bayesian_I, damped_0.01)
    assert sorted((r.config["seed"], r.config["method"]) for r in runs) == [
        (0, "bayesian_I"),
        (0, "damped_0.01"),
        (1, "bayesian_I"),
        (1, "damped_0.01"),
    ]
    by = {(r.config["seed"], r.config["method"]): r.record for r in runs}
    # seed 1 draws other demonstrations: another primitive, another result (not a copy)
    assert by[0, "bayesian_I"]["ee_error_rms"] != by[1, "bayesian_I"]["ee_error_rms"]
    # a folder is named by its config: recomputing the name from the record finds it
    for r in runs:
        assert r.folder.name.endswith(exp.folder_name(r.config)[-_app.HASH_CHARS :])
        assert (r.folder / ".hydra" / "config.yaml").exists()  # Hydra's record of the job
    summary = json.loads((out / "summary.json").read_text())
    methods = sorted(row["method"] for row in summary["rows"])
    assert methods == [
        "bayesian_I (seed=0)",
        "bayesian_I (seed=1)",
        "damped_0.01 (seed=0)",
        "damped_0.01 (seed=1)",
    ]


def test_the_second_driver_reused_what_the_first_computed(swept):
    _, logs = swept
    # the lock makes one driver wait for the other's cell and then reuse it: 4 cells
    # computed in all (a cell's record says how long it took when it was computed)
    reused = sum(log.count("(reused)") for log in logs)
    assert reused == 4, logs


def test_a_rerun_reuses_and_fresh_recomputes(swept, tmp_path):
    out, _ = swept
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/record.json")}
    proc = app("singularity", "-m", "seed=0,1", *SMALL, f"out={out}")
    assert proc.stdout.count("(reused)") == 4
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/record.json")} == before
    fresh = tmp_path / "fresh"
    app("singularity", *SMALL, f"out={fresh}")
    proc = app("singularity", "--fresh", *SMALL, f"out={fresh}")
    assert "(reused)" not in proc.stdout and len(records(fresh)) == 2


def test_a_tampered_record_is_recomputed_and_report_rebuilds(swept, tmp_path):
    out, _ = swept
    exp = _app.get_experiment("singularity")
    run = _app.load_runs(out, exp)[0]
    doc = json.loads((run.folder / "record.json").read_text())
    doc["record"]["ee_error_rms"] = 0.0  # edited by hand: the digest no longer matches
    (run.folder / "record.json").write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match="digest"):
        _app.read_run(run.folder, exp)
    assert len(_app.load_runs(out, exp)) == 3  # skipped, with a warning
    proc = app("singularity", "-m", "seed=0,1", *SMALL, f"out={out}")
    assert proc.stdout.count("(reused)") == 3
    assert _app.read_run(run.folder, exp).record["ee_error_rms"] > 0
    (out / "summary.json").unlink()
    proc = app("singularity", "report", *SMALL[:-1], f"out={out}")
    assert (out / "summary.json").exists() and "4 runs" in proc.stdout


def test_one_cell_and_its_folder(tmp_path):
    proc = app("singularity", "cell", *SMALL, "method=damped_0.01", f"out={tmp_path}")
    assert "damped_0.01" in proc.stdout
    (rec,) = records(tmp_path)
    assert rec["config"]["method"] == "damped_0.01" and rec["experiment"] == "singularity"
    exp = _app.get_experiment("singularity")
    # the keys out of the key do not change the folder; anything else does
    c = rec["config"]
    assert exp.folder_name(c) == exp.folder_name({**c, "out": "elsewhere", "cases": ["x"]})
    assert exp.folder_name(c) != exp.folder_name({**c, "dt": 0.001})
    other = json.loads(json.dumps(c))
    other["spec"]["options"]["lam"] = 0.02  # the cell's own method
    assert exp.folder_name(c)[-12:] != exp.folder_name(other)[-12:]
    # what only lists the cells (the other methods, λ, the configured solver) is no part
    other = json.loads(json.dumps(c))
    other["lambdas"], other["solver"]["name"] = [0.01, 0.1], "qp"
    assert exp.folder_name(c) == exp.folder_name(other)


def test_report_of_an_empty_folder_is_an_error(tmp_path):
    proc = app("singularity", "report", f"out={tmp_path}", check=False)
    assert proc.returncode == 2 and "no finished singularity run" in proc.stderr


@pytest.mark.parametrize(
    "override, message",
    [
        ("sed=3", "sed"),  # not a key of the schema
        ("seed=abc", "seed"),  # not an integer
        ("task1.robust=maybe", "robust"),  # not a boolean
        ("dt=fast", "dt"),
        ("+prior.kp=3.0", "prior.kp"),  # Hydra's + adds keys even to a structured config
        ("~seed", "seed"),  # and ~ removes them
    ],
)
def test_bad_overrides_are_refused_by_the_schema_before_anything_runs(override, message, tmp_path):
    proc = app("singularity", override, f"out={tmp_path}", check=False)
    assert proc.returncode != 0 and message in proc.stderr
    assert not (tmp_path / "runs").exists()


def test_a_config_error_is_one_line_and_runs_nothing(tmp_path):
    # an unknown prior weighting: refused when the cells are made, before any is launched
    proc = app(
        "singularity", *SMALL, "+methods.odd=[nullspace,diagonal]", f"out={tmp_path}", check=False
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "error: methods.odd: unknown name 'diagonal'" in proc.stderr
    assert not records(tmp_path)


def test_a_failing_cell_is_reported_and_the_others_go_on(tmp_path):
    # planar3's start posture has one angle for three joints: its cells fail in run_cell;
    # planar7's still run and are reported
    proc = app(
        "singularity",
        *SMALL,
        "cases=[planar3,planar7]",
        "case_defs.planar3.q_start=[1.0]",
        "case_defs.planar7.reaches=[6.97]",
        f"out={tmp_path}",
        check=False,
    )
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("FAILED") == 2 and "q_start" in proc.stderr
    assert sorted(r["config"]["case"] for r in records(tmp_path)) == ["planar7", "planar7"]
    assert (tmp_path / "summary.json").exists()


def test_help_and_cfg_name_the_experiment_and_run_nothing(tmp_path):
    proc = app("singularity", "--help")
    assert "== singularity ==" in proc.stdout and "Table I" in proc.stdout
    assert "solver:" in proc.stdout  # the config groups
    assert "== Fields ==" in proc.stdout and "seed: the experiment's random seed" in proc.stdout
    proc = app("singularity", "--cfg", "job", f"out={tmp_path}")
    assert "case_defs:" in proc.stdout and not (tmp_path / "runs").exists()
    proc = app("nonexistent", check=False)
    assert proc.returncode == 2 and "singularity" in proc.stderr
    assert "singularity" in _app.available_experiments()
    with pytest.raises(UnknownNameError):
        _app.get_experiment("nonexistent")


@dataclass
class _Inner:
    gain: float = 1.0  # [1/s] inner gain


@dataclass
class _Commented(_app.ExperimentConfig):
    # two lines
    # above the field
    alpha: int = 1  # and one beside it
    beta: int = 2
    inner: _Inner = field(default_factory=_Inner)  # the inner block
    seed: int = 3  # overridden: this seed
    gamma: list[int] = field(default_factory=lambda: [1, 2])  # after the closing parenthesis


def test_field_comments_are_read_from_the_schema_source():
    got = dict(_app.field_comments(_Commented))
    assert got == {
        "experiment": "the experiment's name (set by Experiment)",
        "out": "output folder (default results/<name>): runs go to <out>/runs/",
        "seed": "overridden: this seed",
        "alpha": "two lines above the field and one beside it",
        "inner": "the inner block",
        "inner.gain": "[1/s] inner gain",
        "gamma": "after the closing parenthesis",
    }


def test_variant_labels_name_only_what_differs():
    def run(**config):
        return _app.Run(config=config, record={}, overrides=(), folder=Path("."), seconds=0.0)

    runs = [
        run(method="a", seed=0, solver={"name": "qp", "options": {"backend": "daqp"}}),
        run(method="b", seed=0, solver={"name": "qp", "options": {"backend": "daqp"}}),
        run(method="a", seed=0, solver={"name": "qp", "options": {"backend": "osqp"}}),
        run(method="a", seed=1, solver={"name": "qp", "options": {"backend": "daqp"}}),
    ]
    assert _app.variant_labels(runs, ["method"]) == [
        "seed=0 solver.options.backend=daqp",
        "seed=0 solver.options.backend=daqp",
        "seed=0 solver.options.backend=osqp",
        "seed=1 solver.options.backend=daqp",
    ]
    assert _app.variant_labels(runs[:2], ["method"]) == ["", ""]


def test_a_local_ray_cluster_runs_a_tiny_sweep(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="the ray extra")
    proc = app(
        "singularity",
        "-m",
        "seed=0,1",
        *SMALL[:-1],
        "~methods.bayesian_I",
        "hydra/launcher=ray",
        "+hydra.launcher.ray.init.num_cpus=2",
        f"out={tmp_path}",
    )
    assert "RayLauncher" in proc.stdout
    assert sorted(r["config"]["seed"] for r in records(tmp_path)) == [0, 1]


def test_every_library_error_pickles_with_its_attributes():
    """A cell's error crosses from a worker to its driver."""
    import pickle

    from wbc import errors

    cases = [
        errors.InvalidInputError("dt", "expected a positive number"),
        errors.ShapeError("J", "expected (2, 4)"),
        errors.UnknownNameError("solver", "qq", ["qp", "bayesian"], "see available_solvers()"),
        errors.FileFormatError("/x/record.json", "truncated"),
        errors.SolverError("no", status="inaccurate", backend="daqp"),
        errors.SolverTimeoutError("slow", elapsed=2.0, time_limit=1.0),
        errors.SimulationError("nan"),
    ]
    for exc in cases:
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)
        assert back.__dict__ == exc.__dict__
    assert pickle.loads(pickle.dumps(cases[2])).known == ["bayesian", "qp"]


@pytest.mark.parametrize(
    "override, param",
    [
        ("+solver.options.eps_abss=1", "solver.options.eps_abss"),  # bayesian has no such
        ("solver.name=qq", "solver.name"),
    ],
)
def test_a_solver_option_that_is_not_the_solvers_stops_before_anything_runs(
    override, param, tmp_path
):
    proc = app("singularity", *SMALL, override, f"out={tmp_path}", check=False)
    assert proc.returncode == 2 and f"error: {param}: unknown name" in proc.stderr
    assert not records(tmp_path)


def test_check_solvers_knows_backend_options():
    _app.check_solvers({"solver": {"name": "qp", "options": {"backend_options": {"eps": 1}}}})
    with pytest.raises(UnknownNameError, match="backend_options") as err:
        _app.check_solvers({"a": {"solver": {"name": "qp", "options": {"eps_abs": 1e-9}}}})
    assert err.value.param == "a.solver.options.eps_abs"


def test_the_worked_example_of_docs_experiments_runs_as_written(tmp_path):
    text = (ROOT / "docs" / "experiments.md").read_text()
    code = text.split("<!-- worked-example -->\n```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "mylab").mkdir()
    (tmp_path / "mylab" / "__init__.py").write_text("")
    (tmp_path / "mylab" / "reach.py").write_text(code)
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}

    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "experiments", "mylab.reach", *args],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )

    out = tmp_path / "out"
    proc = run("gains=[1,3]", f"out={out}", "hydra.launcher.n_jobs=2")
    assert proc.returncode == 0, proc.stderr
    table = (out / "reach.md").read_text()
    # x(T) = 1 - exp(-k T), T = 1 s: the analytic value, not the code's own
    assert f"| 1 | {1 - math.exp(-1):.3f} |" in table and f"| 3 | {1 - math.exp(-3):.3f} |" in table
    proc = run("gains=[1,3]", f"out={out}", "hydra.launcher.n_jobs=2")
    assert proc.stdout.count("(reused)") == 2
    proc = run("gain=fast", f"out={out}")
    assert proc.returncode != 0 and "gain" in proc.stderr


def test_the_same_cell_is_found_by_any_overrides_verb_or_list(tmp_path):
    """A cell's folder is found by its config's hash, whatever reached it: the overrides in
    another order, the cell verb, a longer λ list (the other cells' own)."""
    small = [o for o in SMALL if not o.startswith("hydra.")]
    app("singularity", *small, SERIAL, f"out={tmp_path}")
    assert len(records(tmp_path)) == 2
    proc = app("singularity", *small[::-1], SERIAL, f"out={tmp_path}")
    assert proc.stdout.count("(reused)") == 2
    proc = app(
        "singularity",
        "cell",
        *small,
        SERIAL,
        "method=damped_0.01",
        "spec.solver=damped",
        "++spec.options.lam=0.01",
        f"out={tmp_path}",
    )
    assert proc.stdout.count("(reused)") == 1, proc.stdout
    proc = app("singularity", *small, SERIAL, "lambdas=[0.01,0.1]", f"out={tmp_path}")
    assert proc.stdout.count("(reused)") == 2 and len(records(tmp_path)) == 3
    # cell --fresh computes that one cell again
    proc = app("singularity", "cell", "--fresh", *small, SERIAL, f"out={tmp_path}")
    assert "(reused)" not in proc.stdout and len(records(tmp_path)) == 3


def test_cell_sweep_status_and_refusals(tmp_path):
    small = [o for o in SMALL if not o.startswith("hydra.")]
    # a sweep of cells: one method that exists, one that does not
    proc = app(
        "singularity",
        "cell",
        "-m",
        *small,
        SERIAL,
        "spec.weighting=identity,diagonal",
        f"out={tmp_path}",
        check=False,
    )
    # status 2: every failed cell was refused for its input (1 for any other failure)
    assert proc.returncode == 2 and "FAILED" in proc.stderr and "diagonal" in proc.stderr
    assert len(records(tmp_path)) == 1
    proc = app("singularity", *small, "hydra/sweeper=basic", f"out={tmp_path}", check=False)
    assert proc.returncode == 2 and "wbc_cells" in proc.stderr
    proc = app("singularity", "report", "--fresh", f"out={tmp_path}", check=False)
    assert proc.returncode == 2 and "--fresh" in proc.stderr
    proc = app("singularity", "report", "--help")
    assert "Rebuilds singularity" in proc.stdout


def test_not_in_key_and_cell_keys_must_be_keys_of_the_schema():
    from experiments.singularity import SingularityConfig

    def nothing(*args):
        return []

    with pytest.raises(_app.InvalidInputError, match="lambda"):
        _app.Experiment(
            "typo", SingularityConfig, nothing, nothing, nothing, not_in_key=("lambda",)
        )
