"""Typed errors survive a process boundary: a worker's error reaches the parent unchanged."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from wavego.errors import (
    DependencyNotInstalled,
    EpisodeFileError,
    InvalidValue,
    ResetNeeded,
    RouteRecordingFailed,
    WaveGoError,
)
from wavego.eval.runs import StaleRunError
from wavego.predictor.checkpoint import CheckpointError
from wavego.reasoner.vlm import FailureKind, VLMFailure

MADE = [
    InvalidValue("checkpoint", "/x/predictor", "checkpoint missing"),
    EpisodeFileError("eps.jsonl", 3, "goal", "must be 2 numbers"),
    RouteRecordingFailed("calib-0001", "the expert did not reach the goal"),
    DependencyNotInstalled("av", "video", "--video"),
    CheckpointError(Path("/x/predictor"), "no manifest.json"),
    StaleRunError("out", "/runs/a", "made by another config"),
    VLMFailure(FailureKind.BUDGET, "tokens", 9000, "spent", attempts=2, latency=0.5),
    ResetNeeded("step before reset"),
]


@pytest.mark.parametrize("error", MADE, ids=lambda e: type(e).__name__)
def test_an_error_pickles_as_itself(error: WaveGoError) -> None:
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is type(error)
    assert str(again) == str(error)
    assert vars(again) == vars(error)


def _raise_invalid(value: str) -> None:
    raise InvalidValue("checkpoint", value, "checkpoint missing")


def test_a_worker_error_reaches_the_parent_typed() -> None:
    # Exception's own pickling calls the class with the message alone; InvalidValue needs
    # (field, value, reason), so the pool used to fail with a TypeError of its own instead
    with ProcessPoolExecutor(1) as pool, pytest.raises(InvalidValue) as caught:
        pool.submit(_raise_invalid, "/x/predictor").result()
    assert caught.value.field == "checkpoint" and caught.value.value == "/x/predictor"
    assert "checkpoint missing" in str(caught.value)
