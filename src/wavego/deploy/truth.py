"""The privileged view the reference predictor (a TEST DEVICE) needs, fed over the wire.

`ReferencePredictor` plans on the true map and reads the robot's true pose, mode, the world
time and the movers. In a deploy against ``wavego sim serve`` the map comes from the same
episode built locally (``shadow``); pose, mode, time and movers come from the simulator's
``ground_truth`` topic, the movers extrapolated at their last published velocity. No real
robot has that topic: over a robot only a learned predictor runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from wavego.deploy.zenoh_link import PlantUnavailable
from wavego.robot_spec import Mode
from wavego.sim.world import World


@dataclass(frozen=True)
class _MoverView:
    x: float
    y: float
    vx: float
    vy: float
    radius: float
    t0: float

    def position_at(self, t: float) -> tuple[float, float]:
        dt = t - self.t0
        return (self.x + self.vx * dt, self.y + self.vy * dt)


class GroundTruthWorld:
    """Duck-types the part of `World` the reference predictor reads."""

    def __init__(self, shadow: World, feed: Callable[[], dict[str, Any] | None],
                 origin: float) -> None:
        self.cfg = shadow.cfg
        self.scene = shadow.scene
        self.grid = shadow.grid
        self._feed = feed
        self._origin = origin

    def _truth(self) -> dict[str, Any]:
        body = self._feed()
        if body is None:
            raise PlantUnavailable("no ground truth arrived (the reference predictor needs "
                                   "wavego sim serve's /wavego/ground_truth)")
        return body

    def pose(self) -> tuple[float, float, float]:
        x, y, yaw = self._truth()["pose"]
        return (float(x), float(y), float(yaw))

    @property
    def mode(self) -> Mode:
        return Mode(self._truth()["mode"])

    @property
    def time(self) -> float:
        return float(self._truth()["stamp"]) - self._origin

    @property
    def movers(self) -> list[_MoverView]:
        body = self._truth()
        t0 = float(body["stamp"]) - self._origin
        return [_MoverView(float(x), float(y), float(vx), float(vy), float(r), t0)
                for x, y, vx, vy, r in body["movers"]]
