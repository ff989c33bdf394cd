"""Issue 17: a fuzzer over every reader that takes a file or a network answer — the episodes
file, the results ledger, a run folder's run.json, the audit log, the checkpoint folders
(predictor, goal head, baseline: manifest and config), the risk artifact and the VLM's HTTP
answer. Each must return a valid result or raise one of the package's typed errors (a
`wavego.errors.WaveGoError`), never anything else.

Inputs, drawn per example: random bytes; a valid file with a slice replaced by junk or cut;
a valid document with one field (any, however deep) replaced by hostile JSON text (integers
of thousands of digits, 100,000 nested ``[``/``{``, unbalanced brackets, NaN and Infinity,
1e999, lone surrogates, ordinary random JSON); for JSONL files, a line replaced by such
text. Checkpoint configs and the risk artifact's body are also tried with the manifest hash
updated to match, so the parser behind the hash check is reached.

Examples per reader: ``WAVEGO_FUZZ_EXAMPLES`` (default 50, what CI runs in well under a
minute); the full count of issue 17 is 2,000 (docs/faults.md gives the command). Every run is
derandomized: the same count gives the same examples.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wavego.errors import WaveGoError

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "eval"))  # the run-folder tests' valid ledger row
from ledger_rows import row as ledger_row  # noqa: E402

EXAMPLES = int(os.environ.get("WAVEGO_FUZZ_EXAMPLES", "50"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                report_multiple_bugs=False,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])
_SCRATCH = tempfile.TemporaryDirectory(prefix="wavego-fuzz-readers-")  # removed at exit
_COUNT = iter(range(10**9))
_TRANSIENT: list[Path] = []  # the previous example's folders, removed by the next one
HOLE = '"\\u0000FUZZ\\u0000"'  # where hostile JSON text goes (json.dumps of HOLE_VALUE)
HOLE_VALUE = "\x00FUZZ\x00"


def scratch(keep: bool = False) -> Path:
    """A fresh folder for one example (removed when the next one asks for its own; with
    ``keep``, a fixture's, kept to the end)."""
    if not keep:
        while _TRANSIENT:
            shutil.rmtree(_TRANSIENT.pop(), ignore_errors=True)
    path = Path(_SCRATCH.name) / str(next(_COUNT))
    path.mkdir()
    if not keep:
        _TRANSIENT.append(path)
    return path


# ------------------------------------------------------------------ hostile inputs

JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                  max_size=4),
    max_leaves=12)
DEPTH = st.integers(1, 100_000)
HOSTILE_TEXT = st.one_of(
    JSON.map(json.dumps),  # ordinary values, NaN/Infinity included
    st.integers(1, 6000).map(lambda n: "9" * n),  # an integer of n digits
    st.integers(-(10**500), 10**500).map(str),
    DEPTH.map(lambda n: "[" * n + "]" * n),
    DEPTH.map(lambda n: '{"a":' * n + "1" + "}" * n),
    DEPTH.map(lambda n: "[" * n),  # unbalanced
    st.sampled_from(["NaN", "-Infinity", "1e999", "-1e999", "-0", "1e-999", '"\\ud800"',
                     '"\\u0000"', "0.1e400", '""', "[]", "{}", "true", "null", "1.0", "0",
                     "-1", str(2**63), str(2**64), "1" + "0" * 400, '"' + "x" * 5000 + '"']),
)


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path (keys and indices) into ``doc``, the root excluded."""
    out: list[tuple[Any, ...]] = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(
        doc, list) else ()
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


def _put(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


def with_hole(doc: Any, path: tuple[Any, ...], text: str, **dumps: Any) -> bytes:
    """``doc`` as JSON with the value at ``path`` replaced by the raw ``text``."""
    return json.dumps(_put(doc, path, HOLE_VALUE), **dumps).replace(HOLE, text, 1).encode()


def mutated(valid: bytes) -> st.SearchStrategy[bytes]:
    """``valid`` with a slice replaced by junk, or cut at a random point."""
    def cut(at: int, junk: bytes, truncate: bool) -> bytes:
        i = at % (len(valid) + 1)
        return valid[:i] if truncate else valid[:i] + junk + valid[i + len(junk):]
    return st.builds(cut, st.integers(0, 10**7), st.binary(min_size=1, max_size=16),
                     st.booleans())


def field_replaced(doc: Any, **dumps: Any) -> st.SearchStrategy[bytes]:
    """``doc`` with one field, at any depth, replaced by hostile JSON text."""
    return st.builds(lambda p, t: with_hole(doc, p, t, **dumps), st.sampled_from(_paths(doc)),
                     HOSTILE_TEXT)


def jsonl(lines: list[Any]) -> tuple[bytes, st.SearchStrategy[bytes]]:
    """A valid JSONL file of ``lines`` and the hostile variants of it."""
    valid = b"".join(json.dumps(x, separators=(",", ":")).encode() + b"\n" for x in lines)
    head = valid.split(b"\n", 1)[0] + b"\n"

    def line_of(k: int, line: bytes) -> bytes:
        parts = valid.split(b"\n")[:-1]
        parts[k % len(parts)] = line.replace(b"\n", b" ")
        return b"\n".join(parts) + b"\n"

    hostile = st.one_of(
        st.binary(max_size=512), mutated(valid),
        field_replaced(lines[-1]).map(lambda b: head + b + b"\n"),
        st.builds(line_of, st.integers(0, 100), HOSTILE_TEXT.map(str.encode)))
    return valid, hostile


def document(doc: Any, **dumps: Any) -> st.SearchStrategy[bytes]:
    """The hostile variants of one JSON document file."""
    valid = json.dumps(doc, **dumps).encode()
    return st.one_of(st.binary(max_size=512), mutated(valid), field_replaced(doc, **dumps),
                     HOSTILE_TEXT.map(str.encode))


def typed_or_valid(call: Callable[[], Any]) -> None:
    """``call()`` returns, or raises a WaveGoError; anything else fails the test."""
    with contextlib.suppress(WaveGoError):
        call()


# ------------------------------------------------------------------ episodes

def _episode_lines() -> list[Any]:
    lines = (ROOT / "episodes" / "dynamic_ood.jsonl").read_bytes().splitlines()[:3]
    return [json.loads(line) for line in lines]


EPISODES_VALID, EPISODES = jsonl(_episode_lines())


def test_the_episode_seed_files_are_valid() -> None:
    from wavego.sim.episodes import read_episodes

    path = scratch() / "ep.jsonl"
    path.write_bytes(EPISODES_VALID)
    assert len(read_episodes(path)) == 3


@FUZZ
@given(EPISODES)
def test_episodes_file(data: bytes) -> None:
    from wavego.sim.episodes import read_episodes

    path = scratch() / "ep.jsonl"
    path.write_bytes(data)
    typed_or_valid(lambda: read_episodes(path))


# ------------------------------------------------------------------ results ledger

LEDGER_VALID, LEDGER = jsonl([ledger_row(i) for i in range(3)])


@FUZZ
@given(LEDGER)
def test_results_ledger(data: bytes) -> None:
    from wavego.eval.ledger import read_ledger
    from wavego.eval.runs import RunFolder

    folder = scratch()
    (folder / "episodes.jsonl").write_bytes(data)
    typed_or_valid(lambda: read_ledger(folder / "episodes.jsonl"))
    (folder / "run.json").write_text(json.dumps(RUN))
    typed_or_valid(lambda: RunFolder.open(folder, RUN).finished())  # the resume path too


# ------------------------------------------------------------------ run.json

RUN = {"version": 1, "key": "k" * 64, "method": "oracle", "suite": "id",
       "config": {"predictor": "reference", "selector": "risk", "seed": 0},
       "checkpoints": {"checkpoints/predictor": {"manifest.json": "0" * 64}},
       "episodes": ["id-0000", "id-0001"], "episodes_sha256": None, "max_sim_s": 1.5,
       "seeds": {"env_reset": 0}, "git": {"commit": None, "dirty": None}}


@FUZZ
@given(document(RUN, indent=2))
def test_run_json(data: bytes) -> None:
    from wavego.eval.runs import RunFolder, read_run_json

    folder = scratch()
    (folder / "run.json").write_bytes(data)
    typed_or_valid(lambda: read_run_json(folder / "run.json"))
    typed_or_valid(lambda: RunFolder.open(folder, RUN))


# ------------------------------------------------------------------ audit log

@pytest.fixture(scope="module")
def audit_fuzz() -> tuple[bytes, st.SearchStrategy[bytes]]:
    from wavego.faults import fault, run_fault_episode
    from wavego.sim.episodes import read_episodes

    folder = scratch(keep=True)
    episode = read_episodes(ROOT / "episodes" / "id.jsonl")[0]
    run_fault_episode(fault("predictor_nan"), episode, 0, 0, 60, folder)
    lines = [json.loads(x) for x in (folder / "audit.jsonl").read_bytes().splitlines()[:4]]
    return jsonl(lines)


@FUZZ
@given(st.data())
def test_audit_log(audit_fuzz: tuple[bytes, st.SearchStrategy[bytes]], data: Any) -> None:
    from wavego.executor import read_audit

    path = scratch() / "audit.jsonl"
    path.write_bytes(data.draw(audit_fuzz[1]))
    typed_or_valid(lambda: read_audit(path))


# ------------------------------------------------------------------ checkpoint folders

def _rehash(folder: Path, manifest_name: str, name: str) -> None:
    manifest = json.loads((folder / manifest_name).read_text())
    manifest["files"][name] = hashlib.sha256((folder / name).read_bytes()).hexdigest()
    (folder / manifest_name).write_text(json.dumps(manifest))


class Kind:
    """A checkpoint folder kind: a valid folder, its loader, the names of its files."""

    def __init__(self, folder: Path, load: Callable[[Path], Any], weights: str) -> None:
        self.folder, self.load, self.weights = folder, load, weights
        self.manifest = json.loads((folder / "manifest.json").read_text())
        self.config = json.loads((folder / "config.json").read_text())

    def copy(self) -> Path:
        out = scratch() / "ck"
        out.mkdir()
        os.link(self.folder / self.weights, out / self.weights)  # never written: shared
        for name in ("manifest.json", "config.json"):
            shutil.copyfile(self.folder / name, out / name)
        return out


@pytest.fixture(scope="module")
def kinds() -> dict[str, Kind]:
    from wavego.baselines.checkpoint import load_baseline
    from wavego.predictor.checkpoint import WEIGHTS, load_checkpoint, save_checkpoint
    from wavego.predictor.config import TrainConfig
    from wavego.predictor.goal_head import WEIGHTS as GH_WEIGHTS
    from wavego.predictor.goal_head import load as load_goal_head
    from wavego.predictor.model import build_model

    base = scratch(keep=True)
    cfg = TrainConfig.load(ROOT / "configs" / "predictor_tiny.json")
    save_checkpoint(base / "predictor", build_model(cfg.model, 0), cfg)
    for name in ("goal_head", "nwm_cem"):
        shutil.copytree(ROOT / "checkpoints" / name, base / name)
    out = {"predictor": Kind(base / "predictor", load_checkpoint, WEIGHTS),
           "goal_head": Kind(base / "goal_head", load_goal_head, GH_WEIGHTS),
           "baseline": Kind(base / "nwm_cem", load_baseline, "model.safetensors")}
    for kind in out.values():
        kind.load(kind.copy())  # the seeds load
    return out


@FUZZ
@given(st.sampled_from(["predictor", "goal_head", "baseline"]),
       st.sampled_from(["manifest.json", "config.json"]), st.booleans(), st.data())
def test_checkpoint_folder(kinds: dict[str, Kind], name: str, file: str, rehash: bool,
                           data: Any) -> None:
    kind = kinds[name]
    doc = kind.manifest if file == "manifest.json" else kind.config
    folder = kind.copy()
    (folder / file).write_bytes(data.draw(document(doc, indent=2)))
    if file == "config.json" and rehash:  # past the hash check, into the config parser
        _rehash(folder, "manifest.json", file)
    typed_or_valid(lambda: kind.load(folder))


# ------------------------------------------------------------------ risk artifact

@pytest.fixture(scope="module")
def risk_folder() -> Path:
    from wavego.risk.artifact import load_risk_artifact

    folder = scratch(keep=True) / "risk"
    shutil.copytree(ROOT / "checkpoints" / "risk", folder)
    load_risk_artifact(folder)
    return folder


@FUZZ
@given(st.sampled_from(["manifest.json", "risk.json"]), st.booleans(), st.data())
def test_risk_artifact(risk_folder: Path, file: str, rehash: bool, data: Any) -> None:
    from wavego.risk.artifact import load_risk_artifact

    folder = scratch() / "risk"
    folder.mkdir()
    for name in ("manifest.json", "risk.json"):
        shutil.copyfile(risk_folder / name, folder / name)
    doc = json.loads((risk_folder / file).read_text())
    (folder / file).write_bytes(data.draw(document(doc)))
    if file == "risk.json" and rehash:
        _rehash(folder, "manifest.json", file)
    typed_or_valid(lambda: load_risk_artifact(folder))


# ------------------------------------------------------------------ the VLM's answer

def _completion(content: str) -> dict[str, Any]:
    return {"id": "cmpl-1", "object": "chat.completion", "model": "m",
            "choices": [{"index": 0, "finish_reason": "stop",
                         "message": {"role": "assistant", "content": content,
                                     "refusal": None}}],
            "usage": {"prompt_tokens": 100, "completion_tokens": 20, "total_tokens": 120}}


def _vlm_bodies() -> st.SearchStrategy[tuple[int, bytes]]:
    from wavego.reasoner import initial_task_state

    state = initial_task_state(None).to_dict()
    valid = _completion(json.dumps(state))
    content = st.one_of(  # a valid envelope around a hostile answer
        st.builds(lambda p, t: _completion(with_hole(state, p, t).decode()),
                  st.sampled_from(_paths(state)), HOSTILE_TEXT),
        HOSTILE_TEXT.map(_completion)).map(lambda d: json.dumps(d).encode())
    error = st.builds(lambda t: ('{"error": {"message": ' + t + "}}").encode(), HOSTILE_TEXT)
    status = st.sampled_from([200, 200, 200, 200, 400, 401, 404, 429, 500, 503])
    return st.tuples(status, st.one_of(document(valid), content, error,
                                       document({"object": "list", "data": [{"id": "m"}]})))


@pytest.fixture
def fake_transport(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[tuple[int, bytes]]]:
    from wavego.reasoner import _http

    answers: list[tuple[int, bytes]] = []

    def request(*args: Any, **kwargs: Any) -> Any:
        status, body = answers[-1]
        return _http.Reply(status, body)

    monkeypatch.setattr(_http, "request", request)
    yield answers


@FUZZ
@given(_vlm_bodies())
def test_vlm_answer(fake_transport: list[tuple[int, bytes]], answer: tuple[int, bytes]) -> None:
    from wavego.cli.reasoner import synthetic_context
    from wavego.reasoner.vlm import VLMConfig, VLMReasoner

    fake_transport.append(answer)
    reasoner = VLMReasoner(VLMConfig(base_url="http://127.0.0.1:9/v1", model="m", retries=0),
                           api_key="sk-FUZZ-0123456789", sleep=lambda s: None)
    typed_or_valid(lambda: reasoner.update(synthetic_context()))
    typed_or_valid(lambda: reasoner.served_models())
    assert np.isfinite(reasoner.tokens_spent)
