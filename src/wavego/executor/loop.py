"""`drive_plant`: the controller loop of a `Runtime` on a `Plant`, tick by tick (tests,
examples and simulated runs; a real robot's loop is its own)."""

from __future__ import annotations

from wavego.executor.protocols import Plant
from wavego.executor.runtime import Runtime
from wavego.types import Observation


def drive_plant(runtime: Runtime, plant: Plant, ticks: int) -> Observation:
    """Run ``ticks`` controller ticks of ``runtime`` on ``plant``; returns the last observation.

    The first plant tick gets no command (the plant's TTL guard holds zero drive); after that
    the command decided on each delivered observation is published in the same tick.
    """
    obs = plant.tick(None)
    for _ in range(ticks):
        obs = plant.tick(runtime.tick(obs))
    return obs
