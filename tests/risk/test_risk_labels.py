"""Failure events from a ground-truth timeline: collisions, transitions, stalls, censoring."""

from __future__ import annotations

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.risk.labels import (
    CAUSE_COLLISION,
    CAUSE_STALL,
    CAUSE_TRANSITION,
    FailureConfig,
    Timeline,
    failed_within,
    first_failure,
    prefix_outcome,
)

CFG = FailureConfig()


def _timeline(n: int, speed: float = 0.5) -> Timeline:
    cost = 10.0 - speed * 0.02 * np.arange(n)  # metres to go, at speed m/s per 20 ms tick
    return Timeline(np.zeros(n, np.int64), np.zeros(n, np.int64), cost)


def test_a_collision_is_attributed_to_the_command_step_it_happens_in() -> None:
    tl = _timeline(200)
    tl.collisions[37:] = 1  # the contact starts at iteration 37
    causes, observed = prefix_outcome(tl, 10, CFG)
    # step j covers iterations (10 + 5(j-1), 10 + 5j]: 37 lies in j = 6
    assert observed.all() and causes[5] == CAUSE_COLLISION and causes.sum() == CAUSE_COLLISION
    assert first_failure(causes, observed) == (6, 16)


def test_a_failed_transition_is_a_failure_event() -> None:
    tl = _timeline(200)
    tl.transition_faults[51:] = 1
    causes, _ = prefix_outcome(tl, 0, CFG)
    assert causes[10] == CAUSE_TRANSITION


def test_stall_needs_the_whole_window_without_progress() -> None:
    moving, stuck = _timeline(200), _timeline(200, speed=0.0)
    assert not prefix_outcome(moving, 0, CFG)[0].any()
    causes, _ = prefix_outcome(stuck, 0, CFG)
    assert not causes[: CFG.stall_window - 1].any()
    assert (causes[CFG.stall_window - 1:] == CAUSE_STALL).all()
    slow = _timeline(200, speed=0.05)  # 0.04 m per 0.8 s < 0.05 m
    assert prefix_outcome(slow, 0, CFG)[0][CFG.stall_window - 1] == CAUSE_STALL


def test_steps_after_the_episode_end_are_unobserved() -> None:
    _, observed = prefix_outcome(_timeline(40), 10, CFG)
    assert observed.sum() == 5 and not observed[5:].any()  # (40 - 1 - 10) // 5 steps
    y, known = failed_within(np.array([0, 0, 3]), np.array([5, 16, 5]), 8)
    assert list(known) == [False, True, True] and list(y) == [False, False, True]


def test_failure_config_rejects_bad_thresholds() -> None:
    with pytest.raises(ConfigError, match="stall_window"):
        FailureConfig(stall_window=0)
    with pytest.raises(ConfigError, match="min_progress"):
        FailureConfig(min_progress=float("nan"))
    assert FailureConfig.from_dict(CFG.to_dict()) == CFG
