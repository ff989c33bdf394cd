"""`wavego risk collect`: on-policy risk-label rollouts into crash-safe, resumable shards.

The episodes are ``make_suite(split, episodes, seed)``; shard k holds episodes
``[k·E, (k+1)·E)`` and is a pure function of (config, k), so the shards do not depend on the
number of workers or on interruptions. The storage follows `wavego.predictor.shards`: each
shard is a deterministic safetensors file written to a temp file and renamed into place,
``index.json`` lists the finished shards with their sha256 (rewritten atomically after each
one), ``manifest.json`` the config, counts and wall time. Resuming the same command removes
temp leftovers, keeps the shards whose hash still matches and produces the rest; a folder
of another config (other predictor checkpoint, thresholds, split, ...) is refused.

Shard tensors: ``rec.*`` one row per replanning time (`EpisodeRecords`), ``ep.*`` one row per
episode, ``ep.offset`` (E + 1,) locating each episode's rows.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load as st_load
from tqdm import tqdm

from wavego import paths
from wavego._atomic import sha256_file
from wavego._lifetime import parent_bound
from wavego.calibrate.rollout import EpisodeRecords, RolloutConfig, rollout
from wavego.errors import ConfigError
from wavego.predictor.shards import (
    ShardError,
    ShardPlan,
    encode_safetensors,
    read_json,
    remove_temp_files,
    sha256_bytes,
    write_json_atomic,
)
from wavego.risk.cues import SCALAR_CUES, STEP_CUES
from wavego.risk.labels import CAUSES
from wavego.sim.episodes import SUITES, make_suite

FORMAT = "wavego-risk-shards/1"
INDEX, MANIFEST = "index.json", "manifest.json"
REC_KEYS = ("tick", "t", "step", "scalar", "started", "causes", "observed")
EP_KEYS = ("index", "success", "collisions", "ticks", "replans", "offset")


def _predictor_id(checkpoint: str) -> str:
    """The checkpoint's identity: the sha256 of its manifest (which hashes its files)."""
    path = paths.locate(checkpoint) / "manifest.json"
    if not path.is_file():
        raise ConfigError("checkpoint", checkpoint, "no manifest.json: not a predictor checkpoint")
    return sha256_file(path)


@dataclass(frozen=True)
class RiskCollectConfig(ShardPlan):
    split: str = "train"
    episodes: int = 80
    seed: int = 0
    episodes_per_shard: int = 4
    rollout: RolloutConfig = field(default_factory=RolloutConfig)

    def __post_init__(self) -> None:
        self._check_plan(SUITES)

    def to_dict(self) -> dict[str, Any]:
        r = self.rollout
        return {"format": FORMAT, "split": self.split, "episodes": self.episodes,
                "seed": self.seed, "episodes_per_shard": self.episodes_per_shard,
                "checkpoint": r.checkpoint, "predictor_id": _predictor_id(r.checkpoint),
                "goal_head": r.goal_head, "env_seed": r.env_seed, "setting": r.setting.value,
                "failure": r.failure.to_dict(), "cues": r.cues.__dict__,
                # a collection of another cue list cannot be resumed or fitted by this code
                "step_cues": list(STEP_CUES), "scalar_cues": list(SCALAR_CUES)}

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def _pack(records: Sequence[EpisodeRecords], lo: int) -> dict[str, np.ndarray]:
    offs = np.concatenate([[0], np.cumsum([len(r.tick) for r in records])]).astype(np.int64)
    out = {f"rec.{k}": np.concatenate([getattr(r, k) for r in records]) for k in REC_KEYS}
    out["rec.episode"] = np.concatenate([np.full(len(r.tick), lo + i, np.int64)
                                         for i, r in enumerate(records)])
    out.update({"ep.index": np.arange(lo, lo + len(records), dtype=np.int64),
                "ep.success": np.array([r.success for r in records], np.uint8),
                "ep.collisions": np.array([r.collisions for r in records], np.int64),
                "ep.ticks": np.array([r.ticks for r in records], np.int64),
                "ep.replans": np.array([r.replans for r in records], np.int64),
                "ep.offset": offs})
    return out


def produce_shard(out: Path, config: RiskCollectConfig, shard: int) -> dict[str, Any]:
    """Roll out shard ``shard``'s episodes and write it; returns its index entry."""
    lo, hi = config.shard_range(shard)
    specs = make_suite(config.split, hi, config.seed)[lo:hi]
    records = [rollout(spec, config.rollout) for spec in specs]
    meta = {"format": FORMAT, "shard": str(shard), "config_sha256": config.digest(),
            "episode_ids": json.dumps([s.id for s in specs])}
    data = encode_safetensors(_pack(records, lo), meta)
    name = f"shard-{shard:05d}.safetensors"
    from wavego._atomic import write_bytes

    write_bytes(out / name, data)
    return {"file": name, "shard": shard, "episodes": [lo, hi], "bytes": len(data),
            "records": int(sum(len(r.tick) for r in records)), "sha256": sha256_bytes(data)}


def _worker(task: tuple[Path, RiskCollectConfig, int]) -> dict[str, Any]:
    # torch threads: LearnedPredictor sets 1 when it loads (OMP_NUM_THREADS=1 in the script)
    return produce_shard(*task)


def read_shard(path: Path, sha256: str | None) -> dict[str, np.ndarray]:
    """A shard's tensors; with ``sha256`` the file must match it (else `ShardError`)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ShardError(f"risk shard {path.name}: cannot read: {exc}") from exc
    if sha256 is not None and sha256_bytes(data) != sha256:
        raise ShardError(f"risk shard {path.name}: sha256 does not match the index; delete it "
                         "and resume the collection")
    try:
        tensors = st_load(data)
    except Exception as exc:  # safetensors raises its own types
        raise ShardError(f"risk shard {path.name}: not a safetensors file: {exc}") from exc
    missing = [f"rec.{k}" for k in (*REC_KEYS, "episode") if f"rec.{k}" not in tensors] + [
        f"ep.{k}" for k in EP_KEYS if f"ep.{k}" not in tensors]
    if missing:
        raise ShardError(f"risk shard {path.name}: tensor {missing[0]!r} is missing")
    return tensors


def _prepare(out: Path, config: RiskCollectConfig) -> tuple[list[dict[str, Any]], list[str]]:
    out.mkdir(parents=True, exist_ok=True)
    removed = remove_temp_files(out)
    done: list[dict[str, Any]] = []
    if (out / INDEX).exists():
        index = read_json(out / INDEX)
        if not isinstance(index, dict) or index.get("config_sha256") != config.digest():
            raise ConfigError("out", str(out), "holds a risk collection with another config "
                              "(predictor, split, thresholds, cue list...); use a new folder")
        for e in index.get("shards", []):
            path = out / str(e.get("file"))
            if path.is_file() and sha256_file(path) == e.get("sha256") and (
                    list(e.get("episodes", [])) == list(config.shard_range(int(e["shard"])))):
                done.append(e)
            elif path.exists():
                path.unlink()
    elif any(out.glob("shard-*.safetensors")):
        raise ConfigError("out", str(out), "holds shards but no index: not a folder to resume")
    names = {e["file"] for e in done}
    for path in out.glob("shard-*.safetensors"):  # renamed into place but never indexed
        if path.name not in names:
            path.unlink()
    return sorted(done, key=lambda e: int(e["shard"])), removed


def _write_index(out: Path, config: RiskCollectConfig, done: list[dict[str, Any]]) -> None:
    write_json_atomic(out / INDEX, {"format": FORMAT, "config_sha256": config.digest(),
                                    "config": config.to_dict(),
                                    "shards": sorted(done, key=lambda e: int(e["shard"]))})


def collect(out: Path, config: RiskCollectConfig, workers: int = 1,
            progress: bool = True) -> dict[str, Any]:
    """Produce every missing shard of ``config`` in ``out``; returns the manifest."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("workers", workers, "must be an integer >= 1")
    t0 = time.perf_counter()
    done, removed = _prepare(out, config)
    _write_index(out, config, done)
    have = {int(e["shard"]) for e in done}
    tasks = [(out, config, s) for s in range(config.n_shards) if s not in have]
    bar = tqdm(total=config.episodes, initial=sum(e["episodes"][1] - e["episodes"][0]
                                                  for e in done),
               desc=f"risk collect {config.split}", unit="ep", disable=not progress)
    try:
        if workers == 1 or len(tasks) <= 1:
            results = (_worker(t) for t in tasks)
            for entry in results:
                done.append(entry)
                _write_index(out, config, done)
                bar.update(entry["episodes"][1] - entry["episodes"][0])
        else:
            with mp.get_context("spawn").Pool(min(workers, len(tasks)),
                                              **parent_bound()) as pool:
                for entry in pool.imap_unordered(_worker, tasks):
                    done.append(entry)
                    _write_index(out, config, done)
                    bar.update(entry["episodes"][1] - entry["episodes"][0])
    finally:
        bar.close()
    data = load_collection(out)
    fails = data["causes"][data["started"] == 1]
    manifest = {"format": FORMAT, "config_sha256": config.digest(), "config": config.to_dict(),
                "complete": len(done) == config.n_shards, "workers": workers,
                "wall_s": round(time.perf_counter() - t0, 2), "removed_temp_files": removed,
                "episodes": len(data["ep_success"]), "records": len(data["tick"]),
                "started": int(data["started"].sum()),
                "episode_success": int(data["ep_success"].sum()),
                "cause_steps": {n: int(((fails & b) != 0).sum()) for n, b in CAUSES.items()}}
    write_json_atomic(out / MANIFEST, manifest)
    return manifest


def load_collection(folder: Path) -> dict[str, np.ndarray]:
    """Every indexed shard of a collection (hash-checked), concatenated: record arrays under
    their names, episode arrays as ``ep_<name>``."""
    index = read_json(folder / INDEX)
    if not isinstance(index, dict) or index.get("format") != FORMAT:
        raise ShardError(f"{folder}: not a {FORMAT} collection (no valid {INDEX})")
    shards = sorted(index.get("shards", []), key=lambda e: int(e["shard"]))
    if not shards:
        raise ShardError(f"{folder}: the collection holds no finished shard yet")
    parts = [read_shard(folder / str(e["file"]), str(e["sha256"])) for e in shards]
    out = {k: np.concatenate([p[f"rec.{k}"] for p in parts]) for k in (*REC_KEYS, "episode")}
    cues = (out["step"].shape[-1], out["scalar"].shape[-1])
    if cues != (len(STEP_CUES), len(SCALAR_CUES)):
        raise ShardError(f"{folder}: collected with {cues[0]} step and {cues[1]} scalar cues; "
                         f"this code computes {len(STEP_CUES)} and {len(SCALAR_CUES)} "
                         f"({', '.join(STEP_CUES)}; {', '.join(SCALAR_CUES)}): re-collect "
                         "into a new folder")
    for k in EP_KEYS[:-1]:
        out[f"ep_{k}"] = np.concatenate([p[f"ep.{k}"] for p in parts])
    return out
