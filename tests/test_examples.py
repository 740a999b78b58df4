"""examples/ and the README's "Use it in your own loop" run as written (``--quick``), each
in a fresh interpreter, and do what they say.

Each example prints, last, one JSON line with its results; the README snippet prints the
hand's distance to the ProMP's end point.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from wbc.solvers import available_solvers

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(args: list[str], cwd: Path = ROOT) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc.stdout


def _result(script: str):
    out = _run([str(EXAMPLES / script), "--quick"])
    return json.loads(out.strip().splitlines()[-1])


def test_every_example_is_tested():
    scripts = {p.name for p in EXAMPLES.glob("*.py")} - {"common.py"}
    assert scripts == {
        "ur5_reach_pose.py",
        "solver_swap.py",
        "own_robot.py",
        "standing_humanoid.py",
    }


def test_ur5_reach_pose():
    r = _result("ur5_reach_pose.py")
    assert r["solver"] == "bayesian"
    assert r["goal_error_m"] < 0.01  # the demonstrations end within ~2 mm of each other
    assert r["max_path_error_m"] < 0.02  # the mid-way spread is 3 cm
    assert r["orientation_error_rad"] < 0.01


def test_solver_swap():
    rows = _result("solver_swap.py")
    by = {r["solver"]: r for r in rows}
    assert set(by) == set(available_solvers())
    # bayesian and qp minimise the same objective (no limits here): the same motion.
    for key in ("goal_error_m", "max_path_error_m", "orientation_error_rad"):
        assert by["qp"][key] == pytest.approx(by["bayesian"][key], rel=1e-6, abs=1e-9)
    for r in rows:
        assert r["goal_error_m"] < 0.01 and r["orientation_error_rad"] < 0.01, r["solver"]


def test_own_robot():
    r = _result("own_robot.py")
    assert r["nv"] == 7
    assert r["position_error_m"] < 5e-3 and r["orientation_error_rad"] < 0.02


def test_standing_humanoid_recovers_a_push():
    r = _result("standing_humanoid.py")
    assert r["solver"] == "qp" and r["push_N"] == 60.0
    # the push moves the centre of mass (measured 1.8 cm) and it comes back (0.2 mm)
    assert r["com_peak_shift_m"] > 0.01 and r["com_final_error_m"] < 0.002
    assert r["base_drop_m"] < 0.10  # the fall criterion of issue 8: it did not fall
    # qp's forces stay in the linearised friction cones at every tick
    assert r["cone_violation_ticks"] == 0 and r["min_cone_margin_N"] > -1e-6


def test_readme_loop_runs_as_written(tmp_path):
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Use it in your own loop") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    script = tmp_path / "own_loop.py"
    script.write_text(code)
    out = _run([str(script)], cwd=tmp_path)
    error = float(re.search(r"hand error \[m\]: (\S+)", out).group(1))
    assert error < 5e-3
