"""`collect`: expert rollouts with noisy execution into crash-safe, resumable shards.

The episodes are ``make_suite(split, episodes, seed)``; shard k holds episodes
``[k·E, (k+1)·E)`` (E = ``episodes_per_shard``) and is a pure function of (config, k): every
episode draws from its own generator keyed by (seed, episode index), so the shards do not
depend on the number of workers or on interruptions. Workers (spawned processes) produce whole
shards; only the parent writes the index, after each shard, atomically.

Resume: an existing folder with the same config is continued — leftover temp files are
removed, indexed shards are verified by sha256 and skipped (a mismatch is deleted and redone),
a complete shard that was renamed into place but not yet indexed is verified by its header and
adopted, everything else is produced. A folder holding another config is refused.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from wavego._atomic import sha256_file
from wavego._lifetime import parent_bound
from wavego.errors import ConfigError
from wavego.predictor.batch import NODE_ABSENT, SUBGOALS
from wavego.predictor.record import RecordConfig, pack_records, record_episode
from wavego.predictor.shards import (
    EVENTS,
    FORMAT,
    INDEX,
    MANIFEST,
    ShardEntry,
    ShardError,
    ShardPlan,
    read_index,
    read_metadata,
    read_shard,
    remove_temp_files,
    shard_name,
    write_index,
    write_json_atomic,
    write_shard,
)
from wavego.predictor.tags import ONSET_TAGS
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import SUITES, EpisodeSpec, make_suite
from wavego.sim.noise import PERTURB_POLICY


@dataclass(frozen=True)
class CollectConfig(ShardPlan):
    """What is collected. The number of workers is not part of it (it changes nothing)."""

    split: str = "train"
    episodes: int = 200
    seed: int = 0
    episodes_per_shard: int = 4
    record: RecordConfig = field(default_factory=RecordConfig)

    def __post_init__(self) -> None:
        self._check_plan(SUITES)

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "split": self.split, "episodes": self.episodes,
                "seed": self.seed, "episodes_per_shard": self.episodes_per_shard,
                "record": self.record.to_dict()}

    def digest(self) -> str:
        """Hash of everything that decides the shards' content."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class CollectResult:
    out: Path
    shards_total: int
    shards_made: int  # produced by this call (the rest were already done)
    episodes: int
    steps: int
    bytes: int
    wall_s: float
    removed_temp: tuple[str, ...]
    manifest: dict[str, Any]


def produce_shard(out: Path, config: CollectConfig, shard: int,
                  episodes: Sequence[EpisodeSpec]) -> ShardEntry:
    """Record shard ``shard`` (its ``episodes`` are that slice of the suite) and write it."""
    lo, hi = config.shard_range(shard)
    if len(episodes) != hi - lo:
        raise ConfigError("episodes", len(episodes), f"shard {shard} holds {hi - lo}")
    env = ImageNavEnv()
    records = [record_episode(env, spec, lo + k, config.seed, config.record)
               for k, spec in enumerate(episodes)]
    meta = {"episode_ids": json.dumps([s.id for s in episodes]), "split": config.split,
            "config_sha256": config.digest(),
            "texts": json.dumps([r.text for r in records])}
    return write_shard(out, shard, pack_records(records), meta, (lo, hi))


def _worker(task: tuple[Path, CollectConfig, int, list[EpisodeSpec]]) -> ShardEntry:
    return produce_shard(*task)


def _verified(out: Path, config: CollectConfig, entries: list[ShardEntry]
              ) -> list[ShardEntry]:
    """Indexed shards whose file still matches its hash; bad files are deleted."""
    good = []
    for e in entries:
        path = out / e.file
        if e.file == shard_name(e.shard) and e.episodes == config.shard_range(e.shard) and \
                path.exists() and sha256_file(path) == e.sha256:
            good.append(e)
        elif path.exists():
            path.unlink()
    return good


def _adopt(out: Path, config: CollectConfig, shard: int) -> ShardEntry | None:
    """A complete shard renamed into place before the index caught up (crash in between)."""
    path = out / shard_name(shard)
    try:
        meta = read_metadata(path)
        if meta.get("config_sha256") != config.digest() or meta.get("shard") != str(shard):
            raise ShardError(f"{path.name} belongs to another collection")
        tensors = read_shard(path, None)
    except ShardError:
        path.unlink()
        return None
    return ShardEntry(path.name, shard, config.shard_range(shard),
                      tuple(json.loads(meta["episode_ids"])), len(tensors["step.exec_action"]),
                      len(tensors["frame.rgb"]), path.stat().st_size, sha256_file(path))


def _prepare(out: Path, config: CollectConfig) -> tuple[list[ShardEntry], list[str]]:
    """Clean up, verify and adopt what a previous run left; returns done entries, removed."""
    out.mkdir(parents=True, exist_ok=True)
    removed = remove_temp_files(out)
    done: list[ShardEntry] = []
    if (out / INDEX).exists():
        head, entries = read_index(out)
        if head.get("config_sha256") != config.digest():
            raise ConfigError("out", str(out), "holds a collection with another config "
                              f"({head.get('config', {})}); use a new folder")
        done = _verified(out, config, entries)
    elif any(out.glob("shard-*.safetensors")):
        raise ConfigError("out", str(out), "holds shards but no index: not a folder to resume")
    have = {e.shard for e in done}
    for shard in range(config.n_shards):
        if shard not in have and (out / shard_name(shard)).exists():
            adopted = _adopt(out, config, shard)
            if adopted is not None:
                done.append(adopted)
    for path in out.glob("shard-*.safetensors"):  # files beyond this config's shards
        if path.name not in {e.file for e in done}:
            path.unlink()
    return sorted(done, key=lambda e: e.shard), removed


def _previous_wall(out: Path, config: CollectConfig) -> float:
    """Wall time spent by earlier (interrupted or finished) runs into this folder."""
    path = out / MANIFEST
    if not path.exists():
        return 0.0
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return 0.0
    if not isinstance(old, dict) or old.get("config_sha256") != config.digest():
        return 0.0
    value = old.get("wall_s_total", 0.0)
    return float(value) if isinstance(value, int | float) else 0.0


def git_commit() -> str | None:
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


def _counts(out: Path, entries: list[ShardEntry]) -> dict[str, Any]:
    """Totals over the finished shards (reads the small step/episode tensors back)."""
    events = np.zeros(len(EVENTS), np.int64)
    tags = dict.fromkeys((str(t.name).lower() for t in ONSET_TAGS), 0)
    collisions = successes = with_language = aborted = policy_steps = with_node = 0
    subgoals = np.zeros(len(SUBGOALS), np.int64)
    for e in entries:
        ts = read_shard(out / e.file, e.sha256)
        subgoals += ts["step.task_state"][:, 3: 3 + len(SUBGOALS)].round().astype(
            np.int64).sum(axis=0)
        if "step.node" in ts:
            with_node += int((ts["step.node"][:, NODE_ABSENT] == 0).sum())
        events += np.bincount(ts["step.event"].astype(np.int64), minlength=len(EVENTS))
        for t in ONSET_TAGS:
            tags[str(t.name).lower()] += int(((ts["step.onsets"] & int(t)) != 0).sum())
        collisions += int(ts["step.collided"].sum())
        policy_steps += int((ts["step.perturb"] == PERTURB_POLICY).sum())
        successes += int(ts["episode.success"].sum())
        aborted += int(ts["episode.aborted"].sum())
        with_language += int(ts["episode.has_language"].sum())
    return {"episodes": sum(e.episodes[1] - e.episodes[0] for e in entries),
            "steps": sum(e.steps for e in entries), "frames": sum(e.frames for e in entries),
            "bytes": sum(e.bytes for e in entries), "shards": len(entries),
            "expert_successes": successes, "expert_aborted": aborted,
            "with_language": with_language,
            "failure_events": {n: int(c) for n, c in zip(EVENTS, events, strict=True)},
            "collisions": collisions, "onsets": tags, "policy_steps": policy_steps,
            # c_t's next subgoal over the steps (the run-time reasoner's, see `taskstate`)
            "subgoals": {str(g): int(c) for g, c in zip(SUBGOALS, subgoals, strict=True)},
            "steps_with_node": with_node}


def collect(out: Path, config: CollectConfig, workers: int = 1, progress: bool = True,
            on_shard: Callable[[ShardEntry], None] | None = None) -> CollectResult:
    """Produce every missing shard of ``config`` in ``out`` (resuming what is there)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("workers", workers, "must be an integer >= 1")
    t0 = time.perf_counter()
    done, removed = _prepare(out, config)
    head = {"format": FORMAT, "split": config.split, "seed": config.seed,
            "episodes": config.episodes, "episodes_per_shard": config.episodes_per_shard,
            "config_sha256": config.digest(), "config": config.to_dict()}
    write_index(out, head, done)
    have = {e.shard for e in done}
    todo = [s for s in range(config.n_shards) if s not in have]
    specs = make_suite(config.split, config.episodes, config.seed) if todo else []
    tasks = [(out, config, s, specs[slice(*config.shard_range(s))]) for s in todo]
    bar = tqdm(total=config.episodes, initial=sum(e.episodes[1] - e.episodes[0] for e in done),
               desc=f"collect {config.split}", unit="ep", disable=not progress)

    def finished(entry: ShardEntry) -> None:
        done.append(entry)
        write_index(out, head, done)
        bar.update(entry.episodes[1] - entry.episodes[0])
        if on_shard is not None:
            on_shard(entry)

    try:
        if workers == 1 or len(tasks) <= 1:
            for task in tasks:
                finished(_worker(task))
        else:
            with mp.get_context("spawn").Pool(min(workers, len(tasks)),
                                              **parent_bound()) as pool:
                for entry in pool.imap_unordered(_worker, tasks):
                    finished(entry)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    before = _previous_wall(out, config)
    done.sort(key=lambda e: e.shard)
    counts = _counts(out, done)
    made = [e for e in done if e.shard in set(todo)]
    made_eps = sum(e.episodes[1] - e.episodes[0] for e in made)
    made_steps = sum(e.steps for e in made)
    manifest = {
        **head, "counts": counts, "noise": config.record.noise.to_dict(),
        "git_commit": git_commit(), "workers": workers, "wall_s": round(wall, 3),
        "wall_s_total": round(before + wall, 3),
        "shards_made_this_run": len(made), "removed_temp_files": removed,
        "episodes_per_s": round(made_eps / wall, 3) if wall > 0 else None,
        "samples_per_s": round(made_steps / wall, 1) if wall > 0 else None,
        "complete": len(done) == config.n_shards,
    }
    write_json_atomic(out / MANIFEST, manifest)
    return CollectResult(out, config.n_shards, len(made), counts["episodes"], counts["steps"],
                         counts["bytes"], wall, tuple(removed), manifest)
