"""What the reader fuzzer (test_fuzz_readers.py) found, pinned as plain cases: for every
reader of a file, 100,000 nested ``[``, a 5,001-digit integer, bytes that are not UTF-8 and a
JSON value of the wrong kind give one of the package's typed errors (before: RecursionError,
ValueError, UnicodeDecodeError, AttributeError, TypeError, OverflowError)."""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from wavego.errors import WaveGoError

ROOT = Path(__file__).resolve().parents[2]
HOSTILE = {
    "deep": b"[" * 100_000,
    "deep_object": b'{"a": ' * 100_000,
    "huge_int": b'{"version": ' + b"9" * 5001 + b"}",
    "not_utf8": b"\x80\xff{}",
    "a_number": b"0",
    "a_list": b"[1, 2]",
}


def _rehash(folder: Path, name: str) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"][name] = hashlib.sha256((folder / name).read_bytes()).hexdigest()
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _episodes(tmp: Path, data: bytes) -> None:
    from wavego.sim.episodes import read_episodes

    (tmp / "e.jsonl").write_bytes(data + b"\n")
    read_episodes(tmp / "e.jsonl")


def _ledger(tmp: Path, data: bytes) -> None:
    from wavego.eval.ledger import read_ledger

    (tmp / "episodes.jsonl").write_bytes(data + b"\n")
    read_ledger(tmp / "episodes.jsonl")


def _run_json(tmp: Path, data: bytes) -> None:
    from wavego.eval.runs import read_run_json

    (tmp / "run.json").write_bytes(data)
    read_run_json(tmp / "run.json")


def _audit(tmp: Path, data: bytes) -> None:
    from wavego.executor import read_audit

    (tmp / "audit.jsonl").write_bytes(data + b"\n")
    read_audit(tmp / "audit.jsonl")


def _folder(tmp: Path, name: str, file: str, data: bytes, rehash: bool) -> Path:
    folder = tmp / name
    shutil.copytree(ROOT / "checkpoints" / name, folder)
    (folder / file).write_bytes(data)
    if rehash:
        _rehash(folder, file)
    return folder


def _loader(name: str, target: str, file: str, rehash: bool = False
            ) -> Callable[[Path, bytes], None]:
    """Load a copy of ``checkpoints/<name>`` whose ``file`` holds the data, with ``target``
    (module.function, imported on use) — the manifest rehashed first when ``rehash``."""
    module, attr = target.rsplit(".", 1)

    def load(tmp: Path, data: bytes) -> None:
        getattr(importlib.import_module(module), attr)(_folder(tmp, name, file, data, rehash))
    return load


_goal_head = functools.partial(_loader, "goal_head", "wavego.predictor.goal_head.load")
_baseline = functools.partial(_loader, "nwm_cem", "wavego.baselines.checkpoint.load_baseline")
_predictor = functools.partial(_loader, "predictor",
                               "wavego.predictor.checkpoint.load_checkpoint")
_risk = functools.partial(_loader, "risk", "wavego.risk.artifact.load_risk_artifact")


READERS: dict[str, Callable[[Path, bytes], None]] = {
    "episodes": _episodes, "ledger": _ledger, "run.json": _run_json, "audit": _audit,
    "predictor manifest": _predictor("manifest.json"),
    "predictor config": _predictor("config.json", rehash=True),
    "goal-head manifest": _goal_head("manifest.json"),
    "goal-head config": _goal_head("config.json", rehash=True),
    "baseline manifest": _baseline("manifest.json"),
    "baseline config": _baseline("config.json", rehash=True),
    "risk manifest": _risk("manifest.json"), "risk body": _risk("risk.json", rehash=True),
}


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("kind", HOSTILE)
def test_every_reader_gives_a_typed_error(tmp_path: Path, reader: str, kind: str) -> None:
    with pytest.raises(WaveGoError):
        READERS[reader](tmp_path, HOSTILE[kind])


def test_a_ledger_number_of_400_digits_in_a_list_is_a_typed_error() -> None:
    import test_fuzz_readers  # noqa: F401 - puts tests/eval (ledger_rows) on the path
    from ledger_rows import row as ledger_row

    from wavego.errors import InvalidValue
    from wavego.eval.ledger import LedgerRow

    LedgerRow.from_dict(ledger_row(0))
    with pytest.raises(InvalidValue) as info:  # (math.isfinite raised OverflowError on it)
        LedgerRow.from_dict({**ledger_row(0), "latencies": [10**400]})
    assert info.value.field == "latencies[0]"


@pytest.mark.parametrize(("name", "weights"), [("predictor", "model.safetensors"),
                                               ("goal_head", "goal_head.safetensors"),
                                               ("nwm_cem", "model.safetensors")])
def test_a_manifest_hash_that_is_not_a_string_is_a_typed_error(tmp_path: Path, name: str,
                                                               weights: str) -> None:
    """(the predictor's and the baseline's hash check sliced it: TypeError)"""
    folder = tmp_path / name
    shutil.copytree(ROOT / "checkpoints" / name, folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"][weights] = 9
    (folder / "manifest.json").write_text(json.dumps(manifest))
    load = {"predictor": _predictor, "goal_head": _goal_head, "nwm_cem": _baseline}[name]
    with pytest.raises(WaveGoError, match="sha256 as a string"):
        load("manifest.json")(tmp_path / "again", (folder / "manifest.json").read_bytes())


@pytest.mark.parametrize(("name", "path"), [("predictor", ("model", "tracking_dim")),
                                            ("nwm_cem", ("nwm", "dynamics_hidden")),
                                            ("goal_head", ("width",))])
def test_a_config_asking_for_a_huge_model_is_refused_before_allocating(
        tmp_path: Path, name: str, path: tuple[str, ...]) -> None:
    """(the loader built the model first: 'can't allocate memory: you tried to allocate
    51200010240 bytes', a RuntimeError, or the machine's memory)"""
    folder = tmp_path / name
    shutil.copytree(ROOT / "checkpoints" / name, folder)
    config = json.loads((folder / "config.json").read_text())
    node = config
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = 100_000_000  # (a multiple of 4: passes the config checks)
    (folder / "config.json").write_text(json.dumps(config))
    _rehash(folder, "config.json")
    load = {"predictor": _predictor, "goal_head": _goal_head, "nwm_cem": _baseline}[name]
    with pytest.raises(WaveGoError, match=r"do not fit the config|cannot be built"):
        load("config.json", rehash=True)(tmp_path / "again",
                                          (folder / "config.json").read_bytes())
