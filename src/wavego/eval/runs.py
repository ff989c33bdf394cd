"""The run folder: one per evaluation of one method on one suite, resumable after a crash.

    OUT/run.json          resolved config, git commit, checkpoint hashes, seeds, episode ids,
                          the versions of the numerical libraries and the CPU
    OUT/episodes.jsonl    one line per finished episode (every metric), flushed and fsync'ed
    OUT/episodes/<id>/    that episode's result.json and audit.jsonl
    OUT/summary.json      aggregate metrics, written to a temp file and renamed into place

`RunFolder.open` creates the folder, or reopens one made with the same run key (method, suite,
config, checkpoint hashes, episodes) and refuses one made with another (`StaleRunError`) or
whose run.json cannot be read (`RunFileError`, naming the file). `finished` reads the
finished rows, each validated into a `wavego.eval.ledger.LedgerRow`, truncating a torn last
line (a crash mid-write) and keeping the first line of an id seen twice; any other bad line
stops the run with an error naming file, line and field, never a silent re-run. `append`
validates a row and writes it unless its episode id is already there, so a retried task
cannot duplicate a result.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import os
import platform
import subprocess
import warnings
from collections.abc import Mapping
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from wavego import _json, paths
from wavego._atomic import sha256_file, write_json
from wavego.assembly import RunConfig
from wavego.errors import ConfigError, InvalidValue
from wavego.eval.ledger import LedgerRow, read_ledger

RUN_VERSION = 1
LEDGER = "episodes.jsonl"


def jsonable(value: Any) -> Any:
    """A JSON-ready copy of configs made of dataclasses, enums, tuples and numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and value != value:  # NaN
        return "nan"
    if isinstance(value, float) and value in (float("inf"), float("-inf")):
        return str(value)
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


def git_commit(cwd: str | Path = ".") -> dict[str, Any]:
    """HEAD and whether the working tree differs from it (None when not a git checkout)."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=cwd, capture_output=True, text=True, timeout=10,
                               check=True).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": head, "dirty": dirty}


# the libraries whose arithmetic a closed-loop episode's outcome depends on
NUMERIC_PACKAGES = ("numpy", "scipy", "mujoco", "torch", "numba", "onnxruntime")


@cache
def software() -> dict[str, str]:
    """Python's and the numerical libraries' versions ("absent" where not installed) and the
    CPU: what besides the commit decides the arithmetic, so besides the commit what decides an
    episode's outcome (the same code gave 189 and 191 successes on 200 calib episodes on two
    installs, docs/evaluation.md)."""
    out = {"python": platform.python_version()}
    for name in NUMERIC_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    out["machine"] = platform.machine()
    out["cpu"] = _cpu_model()
    return out


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def checkpoint_hashes(*folders: str | None) -> dict[str, dict[str, str]]:
    """sha256 of every file of each checkpoint folder (manifest and weights), keyed by the
    folder as named (a default name is read under the project home, `wavego.paths.locate`)."""
    out: dict[str, dict[str, str]] = {}
    for folder in folders:
        if folder is None or not paths.locate(folder).is_dir():
            continue
        out[str(folder)] = {p.name: sha256_file(p)
                            for p in sorted(paths.locate(folder).iterdir())
                            if p.is_file() and p.suffix in (".json", ".safetensors")}
    return out


def run_manifest(method: str, suite: str, config: RunConfig, episode_ids: list[str],
                 episodes_sha256: str | None, max_sim_s: float | None,
                 extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """What run.json records. ``key`` hashes everything that changes a result."""
    body = {"method": method, "suite": suite, "config": jsonable(config),
            "checkpoints": checkpoint_hashes(config.checkpoint, config.goal_head,
                                             getattr(config, "risk_artifact", None)),
            "episodes": episode_ids, "episodes_sha256": episodes_sha256,
            "max_sim_s": max_sim_s, "seeds": {"env_reset": config.seed}}
    key = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
    return {"version": RUN_VERSION, "key": key, **body, "git": git_commit(),
            "software": software(), **({"extra": dict(extra)} if extra else {})}


def _warn_if_moved(path: Path, old: Mapping[str, Any], new: Mapping[str, Any]) -> None:
    """The key hashes the configuration and the checkpoints, not the code nor the software:
    a run resumed at another commit, or with another version of a numerical library
    (`software`), mixes episodes of two versions. Said, not refused — resuming after a crash
    on the same code is what the folder is for. (An edited tree is not compared: run.json
    says ``dirty``, not what the edit was.)"""
    was, now = old.get("git") or {}, new.get("git") or {}
    if was.get("commit") and now.get("commit") and was["commit"] != now["commit"]:
        warnings.warn(f"{path}: resuming a run made at commit {str(was['commit'])[:12]} with "
                      f"the code at {str(now['commit'])[:12]}; the episodes finished before "
                      "are kept as they were", stacklevel=3)
    sw_was, sw_now = old.get("software") or {}, new.get("software") or {}
    moved = sorted(k for k in sw_was.keys() & sw_now.keys() if sw_was[k] != sw_now[k])
    if moved:  # a folder from before run.json named them is not compared
        said = ", ".join(f"{k} {sw_was[k]} -> {sw_now[k]}" for k in moved)
        warnings.warn(f"{path}: resuming a run made with other software ({said}); the "
                      "episodes finished before are kept as they were", stacklevel=3)


def child_path(root: str | Path, name: str, field: str = "id") -> Path:
    """``root / name`` where ``name`` comes from data (an episode id): refused with
    InvalidValue naming ``field`` unless it resolves to a path strictly inside ``root``
    (symbolic links followed), so no id, however it got past validation, writes elsewhere."""
    base = Path(root).resolve()
    path = Path(root) / name
    if base not in path.resolve().parents:
        raise InvalidValue(field, name, f"would leave the output folder {root}")
    return path


class RunFileError(InvalidValue):
    """A run folder's ``run.json`` is unreadable, not JSON (truncated, edited) or not a run
    record: the message names the file."""


def read_run_json(path: str | Path) -> dict[str, Any]:
    """The run record ``path`` (a run folder's ``run.json``), or `RunFileError` naming the
    file when it cannot be read, is not JSON or is not a JSON object."""
    p = Path(path)
    hint = "not a run this code wrote; move the folder aside or use a new --out"
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RunFileError("run.json", str(p), f"unreadable ({exc}); {hint}") from None
    try:
        old = _json.loads(text)
    except _json.JsonError as exc:  # malformed, nested too deeply, a huge integer
        raise RunFileError("run.json", str(p), f"not valid JSON, truncated or edited ({exc}); "
                                                f"{hint}") from None
    if not isinstance(old, dict):
        raise RunFileError("run.json", str(p), f"holds a JSON {type(old).__name__}, not an "
                                                f"object; {hint}")
    return old


class StaleRunError(ConfigError):
    """The run folder holds a run of another configuration (another method, checkpoint,
    episode list, ...): its rows cannot be resumed into this run."""


class RunFolder:
    """One resumable run; see the module docstring."""

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self.manifest = manifest
        self.ledger = root / LEDGER
        self._done: dict[str, dict[str, Any]] | None = None

    @classmethod
    def open(cls, root: str | Path, manifest: dict[str, Any]) -> RunFolder:
        path = Path(root)
        path.mkdir(parents=True, exist_ok=True)
        run_json = path / "run.json"
        if run_json.is_file():
            old = read_run_json(run_json)
            if old.get("key") != manifest["key"]:
                raise StaleRunError("out", str(path),
                                  f"holds a run of another configuration ({old.get('method')} "
                                  f"on {old.get('suite')}, key {str(old.get('key'))[:12]}); "
                                  "use a new --out")
            _warn_if_moved(path, old, manifest)
            manifest = old
        else:
            write_json(run_json, manifest, indent=2)
        return cls(path, manifest)

    def episode_dir(self, episode_id: str) -> Path:
        """``OUT/episodes/<id>``; InvalidValue if the id would lead out of that folder."""
        return child_path(self.root / "episodes", episode_id)

    def finished(self) -> dict[str, dict[str, Any]]:
        """Finished rows by episode id, each validated (`wavego.eval.ledger.LedgerRow`); a
        torn last line is cut off the file, any other bad line raises `LedgerFileError`."""
        if self._done is not None:
            return self._done
        done: dict[str, dict[str, Any]] = {}
        if self.ledger.is_file():
            rows, good = read_ledger(self.ledger)
            for row in rows:
                done.setdefault(row.episode_id, row.to_dict())
            if good < self.ledger.stat().st_size:
                with self.ledger.open("r+b") as fh:
                    fh.truncate(good)
                    fh.flush()
                    os.fsync(fh.fileno())
        self._done = done
        return done

    def append(self, row: dict[str, Any]) -> bool:
        """Append one finished episode (flush + fsync); False if its id is already there.
        InvalidValue, before anything is written, if the row is not a valid `LedgerRow`."""
        done = self.finished()
        record = LedgerRow.from_dict(row)
        if record.episode_id in done:
            return False
        line = json.dumps(row, separators=(",", ":"), allow_nan=False) + "\n"
        with self.ledger.open("a", encoding="utf-8") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())
        done[record.episode_id] = record.to_dict()
        return True

    def rows(self, order: list[str] | None = None) -> list[dict[str, Any]]:
        """Finished rows, in ``order`` (episode ids) where given."""
        done = self.finished()
        ids = order if order is not None else list(done)
        return [done[i] for i in ids if i in done]

    def write_summary(self, summary: Mapping[str, Any]) -> None:
        write_json(self.root / "summary.json", jsonable(summary), indent=2)
