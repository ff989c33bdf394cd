"""The same tasks give the same rows in-process, in a process pool and on a local Ray cluster."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from wavego.errors import ConfigError
from wavego.eval.backends import Task, run_tasks
from wavego.sim.episodes import make_suite

CAP = 1.0


def _tasks(out: Path) -> list[Task]:
    return [Task("oracle", e.to_dict(), str(out / e.id), max_sim_s=CAP)
            for e in make_suite("id", 2, 0)]


def _run(tasks: list[Task], backend: str, workers: int) -> dict[str, dict[str, Any]]:
    rows: dict[str, dict[str, Any]] = {}

    def keep(row: dict[str, Any]) -> None:
        assert row["episode_id"] not in rows
        rows[row["episode_id"]] = {k: v for k, v in row.items() if k != "wall_s"}

    run_tasks(tasks, keep, backend=backend, workers=workers)
    return rows


def test_ray_local_cluster_matches_process_backend(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    here = _run(_tasks(tmp_path / "local"), "process", 1)
    ray_rows = _run(_tasks(tmp_path / "ray"), "ray", 1)
    assert here == ray_rows and len(here) == 2
    assert all(r["sim_s"] == pytest.approx(CAP) for r in here.values())


def test_bad_backend_and_workers_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="backend"):
        run_tasks(_tasks(tmp_path), lambda r: None, backend="slurm")
    with pytest.raises(ConfigError, match="workers"):
        run_tasks(_tasks(tmp_path), lambda r: None, workers=0)
    with pytest.raises(ConfigError, match="max_sim_s"):
        Task("oracle", {}, "x", max_sim_s=0.0)
