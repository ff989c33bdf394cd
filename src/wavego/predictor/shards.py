"""On-disk format of collected transitions: safetensors shards, an index and a manifest.

A collection folder holds

* ``shard-00000.safetensors`` … — each a group of whole episodes, flat arrays at three levels:
  ``frame.*`` (one row per delivered observation, T_e + 1 per episode), ``step.*`` (one row per
  command step, T_e per episode) and ``episode.*`` (one row per episode; ``frame_offset`` and
  ``step_offset`` (E + 1,) locate each episode's rows inside the shard). `SCHEMA` lists every
  tensor with its dtype and trailing shape. The safetensors metadata carries the format tag,
  the shard number, the episode ids and the collection's config hash.
* ``index.json`` — the shards done so far with their episodes, step and frame counts, sizes and
  sha256; rewritten atomically after each shard.
* ``manifest.json`` — split, seed, full config, counts, git commit, wall time.

Crash safety: a shard is written to ``<name>.tmp`` in the same folder, flushed and fsync'ed,
then renamed into place, so a shard file is either complete or absent; JSON files likewise.
Only safetensors and JSON are ever read back (no pickle, no ``np.load`` of objects).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load as st_load

from wavego._atomic import write_bytes
from wavego.errors import ConfigError, InvalidValue, WaveGoError
from wavego.predictor.batch import (
    ACTION_DIM,
    DISP_DIM,
    LANG_LEN,
    NODE_ABSENT,
    NODE_DIM,
    PROPRIO_DIM,
    TASK_DIM,
)
from wavego.sim.expert import Phase

FORMAT = "wavego-shards/1"
INDEX = "index.json"
MANIFEST = "manifest.json"
TMP_SUFFIX = ".tmp"

# per-step failure cause (from the world's tally deltas over the step)
EVENT_NONE = 0
EVENT_INSTABILITY = 1  # a transition started while moving or tilted: failed, robot stumbled
EVENT_HEAD_STRIKE = 2  # stood up under a low barrier: failed, dropped back
EVENTS = ("none", "instability", "head_strike")
NO_MODE = -1  # in mode-event columns: no event
PHASES: tuple[Phase, ...] = (Phase.DRIVE, Phase.SWITCH, Phase.TERMINAL)  # `step.phase` codes

S, N = "S", "N"  # image side and LiDAR beams: fixed per collection, read from the data
# name -> (dtype, trailing shape); "S"/"N" are filled in from the data
SCHEMA: dict[str, tuple[str, tuple[int | str, ...]]] = {
    "frame.rgb": ("uint8", (S, S, 3)),
    "frame.depth": ("float16", (S, S)),
    "frame.lidar": ("float16", (N,)),
    "frame.proprio": ("float32", (PROPRIO_DIM,)),
    "frame.mode": ("int8", ()),
    "frame.transition": ("uint8", ()),
    "frame.stamps": ("float64", (3,)),  # capture stamps: rgbd, lidar, proprio
    "frame.time": ("float64", ()),
    "step.exec_action": ("float32", (ACTION_DIM,)),  # what the robot got (noise included)
    "step.label_action": ("float32", (ACTION_DIM,)),  # the expert's clean action
    "step.label_mode": ("int8", ()),
    "step.label_event": ("int8", ()),  # expert mode event (mode id) or NO_MODE
    "step.exec_event": ("int8", ()),  # executed mode event (premature ones included)
    "step.label_done": ("uint8", ()),
    "step.task_state": ("float32", (TASK_DIM,)),  # c_t as the runtime's reasoner gives it
    "step.node": ("float32", (NODE_DIM,)),  # c_t's next route node (`encode_node`)
    # ground truth for the target-displacement loss (never an input): the next node's and
    # the goal's position in the robot's true body frame, m; and which of the two exist
    "step.displacement": ("float32", (DISP_DIM,)),
    "step.displacement_valid": ("uint8", (2,)),
    "step.event": ("int8", ()),  # EVENT_* caused by this step's execution
    "step.collided": ("uint8", ()),  # a new collision during this step
    "step.onsets": ("uint8", ()),  # raw `wavego.predictor.tags.Tag` onset bits
    "step.perturb": ("uint8", ()),  # `wavego.sim.noise.PERTURB_*`
    "step.phase": ("uint8", ()),  # expert phase: 0 drive, 1 switch, 2 terminal
    "step.yielding": ("uint8", ()),
    "episode.goal_rgb": ("uint8", (S, S, 3)),
    "episode.language": ("int32", (LANG_LEN,)),
    "episode.has_language": ("uint8", ()),
    "episode.index": ("int64", ()),  # position in the collection's episode list
    "episode.scene_seed": ("int64", ()),
    "episode.terminal_mode": ("int8", ()),  # mode id or NO_MODE
    "episode.success": ("uint8", ()),
    "episode.aborted": ("uint8", ()),  # the expert could not replan: ended early
    "episode.frame_offset": ("int64", ()),  # (E + 1,)
    "episode.step_offset": ("int64", ()),  # (E + 1,)
}


# tensors a collection made before route memory lacks: read back as "no node, no label"
OPTIONAL: frozenset[str] = frozenset({"step.node", "step.displacement",
                                      "step.displacement_valid"})


def fill_optional(tensors: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``tensors`` with every missing `OPTIONAL` tensor filled in (an old collection)."""
    n = len(tensors["step.exec_action"])
    if "step.node" not in tensors:
        node = np.zeros((n, NODE_DIM), np.float32)
        node[:, NODE_ABSENT] = 1.0
        tensors["step.node"] = node
    tensors.setdefault("step.displacement", np.zeros((n, DISP_DIM), np.float32))
    tensors.setdefault("step.displacement_valid", np.zeros((n, 2), np.uint8))
    return tensors


class ShardError(WaveGoError, ValueError):
    """A shard or index on disk is missing, malformed or does not match its recorded hash."""

    exit_code = 2  # the data folder the invocation names is unusable


@dataclass(frozen=True)
class ShardEntry:
    """One completed shard, as the index records it."""

    file: str
    shard: int
    episodes: tuple[int, int]  # [lo, hi) positions in the collection's episode list
    episode_ids: tuple[str, ...]
    steps: int
    frames: int
    bytes: int
    sha256: str

    def to_dict(self) -> dict[str, Any]:
        return {"file": self.file, "shard": self.shard, "episodes": list(self.episodes),
                "episode_ids": list(self.episode_ids), "steps": self.steps,
                "frames": self.frames, "bytes": self.bytes, "sha256": self.sha256}

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> ShardEntry:
        try:
            lo, hi = d["episodes"]
            return ShardEntry(str(d["file"]), int(d["shard"]), (int(lo), int(hi)),
                              tuple(str(i) for i in d["episode_ids"]), int(d["steps"]),
                              int(d["frames"]), int(d["bytes"]), str(d["sha256"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ShardError(f"index entry {dict(d)!r} is malformed: {exc}") from exc


class ShardPlan:
    """What a sharded collection config shares (`CollectConfig`, the risk collection's):
    ``episodes`` of ``split`` from ``seed``, ``episodes_per_shard`` whole episodes a shard.
    Subclasses are frozen dataclasses declaring these fields; they call `_check_plan`."""

    split: str
    episodes: int
    seed: int
    episodes_per_shard: int

    def _check_plan(self, splits: tuple[str, ...]) -> None:
        if self.split not in splits:
            raise ConfigError("split", self.split, f"must be one of {splits}")
        for name, lo in (("episodes", 1), ("episodes_per_shard", 1), ("seed", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < lo:
                raise ConfigError(name, value, f"must be an integer >= {lo}")

    @property
    def n_shards(self) -> int:
        return -(-self.episodes // self.episodes_per_shard)

    def shard_range(self, shard: int) -> tuple[int, int]:
        lo = shard * self.episodes_per_shard
        return lo, min(lo + self.episodes_per_shard, self.episodes)


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.safetensors"


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _atomic_write(path: Path, data: bytes) -> None:
    """Crash-safe write; its temp file ends in `TMP_SUFFIX`, which a resumed collection
    removes as a leftover."""
    write_bytes(path, data, suffix=TMP_SUFFIX)


def write_json_atomic(path: Path, obj: Any) -> None:
    _atomic_write(path, (json.dumps(obj, indent=1, sort_keys=True) + "\n").encode())


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ShardError(f"{path}: cannot read JSON: {exc}") from exc


def remove_temp_files(folder: Path) -> list[str]:
    """Delete leftovers of interrupted writes; returns their names."""
    gone = []
    for p in sorted(folder.glob(f"*{TMP_SUFFIX}")):
        p.unlink()
        gone.append(p.name)
    return gone


def check_tensors(tensors: Mapping[str, np.ndarray]) -> None:
    """Every `SCHEMA` tensor present, with its dtype, consistent lengths and trailing shapes."""
    missing = sorted(set(SCHEMA) - set(tensors) - OPTIONAL)
    if missing:
        raise ShardError(f"tensor {missing[0]!r} is missing")
    dims = {S: tensors["frame.rgb"].shape[1:2], N: tensors["frame.lidar"].shape[1:2]}
    n_ep = len(tensors["episode.goal_rgb"])
    lengths = {"frame": len(tensors["frame.rgb"]), "step": len(tensors["step.exec_action"]),
               "episode": n_ep}
    for name, (dtype, trail) in SCHEMA.items():
        if name not in tensors:
            continue  # an optional tensor of an older collection
        arr = tensors[name]
        if str(arr.dtype) != dtype:
            raise ShardError(f"tensor {name!r} has dtype {arr.dtype}, expected {dtype}")
        want: tuple[int, ...] = ()
        for d in trail:
            want += dims[d] if isinstance(d, str) else (d,)
        rows = n_ep + 1 if name.endswith("_offset") else lengths[name.split(".")[0]]
        if arr.shape != (rows, *want):
            raise ShardError(f"tensor {name!r} has shape {arr.shape}, expected {(rows, *want)}")
    fo, so = tensors["episode.frame_offset"], tensors["episode.step_offset"]
    if fo[0] != 0 or so[0] != 0 or fo[-1] != lengths["frame"] or so[-1] != lengths["step"] or \
            not np.array_equal(np.diff(fo), np.diff(so) + 1):
        raise ShardError("episode offsets do not match the frame/step rows (T + 1 frames, T steps)")


_ST_DTYPES = {"uint8": "U8", "int8": "I8", "int16": "I16", "int32": "I32", "int64": "I64",
              "float16": "F16", "float32": "F32", "float64": "F64", "bool": "BOOL"}


def encode_safetensors(tensors: Mapping[str, np.ndarray], metadata: Mapping[str, str]) -> bytes:
    """A standard safetensors file, byte-deterministic: tensors in name order, the JSON header
    with sorted keys and padded to 8 bytes. (The library's writer orders the metadata through
    a hash map, so equal content could give different bytes and different sha256.)"""
    header: dict[str, Any] = {"__metadata__": dict(sorted(metadata.items()))}
    blobs, pos = [], 0
    for name in sorted(tensors):
        arr = np.ascontiguousarray(tensors[name])
        if str(arr.dtype) not in _ST_DTYPES:
            raise InvalidValue(name, str(arr.dtype), f"dtype must be one of {sorted(_ST_DTYPES)}")
        raw = arr.astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
        header[name] = {"dtype": _ST_DTYPES[str(arr.dtype)], "shape": list(arr.shape),
                        "data_offsets": [pos, pos + len(raw)]}
        blobs.append(raw)
        pos += len(raw)
    head = json.dumps(header, sort_keys=True, separators=(",", ":")).encode()
    head += b" " * (-len(head) % 8)
    return len(head).to_bytes(8, "little") + head + b"".join(blobs)


def write_shard(folder: Path, shard: int, tensors: Mapping[str, np.ndarray],
                metadata: Mapping[str, str], episodes: tuple[int, int]) -> ShardEntry:
    """Write one shard crash-safely (temp file, fsync, rename) and return its index entry."""
    check_tensors(tensors)
    meta = {"format": FORMAT, "shard": str(shard), **metadata}
    data = encode_safetensors(tensors, meta)
    name = shard_name(shard)
    _atomic_write(folder / name, data)
    ids = tuple(json.loads(meta.get("episode_ids", "[]")))
    return ShardEntry(name, shard, episodes, ids, len(tensors["step.exec_action"]),
                      len(tensors["frame.rgb"]), len(data), sha256_bytes(data))


def read_metadata(path: Path) -> dict[str, str]:
    """The safetensors header metadata of a shard (reads the header only)."""
    try:
        with path.open("rb") as f:
            n = int.from_bytes(f.read(8), "little")
            if not 0 < n < 100_000_000:
                raise ShardError(f"{path.name}: not a safetensors file (header size {n})")
            header = json.loads(f.read(n))
    except (OSError, json.JSONDecodeError) as exc:
        raise ShardError(f"{path.name}: unreadable safetensors header: {exc}") from exc
    meta = header.get("__metadata__", {})
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ShardError(f"{path.name}: not a {FORMAT} shard (metadata {meta!r})")
    return {str(k): str(v) for k, v in meta.items()}


def read_shard(path: Path, sha256: str | None) -> dict[str, np.ndarray]:
    """Load a shard; with ``sha256`` the file must match it, else `ShardError` naming it."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ShardError(f"shard {path.name}: cannot read: {exc}") from exc
    if sha256 is not None and sha256_bytes(data) != sha256:
        raise ShardError(f"shard {path.name}: sha256 {sha256_bytes(data)[:16]}… does not match "
                         f"the index ({sha256[:16]}…): the file was changed or corrupted; "
                         "delete it and resume the collection to rebuild it")
    try:
        tensors = st_load(data)
    except Exception as exc:  # safetensors raises its own error types
        raise ShardError(f"shard {path.name}: not a readable safetensors file: {exc}") from exc
    check_tensors(tensors)
    return tensors


def read_index(folder: Path) -> tuple[dict[str, Any], list[ShardEntry]]:
    """The index's header fields and its shard entries (sorted by shard number)."""
    path = folder / INDEX
    if not path.exists():
        raise ShardError(f"{folder}: no {INDEX} (not a collection folder, or nothing done yet)")
    raw = read_json(path)
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise ShardError(f"{path}: not a {FORMAT} index")
    entries = [ShardEntry.from_dict(d) for d in raw.get("shards", [])]
    head = {k: v for k, v in raw.items() if k != "shards"}
    return head, sorted(entries, key=lambda e: e.shard)


def write_index(folder: Path, head: Mapping[str, Any], entries: list[ShardEntry]) -> None:
    entries = sorted(entries, key=lambda e: e.shard)
    totals = {"shards": len(entries), "episodes": sum(e.episodes[1] - e.episodes[0]
                                                     for e in entries),
              "steps": sum(e.steps for e in entries), "frames": sum(e.frames for e in entries),
              "bytes": sum(e.bytes for e in entries)}
    if head.get("format", FORMAT) != FORMAT:
        raise InvalidValue("format", head.get("format"), f"must be {FORMAT}")
    write_json_atomic(folder / INDEX, {**head, "format": FORMAT, "totals": totals,
                                       "shards": [e.to_dict() for e in entries]})
