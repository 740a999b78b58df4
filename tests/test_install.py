"""``pip install .`` in a fresh virtual environment gives a working library.

The library's own dependency pins (``pyproject.toml``), not ``requirements.lock``, must give
an environment where ``import wbc`` works, a robot loads and a solver solves: the check that
pin's loose ``cmeel-urdfdom >= 4`` once broke (``ImportError: liburdfdom_sensor.so.4.0``).
The installed library's answer to one problem is compared with this environment's.

Slow (a fresh venv, the wheels from PyPI or pip's cache: about 1–3 minutes), so it runs only
with ``WBC_TEST_INSTALL=1``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

fresh_install = pytest.mark.skipif(
    os.environ.get("WBC_TEST_INSTALL") != "1",
    reason="a fresh-venv `pip install .` (minutes): set WBC_TEST_INSTALL=1",
)

#: Run by the fresh environment's python, from a folder outside the checkout.
PROBE = r"""
import importlib.util, json, sys
import numpy as np
import wbc
from wbc.robots import get_robot
from wbc.solvers import Gaussian, Problem, TaskTerm, get_solver

robot = get_robot("panda")
model = robot.model
model.update(robot.q_home, np.zeros(model.nv))
J = model.frame_jacobian(robot.ee_frame)
task = TaskTerm("hand", J, model.frame_bias(robot.ee_frame),
                Gaussian(np.array([0.1, -0.2, 0.3]), 1e-4 * np.eye(3)))
sol = get_solver("bayesian").solve(Problem(Gaussian(np.zeros(model.nv), np.eye(model.nv)), [task]))
print(json.dumps({
    "wbc": wbc.__file__,
    "experiments": importlib.util.find_spec("experiments") is not None,
    "qdd": sol.qdd.tolist(),
    "tau": model.inverse_dynamics(sol.qdd).tolist(),
}))
"""


def _solve_here():
    from wbc.robots import get_robot
    from wbc.solvers import Gaussian, Problem, TaskTerm, get_solver

    robot = get_robot("panda")
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    J = model.frame_jacobian(robot.ee_frame)
    target = Gaussian(np.array([0.1, -0.2, 0.3]), 1e-4 * np.eye(3))
    task = TaskTerm("hand", J, model.frame_bias(robot.ee_frame), target)
    prior = Gaussian(np.zeros(model.nv), np.eye(model.nv))
    sol = get_solver("bayesian").solve(Problem(prior, [task]))
    return sol.qdd, model.inverse_dynamics(sol.qdd), J


@pytest.mark.slow
@fresh_install
def test_pip_install_in_a_fresh_venv(tmp_path):
    # What the build needs, copied: building in the checkout would leave build/ and
    # *.egg-info there.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "wbc", src / "wbc", ignore=shutil.ignore_patterns("__pycache__"))
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MUJOCO_GL"] = "egl"

    install = subprocess.run(
        [str(python), "-m", "pip", "install", "-v", "--disable-pip-version-check", str(src)],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    log = install.stdout + install.stderr
    assert install.returncode == 0, log[-4000:]
    # The build backend's own output (shown by -v): no deprecation of the license table.
    for word in ("SetuptoolsDeprecationWarning", "License classifiers are deprecated"):
        assert word not in log, word
    assert (
        "license"
        not in "\n".join(line for line in log.splitlines() if "warning" in line.lower()).lower()
    )

    run = subprocess.run(
        [str(python), "-c", PROBE],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,  # not the checkout: only what was installed is importable
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-4000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert Path(out["wbc"]).is_relative_to(env_dir), out["wbc"]
    assert out["experiments"] is False  # the generic name is not put into site-packages

    qdd, tau, J = _solve_here()
    # Same pinned numerics in both environments; the task is met (a strong task, weak prior).
    np.testing.assert_allclose(out["qdd"], qdd, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out["tau"], tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(J @ np.asarray(out["qdd"]), [0.1, -0.2, 0.3], atol=1e-2)


def test_probe_runs_here():
    """The probe itself, in this environment (so a failure above is the install's)."""
    run = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert run.returncode == 0, run.stderr[-4000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    np.testing.assert_allclose(out["qdd"], _solve_here()[0], rtol=1e-12)
