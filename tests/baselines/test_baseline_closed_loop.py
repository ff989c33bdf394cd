"""Every baseline completes a (truncated) closed-loop episode through the real executor."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from wavego.assembly import PREDICTORS, RunConfig
from wavego.baselines import baseline_names
from wavego.eval.closed_loop import run_episode
from wavego.executor import read_audit
from wavego.sim.episodes import make_suite


@pytest.mark.parametrize("method", baseline_names())
def test_completes_a_truncated_episode(method: str, tiny_ckpts: dict[str, Path],
                                       tmp_path: Path) -> None:
    assert method in PREDICTORS
    episode = dataclasses.replace(make_suite("id", 1, 0)[0], timeout_s=2.0)
    config = RunConfig(predictor=method, selector="fixed8", checkpoint=str(tiny_ckpts[method]),
                       goal_head=None)
    r = run_episode(episode, config, tmp_path)
    assert r.predictor == method and r.interruption
    assert r.predictor_calls > 0 and r.runtime["predictor_failures"] == {}
    assert r.sim_s == pytest.approx(2.0, abs=0.05)
    assert r.plant["nonfinite_replaced"] == 0
    dispatched = [x for x in read_audit(tmp_path / "audit.jsonl") if not x.rejected]
    assert len(dispatched) == r.runtime["dispatches"]
