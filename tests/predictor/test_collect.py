"""Collection: expert labels vs noisy execution, failed transitions with their cause,
determinism, worker-count independence, crash safety and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wavego.cli.main import main as cli_main
from wavego.errors import ConfigError
from wavego.predictor.collect import CollectConfig, collect
from wavego.predictor.record import RecordConfig, record_episode
from wavego.predictor.shards import (
    EVENT_INSTABILITY,
    INDEX,
    MANIFEST,
    read_index,
    read_shard,
    shard_name,
)
from wavego.robot_spec import DEFAULT_ROBOT
from wavego.sim.noise import NoiseConfig

# tiny and eventful: every episode noisy, one premature mode event early on
NOISE = NoiseConfig(premature_prob=1.0, premature_window=(5, 12), clean_episode_prob=0.0)
TINY = CollectConfig(split="train", episodes=3, seed=7, episodes_per_shard=1,
                     record=RecordConfig(noise=NOISE, max_steps=30))


def _hashes(folder: Path) -> list[str]:
    return [e.sha256 for e in read_index(folder)[1]]


def _steps(folder: Path) -> dict[str, np.ndarray]:
    parts = [read_shard(folder / e.file, e.sha256) for e in read_index(folder)[1]]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k.startswith("step.")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    collect(out, TINY, workers=1, progress=False)
    return out


def test_labels_are_the_experts_and_differ_from_executed(reference: Path) -> None:
    st = _steps(reference)
    diff = np.abs(st["step.exec_action"][:, :3] - st["step.label_action"][:, :3]).max(axis=1)
    assert (diff > 1e-3).mean() > 0.3  # noise reached the robot ...
    assert np.isfinite(st["step.label_action"]).all()
    clean = CollectConfig(split="train", episodes=1, seed=7,
                          record=RecordConfig(noise=NoiseConfig(scale=0.0), max_steps=30))
    out = reference.parent / "clean"
    collect(out, clean, progress=False)
    cs = _steps(out)  # ... and without noise the executed command is the label
    assert np.allclose(cs["step.exec_action"][:, :3], cs["step.label_action"][:, :3], atol=1e-6)
    assert (cs["step.exec_event"] == cs["step.label_event"]).all()


def test_failed_transitions_appear_with_observable_cause(reference: Path) -> None:
    folder = reference
    speeds, found = [], 0
    for e in read_index(folder)[1]:
        ts = read_shard(folder / e.file, e.sha256)
        failed = np.flatnonzero(ts["step.event"] == EVENT_INSTABILITY)
        found += len(failed)
        for k in failed:  # frame k is the observation the failing command was issued on
            ep = np.searchsorted(ts["episode.step_offset"], k, side="right") - 1
            frame = k + ep  # T_e + 1 frames per episode
            assert ts["step.exec_event"][k] >= 0 and ts["step.label_event"][k] == -1
            speeds.append(float(np.hypot(*ts["frame.proprio"][frame, :2])))
    assert found >= 2
    assert min(speeds) > DEFAULT_ROBOT.max_transition_speed  # the cause: it was moving


def test_same_seed_same_shards_other_seed_differs(reference: Path, tmp_path: Path) -> None:
    collect(tmp_path / "again", TINY, progress=False)
    assert _hashes(tmp_path / "again") == _hashes(reference)
    other = CollectConfig(split="train", episodes=3, seed=8, episodes_per_shard=1,
                          record=TINY.record)
    collect(tmp_path / "other", other, progress=False)
    assert _hashes(tmp_path / "other") != _hashes(reference)


def test_two_workers_give_identical_shards(reference: Path, tmp_path: Path) -> None:
    res = collect(tmp_path, TINY, workers=2, progress=False)
    assert res.shards_made == 3
    assert _hashes(tmp_path) == _hashes(reference)
    manifest = json.loads((tmp_path / MANIFEST).read_text())
    assert manifest["complete"] and manifest["counts"]["episodes"] == 3
    assert manifest["seed"] == 7 and manifest["noise"]["premature_prob"] == 1.0


def test_raise_mid_shard_leaves_no_half_shard_and_resumes(reference: Path, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    real = record_episode
    calls = {"n": 0}

    def flaky(*args: object, **kwargs: object) -> object:
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("simulated crash inside shard 1")
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr("wavego.predictor.collect.record_episode", flaky)
    with pytest.raises(RuntimeError, match="simulated crash"):
        collect(tmp_path, TINY, progress=False)
    monkeypatch.setattr("wavego.predictor.collect.record_episode", real)
    assert sorted(p.name for p in tmp_path.iterdir()) == [INDEX, shard_name(0)]
    assert [e.shard for e in read_index(tmp_path)[1]] == [0]
    res = collect(tmp_path, TINY, progress=False)
    assert res.shards_made == 2 and _hashes(tmp_path) == _hashes(reference)


def test_leftovers_are_cleaned_adopted_or_rebuilt(reference: Path, tmp_path: Path) -> None:
    collect(tmp_path, TINY, progress=False)
    head, entries = read_index(tmp_path)
    # a crash between renaming shard 2 into place and rewriting the index ...
    (tmp_path / INDEX).write_text(json.dumps({**head, "shards": [e.to_dict() for e in
                                                                 entries[:2]]}))
    # ... a half-written temp file, and a shard corrupted on disk
    (tmp_path / (shard_name(1) + ".tmp")).write_bytes(b"\0" * 100)
    p0 = tmp_path / shard_name(0)
    p0.write_bytes(p0.read_bytes()[:-10] + b"x" * 10)
    res = collect(tmp_path, TINY, progress=False)
    assert res.removed_temp == (shard_name(1) + ".tmp",)
    assert res.shards_made == 1  # shard 0 rebuilt, shard 1 kept, shard 2 adopted
    assert _hashes(tmp_path) == _hashes(reference)
    assert not list(tmp_path.glob("*.tmp"))


def test_killed_collection_resumes_to_the_same_result(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    args = ["collect", "--split", "train", "--episodes", "6", "--seed", "7",
            "--episodes-per-shard", "1", "--max-steps", "40", "--workers", "2", "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "wavego.cli.main", *args, "--out", str(out)],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / INDEX).exists() and read_index(out)[1]:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the group we started: the parent and its workers
        proc.wait()
    done = read_index(out)[1]
    assert 1 <= len(done) < 6, "the kill should land mid-collection"
    for p in out.glob("shard-*.safetensors"):  # every shard file present is complete
        read_shard(p, None)
    assert cli_main([*args, "--out", str(out)]) == 0
    full = tmp_path / "full"
    assert cli_main([*args[:-3], "--workers", "1", "--no-progress", "--out", str(full)]) == 0
    assert _hashes(out) == _hashes(full) and len(_hashes(full)) == 6


def test_a_folder_of_another_config_is_refused(reference: Path) -> None:
    other = CollectConfig(split="train", episodes=4, seed=7, episodes_per_shard=1,
                          record=TINY.record)
    with pytest.raises(ConfigError, match="another config"):
        collect(reference, other, progress=False)


def test_cli_prints_rates(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = cli_main(["collect", "--split", "calib", "--episodes", "1", "--max-steps", "10",
                   "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "episodes/s" in text and "samples/s" in text
