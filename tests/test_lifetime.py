"""Pool workers end with the process that started them, even when it is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="PR_SET_PDEATHSIG is Linux's")

# a parent that starts one spawn worker, prints its pid, gives it a minute of work and waits;
# the worker says when it holds the work (it shares the parent's stdout)
PARENT = """
import multiprocessing as mp, os, sys, time
from wavego._lifetime import parent_bound
import task
if __name__ == "__main__":
    kw = parent_bound() if sys.argv[1] == "bound" else {}
    pool = mp.get_context("spawn").Pool(1, **kw)
    print(pool.apply(os.getpid), flush=True)
    pool.apply_async(task.work)
    time.sleep(60)
"""
TASK = """
import time
def work():
    print("working", flush=True)
    time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in state  # a zombie nobody reaped has ended too


def _orphan_after_kill(tmp_path: Path, mode: str) -> tuple[int, bool]:
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    (tmp_path / "task.py").write_text(TASK)
    parent = subprocess.Popen([sys.executable, str(script), mode], stdout=subprocess.PIPE,
                              text=True, cwd=tmp_path)
    try:
        assert parent.stdout is not None
        worker = int(parent.stdout.readline())
        assert parent.stdout.readline().strip() == "working"
        assert _alive(worker)
    finally:
        parent.kill()  # SIGKILL: no clean-up of its own runs
        parent.wait(timeout=10)
    deadline = time.monotonic() + 5.0
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.05)
    return worker, _alive(worker)


def test_a_bound_worker_dies_with_its_killed_parent(tmp_path: Path) -> None:
    _, alive = _orphan_after_kill(tmp_path, "bound")
    assert not alive


def test_an_unbound_worker_outlives_its_killed_parent(tmp_path: Path) -> None:
    # the control: what every pool did before (the worker runs on, an orphan)
    worker, alive = _orphan_after_kill(tmp_path, "plain")
    try:
        assert alive
    finally:
        if _alive(worker):
            os.kill(worker, signal.SIGKILL)


def test_a_worker_whose_parent_is_already_gone_exits() -> None:
    child = subprocess.run(
        [sys.executable, "-c", "from wavego._lifetime import die_with_parent; "
                               "die_with_parent(1 << 22); print('still here')"],
        capture_output=True, text=True, timeout=30)
    assert child.returncode == 1 and "still here" not in child.stdout


def test_arming_reports_success() -> None:
    child = subprocess.run(
        [sys.executable, "-c", "import os; from wavego._lifetime import die_with_parent; "
                               "print(die_with_parent(os.getppid()))"],
        capture_output=True, text=True, timeout=30)
    assert child.returncode == 0 and child.stdout.strip() == "True"
