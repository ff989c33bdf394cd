"""Run folders: a run killed with SIGKILL mid-way and resumed loses and duplicates nothing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ledger_rows import row as ledger_row

from wavego.errors import ConfigError
from wavego.eval.harness import evaluate
from wavego.eval.runs import RunFolder
from wavego.sim.episodes import make_suite, write_episodes

N = 8
CAP = 1.5  # s of simulated time per episode: each takes a fraction of a second


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("eps") / "id.jsonl"
    write_episodes(path, make_suite("id", N, 0))
    return path


def _ledger(out: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]


def test_sigkill_mid_run_then_resume_loses_and_duplicates_nothing(
        tmp_path: Path, episode_file: Path) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "wavego.cli.main", "evaluate", "--method", "oracle",
           "--episodes", str(episode_file), "--n", str(N), "--max-sim-s", str(CAP),
           "--workers", "1", "--n-boot", "10", "--out", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ledger = out / "episodes.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if ledger.is_file() and ledger.read_text().count("\n") >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _ledger(out)
    assert 2 <= len(before) < N
    with ledger.open("a") as fh:  # a write torn by the kill
        fh.write('{"episode_id": "id-00')
    rows = evaluate("oracle", [*make_suite("id", N, 0)], out, workers=1, max_sim_s=CAP,
                    episodes_sha256=_sha(episode_file), n_boot=10, progress=False)
    after = _ledger(out)
    ids = [r["episode_id"] for r in after]
    assert sorted(ids) == [f"id-{i:04d}" for i in range(N)] and len(set(ids)) == N
    assert after[: len(before)] == before  # finished rows kept as they were
    assert [r["episode_id"] for r in rows] == [f"id-{i:04d}" for i in range(N)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["metrics"]["n"] == N


def _sha(path: Path) -> str:
    from wavego._atomic import sha256_file

    return sha256_file(path)


def test_append_refuses_a_second_row_of_an_episode(tmp_path: Path) -> None:
    folder = RunFolder.open(tmp_path, {"key": "k1"})
    assert folder.append(ledger_row(0, replans=1))
    assert not folder.append(ledger_row(0, replans=2))
    assert RunFolder.open(tmp_path, {"key": "k1"}).rows() == [ledger_row(0, replans=1)]


def test_a_folder_of_another_configuration_is_refused(tmp_path: Path) -> None:
    RunFolder.open(tmp_path, {"key": "k1", "method": "m", "suite": "id"})
    with pytest.raises(ConfigError, match="another configuration"):
        RunFolder.open(tmp_path, {"key": "k2"})


def test_resuming_at_another_commit_is_said(tmp_path: Path) -> None:
    """The key does not hash the code: a resume at another commit warns (and keeps the
    folder's manifest); the same commit resumes silently."""
    import warnings

    first = {"key": "k1", "git": {"commit": "a" * 40, "dirty": False}}
    RunFolder.open(tmp_path, first)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        RunFolder.open(tmp_path, first)
        RunFolder.open(tmp_path, {"key": "k1", "git": {"commit": None, "dirty": None}})
    with pytest.warns(UserWarning, match="made at commit aaaaaaaaaaaa with the code at bbbb"):
        folder = RunFolder.open(tmp_path, {"key": "k1", "git": {"commit": "b" * 40,
                                                                "dirty": False}})
    assert folder.manifest["git"]["commit"] == "a" * 40


def test_resuming_with_other_software_is_said(tmp_path: Path) -> None:
    """The same commit on other library versions can give other outcomes: a resume with a
    numerical library's version changed warns; a folder whose run.json names no versions, or
    the same ones, resumes silently."""
    import warnings

    from wavego.eval.runs import software

    now = software()
    assert {"python", "numpy", "mujoco", "torch", "cpu"} <= now.keys()
    RunFolder.open(tmp_path, {"key": "k1", "software": now})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        RunFolder.open(tmp_path, {"key": "k1", "software": now})
        RunFolder.open(tmp_path / "old", {"key": "k1"})
        RunFolder.open(tmp_path / "old", {"key": "k1", "software": now})
    with pytest.warns(UserWarning, match=r"other software \(mujoco 0\.0 -> 9\.9\)"):
        RunFolder.open(tmp_path / "b", {"key": "k1", "software": {**now, "mujoco": "0.0"}})
        RunFolder.open(tmp_path / "b", {"key": "k1", "software": {**now, "mujoco": "9.9"}})
