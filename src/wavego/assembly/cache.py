"""One loaded model per path per process, shared by every episode the process runs.

Loading a checkpoint hash-checks and deserialises it (about a second for the predictor); an
evaluation runs hundreds of episodes per process, so the factories load each folder once.
The predictors built on a cached model are fresh per episode (their own state, e.g. the CEM
planner's generator, restarts).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

_MODELS: dict[tuple[str, str], Any] = {}


def cached(key: tuple[str, str], load: Callable[[], Any]) -> Any:
    """``load()`` the first time ``key`` (kind, path) is asked for, the same object after."""
    if key not in _MODELS:
        _MODELS[key] = load()
    return _MODELS[key]
