"""Every `RuntimeConfig` field a caller sets reaches the runtime the runner builds.

The runner used to rebuild the config field by field and dropped ``history``: the runtime ran
with the default while result.json recorded the caller's value. It owns two fields
(``interruption`` from the run, ``terminal_mode`` from the episode); the rest must pass.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from wavego.assembly import RunConfig
from wavego.eval import closed_loop
from wavego.executor import (
    BackoffConfig,
    ClearanceConfig,
    FreshnessConfig,
    GateConfig,
    ResidualConfig,
    Runtime,
    RuntimeConfig,
    TimingConfig,
)
from wavego.robot_spec import Mode
from wavego.sim.episodes import make_suite

RUN_OWNS = {"interruption", "terminal_mode"}


def _caller_runtime() -> RuntimeConfig:
    """A config with every field away from its default, the two the run owns included."""
    return RuntimeConfig(timing=TimingConfig(predictor_latency=0.14),
                         freshness=FreshnessConfig(max_lidar_age=0.11),
                         clearance=ClearanceConfig(margin=0.06),
                         residual=ResidualConfig(grace=0.08), gate=GateConfig(clearance=0.06),
                         backoff=BackoffConfig(speed=0.08),
                         candidates=(4, 16), interruption=False, terminal_mode=Mode.WALK,
                         history=3)


def test_the_caller_config_moves_every_field() -> None:
    """Guards the test below: a field added to RuntimeConfig must get a value here."""
    default, custom = RuntimeConfig(), _caller_runtime()
    same = [f.name for f in dataclasses.fields(RuntimeConfig)
            if getattr(custom, f.name) == getattr(default, f.name)]
    assert same == []


def test_every_field_a_caller_sets_reaches_the_runtime(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[RuntimeConfig] = []

    class Recording(Runtime):
        def __init__(self, **kwargs: Any) -> None:
            super().__init__(**kwargs)
            seen.append(self.config)

    monkeypatch.setattr(closed_loop, "Runtime", Recording)
    episode = dataclasses.replace(make_suite("id", 1, 0)[0], timeout_s=0.3)
    custom = _caller_runtime()
    closed_loop.run_episode(episode, RunConfig(runtime=custom, interruption=True), tmp_path)
    assert len(seen) == 1
    got = seen[0]
    for f in dataclasses.fields(RuntimeConfig):
        if f.name not in RUN_OWNS:
            assert getattr(got, f.name) == getattr(custom, f.name), f.name
    assert got.interruption is True and got.terminal_mode == episode.terminal_mode
    recorded = json.loads((tmp_path / "result.json").read_text())["config"]["runtime"]
    assert recorded["history"] == got.history == 3  # the record is what ran
