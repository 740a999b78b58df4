"""A killed sweep driver leaves no worker processes behind.

The driver (a subprocess) runs joblib/loky jobs that import ``experiments._common``, as
every experiment's jobs do, and then sleep far longer than the test; it is killed once both
workers are inside a job. Without ``experiments._app.end_with_parent`` the orphaned
workers would sleep on (they ran for over 90 s in the issue).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Seconds to wait for the workers to start, and for them to end after the kill (they
#: poll every 0.2 s).
START_S, END_S = 60.0, 5.0

DRIVER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from joblib import Parallel, delayed

    def job(i, folder):
        import experiments._app  # what every experiment's job imports
        Path(folder, f"started_{i}").touch()
        time.sleep(120)  # a long reproduction
        return i

    if __name__ == "__main__":
        folder = sys.argv[1]
        jobs = (delayed(job)(i, folder) for i in range(4))
        for _ in Parallel(n_jobs=2, return_as="generator_unordered")(jobs):
            pass
    """
)


def _alive(proc: psutil.Process) -> bool:
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_killed_sweep_leaves_no_workers(tmp_path, sig):
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    driver = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    children: list[psutil.Process] = []
    try:
        deadline = time.monotonic() + START_S
        while len(list(tmp_path.glob("started_*"))) < 2:
            assert driver.poll() is None, "the driver ended early"
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.05)
        children = psutil.Process(driver.pid).children(recursive=True)
        workers = [c for c in children if _alive(c)]
        assert len(workers) >= 2
        driver.send_signal(sig)
        driver.wait(timeout=END_S)
        deadline = time.monotonic() + END_S
        while any(_alive(w) for w in children) and time.monotonic() < deadline:
            time.sleep(0.05)
        survivors = [w.pid for w in children if _alive(w)]
        assert not survivors, f"processes left after {signal.Signals(sig).name}: {survivors}"
        assert len(list(tmp_path.glob("started_*"))) == 2  # no job taken after the kill
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
        for c in children:  # the driver's workers, should the test have failed
            if _alive(c):
                c.kill()
