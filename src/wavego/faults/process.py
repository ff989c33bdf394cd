"""Process faults: SIGKILL of a real `wavego collect` process at random points, then resume.

A reference collection is made uncut, in a subprocess. Then a second folder is collected by
a subprocess that is SIGKILLed (its whole process group) at a random point — once 0 or 1
more shards have been indexed (drawn), plus a random 0–0.4 s (mid-shard, between a shard's
rename and the index update, or during start-up) — restarted, killed again, ... and
finally run to completion. Records lost: reference shards
absent from the resumed collection or different from it; duplicates: a shard listed twice in
the index, or a shard file the index does not list.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from wavego.errors import ConfigError
from wavego.predictor.shards import INDEX, ShardError, read_index, read_shard
from wavego.sim.episodes import make_suite, write_episodes


class Job(Protocol):
    """A command that writes records into a folder and resumes into it."""

    @property
    def records(self) -> int: ...  # how many records a full run makes

    def argv(self, out: Path) -> list[str]: ...

    def done(self, out: Path) -> list[tuple[str, str]]: ...  # (key, content) per record


@dataclass(frozen=True)
class CollectJob:
    """`wavego collect` of a few short episodes, one shard each: small, so kills land mid-run."""

    episodes: int = 5
    max_steps: int = 30
    seed: int = 7
    split: str = "train"

    @property
    def records(self) -> int:
        return self.episodes

    def argv(self, out: Path) -> list[str]:
        return [sys.executable, "-m", "wavego.cli.main", "collect", "--split", self.split,
                "--episodes", str(self.episodes), "--seed", str(self.seed),
                "--episodes-per-shard", "1", "--max-steps", str(self.max_steps),
                "--workers", "1", "--no-progress", "--out", str(out)]

    def done(self, out: Path) -> list[tuple[str, str]]:
        return [(str(shard), sha) for shard, sha in _indexed(out)]


@dataclass(frozen=True)
class EvaluateJob:
    """`wavego evaluate` of the privileged oracle on a few capped episodes: a run folder."""

    episodes_file: Path
    n: int = 5
    max_sim_s: float = 1.5
    method: str = "oracle"

    @property
    def records(self) -> int:
        return self.n

    @staticmethod
    def write_episodes(path: Path, n: int, seed: int = 0) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_episodes(path, make_suite("id", n, seed))
        return path

    def argv(self, out: Path) -> list[str]:
        return [sys.executable, "-m", "wavego.cli.main", "evaluate", "--method", self.method,
                "--episodes", str(self.episodes_file), "--n", str(self.n), "--max-sim-s",
                str(self.max_sim_s), "--workers", "1", "--n-boot", "10", "--out", str(out)]

    def done(self, out: Path) -> list[tuple[str, str]]:
        """Every complete ledger line's episode id (a torn last line is not a record)."""
        path = out / "episodes.jsonl"
        if not path.is_file():
            return []
        rows = []
        for line in path.read_bytes().split(b"\n"):
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
            if isinstance(row, dict) and "episode_id" in row:
                rows.append((str(row["episode_id"]), ""))
        return rows


@dataclass(frozen=True)
class KillOutcome:
    kills: int  # SIGKILLs delivered to a running collection
    delays_s: list[float]
    records_at_kill: list[int]  # records on disk when each kill landed
    reference_records: int
    resumed_records: int
    records_lost: int
    duplicates: int
    unreadable: int  # shard files present that fail their format check
    completed: bool  # the final resume exited 0
    wall_s: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _run(argv: list[str], timeout: float) -> tuple[int, float]:
    t0 = time.perf_counter()
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                         timeout=timeout, check=False)
    return res.returncode, time.perf_counter() - t0


def _indexed(out: Path) -> list[tuple[int, str]]:
    if not (out / INDEX).exists():
        return []
    try:
        return [(e.shard, e.sha256) for e in read_index(out)[1]]
    except (ShardError, ValueError, OSError):
        return []


def kill_collect(work: str | Path, rng: np.random.Generator, kills: int = 3,
                 job: CollectJob | None = None, timeout: float = 120.0) -> KillOutcome:
    """Collect ``job`` once uncut and once with ``kills`` SIGKILLs; compare the two."""
    return kill_and_resume(work, rng, job or CollectJob(), kills, timeout)


def kill_and_resume(work: str | Path, rng: np.random.Generator, job: Job, kills: int = 3,
                    timeout: float = 120.0) -> KillOutcome:
    """Run ``job`` once uncut and once with ``kills`` SIGKILLs; compare the records."""
    t0 = time.perf_counter()
    root = Path(work)
    ref, cut = root / "reference", root / "killed"
    if ref.exists() or cut.exists():  # a finished folder would resume with nothing to kill
        raise ConfigError("work", str(root), "already holds a reference/killed run; use a "
                          "new folder")
    rc, _ = _run(job.argv(ref), timeout)
    if rc != 0:
        raise RuntimeError(f"reference collection failed with exit status {rc}")
    delays, at_kill = [], []
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    for _ in range(kills):
        done = len(job.done(cut))
        if done >= job.records - 1:
            break  # leave the last shard to the final resume
        # a random point: once 0 or 1 more shards are indexed, a random part of a shard later
        target = done + int(rng.integers(0, 2))
        after = float(rng.uniform(0.0, 0.4))
        t_start = time.perf_counter()
        proc = subprocess.Popen(job.argv(cut), start_new_session=True, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while proc.poll() is None and len(job.done(cut)) < target and (
                time.perf_counter() - t_start < timeout):
            time.sleep(0.01)
        try:
            proc.wait(timeout=after)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the group we started, nothing else
            proc.wait()
            delays.append(round(time.perf_counter() - t_start, 3))
            at_kill.append(len(job.done(cut)))
    rc, _ = _run(job.argv(cut), timeout)
    reference = dict(job.done(ref))
    resumed = job.done(cut)
    have = dict(resumed)
    lost = sum(1 for key, content in reference.items() if have.get(key) != content)
    listed = {key for key, _ in resumed}
    files = sorted(cut.glob("shard-*.safetensors")) if cut.exists() else []
    extra = sum(1 for p in files if str(int(p.stem.split("-")[1])) not in listed)
    unreadable = 0
    for p in files:
        try:
            read_shard(p, None)
        except (ShardError, ValueError, OSError):
            unreadable += 1
    return KillOutcome(kills=len(delays), delays_s=delays, records_at_kill=at_kill,
                       reference_records=len(reference), resumed_records=len(resumed),
                       records_lost=lost, duplicates=len(resumed) - len(listed) + extra,
                       unreadable=unreadable, completed=rc == 0,
                       wall_s=round(time.perf_counter() - t0, 3))
