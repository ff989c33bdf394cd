"""Fuzzing the file readers: the episode-spec reader, the audit-log reader, the predictor
checkpoint loader, the shard reader and the risk-artifact loader. Random bytes, random JSON
and mutations of valid files give a typed error (a `WaveGoError`) or a valid result, never
another exception, and nothing is ever unpickled."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wavego._atomic import sha256_file
from wavego.errors import WaveGoError
from wavego.executor import read_audit
from wavego.predictor.checkpoint import CONFIG, MANIFEST, WEIGHTS, load_checkpoint, save_checkpoint
from wavego.predictor.config import TrainConfig
from wavego.predictor.model import build_model
from wavego.predictor.shards import read_shard
from wavego.sim.episodes import make_suite, read_episodes, write_episodes

ROOT = Path(__file__).resolve().parents[2]
FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                  max_size=4),
    max_leaves=12)


_SCRATCH = tempfile.TemporaryDirectory(prefix="wavego-fuzz-")  # removed at exit
_COUNT = iter(range(10**9))


def _scratch() -> Path:
    """A fresh folder for one example."""
    path = Path(_SCRATCH.name) / str(next(_COUNT))
    path.mkdir()
    return path


def _mutate(data: bytes, at: int, junk: bytes, cut: bool) -> bytes:
    """Replace a slice of ``data`` at ``at`` with ``junk`` (or cut the file there)."""
    i = at % (len(data) + 1)
    return data[:i] if cut else data[:i] + junk + data[i + len(junk):]


# ------------------------------------------------------------------ episode specs

@pytest.fixture(scope="module")
def episode_lines() -> bytes:
    folder = _scratch()
    write_episodes(folder / "ep.jsonl", make_suite("id", 2, 0))
    return (folder / "ep.jsonl").read_bytes()


def _read_episodes(data: bytes) -> None:
    path = _scratch() / "ep.jsonl"
    path.write_bytes(data)
    with contextlib.suppress(WaveGoError):
        read_episodes(path)


@FUZZ
@given(st.binary(max_size=400))
def test_episode_reader_random_bytes(data: bytes) -> None:
    _read_episodes(data)


@FUZZ
@given(st.integers(0, 10**6), st.binary(min_size=1, max_size=12), st.booleans())
def test_episode_reader_mutated_file(episode_lines: bytes, at: int, junk: bytes,
                                     cut: bool) -> None:
    _read_episodes(_mutate(episode_lines, at, junk, cut))


@FUZZ
@given(st.sampled_from(["scene_seed", "start", "goal", "obstacles", "timeout_s",
                        "terminal_mode", "suite", "id"]), JSON)
def test_episode_reader_field_replaced(episode_lines: bytes, key: str, value: Any) -> None:
    row = json.loads(episode_lines.splitlines()[0])
    row[key] = value
    _read_episodes((json.dumps(row) + "\n").encode())


# ------------------------------------------------------------------ audit logs

@pytest.fixture(scope="module")
def audit_lines() -> bytes:
    from wavego.faults import fault, run_fault_episode

    folder = _scratch()
    run_fault_episode(fault("predictor_nan"), make_suite("id", 1, 0)[0], 0, 0, 80, folder)
    return (folder / "audit.jsonl").read_bytes()


def _read_audit(data: bytes) -> None:
    path = _scratch() / "audit.jsonl"
    path.write_bytes(data)
    with contextlib.suppress(WaveGoError):
        read_audit(path)


@FUZZ
@given(st.binary(max_size=400))
def test_audit_reader_random_bytes(data: bytes) -> None:
    _read_audit(data)


@FUZZ
@given(st.integers(0, 10**6), st.binary(min_size=1, max_size=12), st.booleans())
def test_audit_reader_mutated_file(audit_lines: bytes, at: int, junk: bytes, cut: bool) -> None:
    _read_audit(_mutate(audit_lines, at, junk, cut))


@FUZZ
@given(st.sampled_from(["seq", "t", "kind", "veto", "obs", "gate", "a_exec", "z_hat", "extra",
                        "r_hat", "version", "note", "posture", "mode_target"]), JSON)
def test_audit_reader_field_replaced(audit_lines: bytes, key: str, value: Any) -> None:
    row = json.loads(audit_lines.splitlines()[0])
    row[key] = value
    _read_audit((json.dumps(row) + "\n").encode())


# ------------------------------------------------------------------ checkpoints

@pytest.fixture(scope="module")
def checkpoint() -> Path:
    cfg = TrainConfig.load(ROOT / "configs" / "predictor_tiny.json")
    return save_checkpoint(_scratch() / "ck", build_model(cfg.model, 0), cfg)


def _copy(folder: Path) -> Path:
    out = _scratch() / "ck"
    out.mkdir()
    for name in (WEIGHTS, CONFIG, MANIFEST):
        (out / name).write_bytes((folder / name).read_bytes())
    return out


# The checkpoint loader once leaked UnicodeDecodeError (non-UTF-8 JSON), AttributeError (a
# manifest that is JSON but not an object) and TypeError (wrongly typed config fields with a
# matching hash); these fuzz tests found them and now hold the fix.
CHECKPOINT_FUZZ = settings(FUZZ, report_multiple_bugs=False)


def _load(folder: Path) -> None:
    with contextlib.suppress(WaveGoError):
        load_checkpoint(folder)


@CHECKPOINT_FUZZ
@given(st.sampled_from([WEIGHTS, CONFIG]), st.integers(0, 10**6),
       st.binary(min_size=1, max_size=16), st.booleans())
def test_checkpoint_mutated_file_with_matching_hash(checkpoint: Path, name: str, at: int,
                                                    junk: bytes, cut: bool) -> None:
    """Even a file whose manifest hash was updated to match must fail cleanly."""
    folder = _copy(checkpoint)
    path = folder / name
    path.write_bytes(_mutate(path.read_bytes(), at, junk, cut))
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["files"][name] = sha256_file(path)
    (folder / MANIFEST).write_text(json.dumps(manifest))
    _load(folder)


@CHECKPOINT_FUZZ
@given(st.sampled_from([WEIGHTS, CONFIG, MANIFEST]), st.binary(max_size=300))
def test_checkpoint_random_bytes(checkpoint: Path, name: str, data: bytes) -> None:
    folder = _copy(checkpoint)
    (folder / name).write_bytes(data)
    _load(folder)


@CHECKPOINT_FUZZ
@given(JSON)
def test_checkpoint_random_manifest_json(checkpoint: Path, doc: Any) -> None:
    folder = _copy(checkpoint)
    (folder / MANIFEST).write_text(json.dumps(doc))
    _load(folder)


class _Bomb:
    """Unpickling this runs ``os.system``: it must never happen."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.system, (f"touch {self.marker}",))


def test_a_pickle_bomb_is_never_executed(checkpoint: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    bomb = pickle.dumps(_Bomb(marker))
    folder = _copy(checkpoint)
    (folder / WEIGHTS).write_bytes(bomb)  # with a manifest hash that matches
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["files"][WEIGHTS] = hashlib.sha256(bomb).hexdigest()
    (folder / MANIFEST).write_text(json.dumps(manifest))
    for target in (folder, folder / WEIGHTS):
        with pytest.raises(WaveGoError, match="pickle"):
            load_checkpoint(target)
    pt = tmp_path / "model.pt"
    pt.write_bytes(bomb)
    with pytest.raises(WaveGoError, match="pickle"):
        load_checkpoint(pt)
    shard = tmp_path / "shard-00000.safetensors"
    shard.write_bytes(bomb)
    with pytest.raises(WaveGoError):
        read_shard(shard, None)
    assert not marker.exists()


# ------------------------------------------------------------------ shards

@FUZZ
@given(st.binary(max_size=300))
def test_shard_reader_random_bytes(data: bytes) -> None:
    path = _scratch() / "shard-00000.safetensors"
    path.write_bytes(data)
    with contextlib.suppress(WaveGoError):
        read_shard(path, None)


# ------------------------------------------------------------------ risk artifact

def _risk_artifact_folder() -> Path | None:
    try:
        from wavego.risk.artifact import RiskArtifact, save_risk_artifact
        from wavego.risk.cues import CueConfig
        from wavego.risk.labels import FailureConfig
        from wavego.risk.model import FEATURES, HazardModel
    except ImportError:  # the risk issue's module is not there
        return None
    from wavego.types import HORIZON

    f = len(FEATURES)
    model = HazardModel(np.linspace(-4, -2, HORIZON), np.full(f, 0.1), np.zeros(f),
                        np.ones(f), 1.0, 0.0)
    art = RiskArtifact(model, CueConfig(), FailureConfig(), "0" * 64,
                       {"delta": 0.1, "entropy_threshold": 4.0, "uncertainty_threshold": 0.01})
    return save_risk_artifact(_scratch() / "risk", art)


@pytest.fixture(scope="module")
def risk_folder() -> Path:
    folder = _risk_artifact_folder()
    if folder is None:
        pytest.skip("wavego.risk.artifact is not available")
    return folder


def _load_risk(folder: Path) -> None:
    from wavego.risk.artifact import load_risk_artifact

    with contextlib.suppress(WaveGoError):
        load_risk_artifact(folder)


def _risk_copy(src: Path) -> Path:
    out = _scratch() / "risk"
    out.mkdir()
    for p in src.iterdir():
        (out / p.name).write_bytes(p.read_bytes())
    return out


@FUZZ
@given(st.sampled_from(["risk.json", "manifest.json"]), st.binary(max_size=300))
def test_risk_artifact_random_bytes(risk_folder: Path, name: str, data: bytes) -> None:
    folder = _risk_copy(risk_folder)
    (folder / name).write_bytes(data)
    _load_risk(folder)


@FUZZ
@given(st.sampled_from(["model", "thresholds", "cues", "failure", "predictor_id", "info",
                        "features", "horizon", "format"]), JSON)
def test_risk_artifact_field_replaced_with_matching_hash(risk_folder: Path, key: str,
                                                         value: Any) -> None:
    folder = _risk_copy(risk_folder)
    body = json.loads((folder / "risk.json").read_text())
    body[key] = value
    (folder / "risk.json").write_text(json.dumps(body))
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"]["risk.json"] = sha256_file(folder / "risk.json")
    (folder / "manifest.json").write_text(json.dumps(manifest))
    _load_risk(folder)
