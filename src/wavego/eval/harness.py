"""One method on one list of episodes into one resumable run folder.

    from wavego.eval.harness import evaluate
    rows = evaluate("wavego", read_episodes("episodes/id.jsonl"), "runs/id-wavego", workers=2)

Finished episodes of an earlier, interrupted call with the same configuration are skipped; the
summary (aggregate metrics with bootstrap intervals) is rewritten atomically at the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from wavego.assembly import method_config
from wavego.errors import ConfigError
from wavego.eval.backends import Task, run_task_rows
from wavego.eval.metrics import aggregate
from wavego.eval.runs import RunFolder, run_manifest
from wavego.eval.stats import bootstrap_ci
from wavego.sim.episodes import EpisodeSpec


@dataclass
class PreparedRun:
    """A run folder opened (or resumed) and the tasks still to run into it."""

    method: str
    suite: str
    folder: RunFolder
    ids: list[str]
    tasks: list[Task]
    seed: int


def prepare(method: str, episodes: Sequence[EpisodeSpec], out: str | Path, *,
            root: str | Path = ".", seed: int = 0, max_sim_s: float | None = None,
            episodes_sha256: str | None = None, setting: str = "route") -> PreparedRun:
    """Open ``out`` for ``method`` on ``episodes`` in ``setting``; raises `ConfigError` if
    it cannot run."""
    if not episodes:
        raise ConfigError("episodes", 0, "need at least one episode")
    suites = {e.suite for e in episodes}
    if len(suites) != 1:
        raise ConfigError("episodes", sorted(suites), "one run folder holds one suite")
    suite = suites.pop()
    config = method_config(method, root, seed, setting)
    ids = [e.id for e in episodes]
    if len(set(ids)) != len(ids):
        raise ConfigError("episodes", "ids", "episode ids must be unique")
    folder = RunFolder.open(out, run_manifest(method, suite, config, ids, episodes_sha256,
                                              max_sim_s))
    done = folder.finished()
    # absolute paths: a Ray worker need not start in this folder
    base = str(Path(root).resolve())
    tasks = [Task(method, e.to_dict(), str(folder.episode_dir(e.id).resolve()), base, seed,
                  max_sim_s, config.setting.value) for e in episodes if e.id not in done]
    return PreparedRun(method, suite, folder, ids, tasks, seed)


def finish(run: PreparedRun, n_boot: int = 1000) -> list[dict[str, Any]]:
    """The run's rows in episode order; writes its summary (atomically)."""
    rows = run.folder.rows(run.ids)
    ci = bootstrap_ci(rows, np.random.default_rng([run.seed, 0xB0]), n_boot=n_boot)
    run.folder.write_summary({"method": run.method, "suite": run.suite,
                              "metrics": aggregate(rows), "ci95": ci, "n_boot": n_boot,
                              "complete": len(rows) == len(run.ids)})
    return rows


def run_prepared(runs: Sequence[PreparedRun], *, workers: int | None = None,
                 backend: str = "process", address: str | None = None,
                 bar: Any = None) -> None:
    """All tasks of ``runs`` through one pool, longest first (`_longest_first`); each row
    goes to the run folder of the task it answers (one method on one suite in two settings
    shares one call). Two runs of one folder are refused before anything runs."""
    folders = [str(r.folder.root.resolve()) for r in runs]
    if len(set(folders)) != len(folders):
        dup = next(f for f in folders if folders.count(f) > 1)
        raise ConfigError("runs", dup, "two runs into one run folder in one call")
    by_dir = {t.out_dir: r for r in runs for t in r.tasks}

    def on_result(task: Task, row: dict[str, Any]) -> None:
        by_dir[task.out_dir].folder.append(row)
        if bar is not None:
            bar.update(1)

    tasks = _longest_first([t for r in runs for t in r.tasks])
    run_task_rows(tasks, on_result, backend=backend, workers=workers, address=address)


# methods whose episodes run to their timeout (NWM + CEM scores 0 %, docs/baselines.md)
_LONG_METHODS = frozenset({"nwm_cem"})


def _longest_first(tasks: list[Task]) -> list[Task]:
    """Tasks expected to take longest first — the image-goal setting's and NWM + CEM's run
    to their timeout — so that a pool does not end on one long episode while the other
    workers idle; otherwise in the given order. Every task's row is the same in any order."""
    return sorted(tasks, key=lambda t: 0 if t.setting == "image" or t.method in _LONG_METHODS
                  else 1)


def evaluate(method: str, episodes: Sequence[EpisodeSpec], out: str | Path, *,
             workers: int | None = None, backend: str = "process", address: str | None = None,
             root: str | Path = ".", seed: int = 0, max_sim_s: float | None = None,
             episodes_sha256: str | None = None, n_boot: int = 1000,
             progress: bool = True, setting: str = "route") -> list[dict[str, Any]]:
    """Run ``method`` on ``episodes`` (resuming ``out``); returns the rows in episode order.

    Raises `ConfigError` before running anything when the method cannot run here, or when
    ``n_boot`` (used for the summary, after the episodes) or ``workers`` is not >= 1."""
    if n_boot < 1:
        raise ConfigError("n_boot", n_boot, "bootstrap resamples: must be >= 1")
    if workers is not None and workers < 1:
        raise ConfigError("workers", workers, "must be >= 1")
    run = prepare(method, episodes, out, root=root, seed=seed, max_sim_s=max_sim_s,
                  episodes_sha256=episodes_sha256, setting=setting)
    total = len(run.ids)
    with tqdm(total=total, initial=total - len(run.tasks), desc=f"{method}/{run.suite}",
              unit="ep", disable=not progress, dynamic_ncols=True) as bar:
        run_prepared([run], workers=workers, backend=backend, address=address, bar=bar)
    return finish(run, n_boot)
