"""Where episodes run: in this process, in a local process pool, or as Ray tasks.

A `Task` names everything an episode needs as plain JSON (method name, checkpoint root,
episode spec, output folder, optional time cap), so a worker rebuilds the `RunConfig` from the
method registry itself and the same task gives the same row on every backend. Rows come back
to the caller, which alone writes the run folder, keyed by episode id: a task Ray retries
after a lost worker rewrites its own episode folder and its second row is dropped.

``process`` uses ``spawn`` workers (no forked copies of loaded models or threads), each pinned
to one thread and ended with this process however it ends (`wavego._lifetime`). ``ray``
connects to ``address`` (an existing cluster) or starts a local one with ``workers`` CPUs;
the cluster's nodes need this package installed and the checkpoint root reachable at the
same path.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from wavego._lifetime import parent_bound
from wavego.assembly import method_config
from wavego.errors import ConfigError
from wavego.eval.closed_loop import run_episode
from wavego.eval.metrics import episode_row
from wavego.sim.episodes import spec_from_dict

BACKENDS: tuple[str, ...] = ("process", "ray")
OnRow = Callable[[dict[str, Any]], None]
OnTaskRow = Callable[["Task", dict[str, Any]], None]  # the task and its row


@dataclass(frozen=True)
class Task:
    """One episode of one method, as plain data."""

    method: str
    episode: dict[str, Any]  # EpisodeSpec.to_dict()
    out_dir: str
    root: str = "."  # where checkpoints/ is
    seed: int = 0
    max_sim_s: float | None = None  # cap the episode's timeout (smoke runs, tests)
    setting: str = "route"  # `wavego.assembly.Setting`: route memory or the goal image alone

    def __post_init__(self) -> None:
        if self.max_sim_s is not None and not self.max_sim_s > 0:
            raise ConfigError("max_sim_s", self.max_sim_s, "must be positive")

    @property
    def episode_id(self) -> str:
        return str(self.episode["id"])


def run_task(task: Task) -> dict[str, Any]:
    """Run one task here; returns its row (`wavego.eval.metrics.episode_row`)."""
    spec = spec_from_dict(task.episode)
    if task.max_sim_s is not None and task.max_sim_s < spec.timeout_s:
        spec = dataclasses.replace(spec, timeout_s=float(task.max_sim_s))
    config = method_config(task.method, task.root, task.seed, task.setting)
    out = Path(task.out_dir)
    result = run_episode(spec, config, out)
    return episode_row(result.to_dict(), out / "audit.jsonl", task.method)


def _init_worker() -> None:
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))


def run_tasks(tasks: Iterable[Task], on_row: OnRow, backend: str = "process",
              workers: int | None = None, address: str | None = None) -> None:
    """Run ``tasks``, calling ``on_row`` (in this process) once per finished task."""
    run_task_rows(tasks, lambda _task, row: on_row(row), backend, workers, address)


def run_task_rows(tasks: Iterable[Task], on_result: OnTaskRow, backend: str = "process",
                  workers: int | None = None, address: str | None = None) -> None:
    """`run_tasks`, calling ``on_result(task, row)``: which task a row answers, for callers
    whose rows alone would not tell (one method on one suite in two settings)."""
    todo = list(tasks)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ConfigError("workers", n, "must be >= 1")
    if backend not in BACKENDS:
        raise ConfigError("backend", backend, f"must be one of {BACKENDS}")
    if not todo:
        return
    if backend == "ray":
        _run_ray(todo, on_result, n, address)
    elif n == 1:
        for task in todo:
            on_result(task, run_task(task))
    else:
        _run_pool(todo, on_result, n)


def _run_pool(tasks: list[Task], on_result: OnTaskRow, workers: int) -> None:
    ctx = get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx,
                             **parent_bound(_init_worker)) as pool:
        pending: dict[Future[dict[str, Any]], Task] = {pool.submit(run_task, t): t
                                                       for t in tasks}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    on_result(pending.pop(fut), fut.result())
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


def _run_ray(tasks: list[Task], on_result: OnTaskRow, workers: int, address: str | None
             ) -> None:
    try:
        import ray
    except ImportError as err:
        raise ConfigError("backend", "ray",
                          "ray is not installed: pip install 'wavego[ray]'") from err
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=2)(_ray_task)
        refs = {remote.remote(dataclasses.asdict(t)): t for t in tasks}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                on_result(refs[ref], ray.get(ref))
    finally:
        if started:
            ray.shutdown()


def _ray_task(task: dict[str, Any]) -> dict[str, Any]:
    _init_worker()
    return run_task(Task(**task))
