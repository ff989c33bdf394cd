"""SIGKILL of a real `wavego collect` process at random points, then resume: no shard is
lost, none is duplicated, every shard file on disk is complete."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.faults import CollectJob, kill_collect
from wavego.predictor.shards import read_index


def test_killed_collection_resumes_without_loss_or_duplicates(tmp_path: Path) -> None:
    job = CollectJob(episodes=4, max_steps=80)  # a shard takes longer than the kill window
    res = kill_collect(tmp_path, np.random.default_rng(5), kills=2, job=job)
    assert res.kills >= 1, "no kill landed while the collection ran"
    assert any(n < job.episodes for n in res.records_at_kill)  # killed mid-collection
    assert res.completed and res.reference_records == job.episodes
    assert res.records_lost == 0 and res.duplicates == 0 and res.unreadable == 0
    shards = [e.shard for e in read_index(tmp_path / "killed")[1]]
    assert sorted(shards) == list(range(job.episodes))


def test_a_used_folder_is_refused(tmp_path: Path) -> None:
    """Resuming a finished folder would kill nothing: the runner wants a fresh one."""
    (tmp_path / "killed").mkdir()
    with pytest.raises(ConfigError, match="new folder"):
        kill_collect(tmp_path, np.random.default_rng(0), kills=1)
