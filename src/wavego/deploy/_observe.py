"""What both wall-clock plants (`Ros2Plant`, `UnitreePlant`) do with their latest readings:
assemble one `Observation` at the time now, failing closed, and wait for a robot.

`assemble` pairs the latest RGB and depth frames (frames of different shapes do not pair:
the depth is zeros stamped -inf, so the executor's freshness check stops the robot), clamps
every stamp to ``t`` and builds the proprioception; `LastGood.observe` keeps the last valid
observation and, when a new one fails validation, counts it through ``on_bad`` and hands
out the last good one re-timed to now (its stamps keep aging); `wait_ready` polls
``missing`` until nothing is, or raises `PlantUnavailable`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from wavego.deploy.zenoh_link import PlantUnavailable
from wavego.errors import InvalidValue
from wavego.robot_spec import Mode
from wavego.types import Observation, Proprio

Stamped = tuple[float, np.ndarray]  # (stamp s, frame)


@dataclasses.dataclass(frozen=True)
class Body:
    """The proprioceptive reading a plant decodes: stamp, body-frame twist, pose angles."""

    stamp: float
    twist: tuple[float, float, float]  # body frame vx, vy, wz
    height: float
    roll: float
    pitch: float
    mode: Mode
    target: Mode | None  # the mode a transition under way goes to


def assemble(t: float, rgb: Stamped, depth: Stamped, scan: Stamped, max_range: float,
             body: Body) -> Observation:
    """The `Observation` at ``t`` from the latest readings; `InvalidValue` if one is bad."""
    d, d_stamp = depth[1], depth[0]
    if d.shape != rgb[1].shape[:2]:  # frames that do not pair: fail closed as stale
        d, d_stamp = np.zeros(rgb[1].shape[:2], np.float32), -np.inf
    prop = Proprio(vx=body.twist[0], vy=body.twist[1], wz=body.twist[2],
                   body_height=body.height, roll=body.roll, pitch=body.pitch, mode=body.mode,
                   transition_active=body.target is not None, transition_target=body.target,
                   stamp=min(body.stamp, t))
    return Observation(t=t, rgb=rgb[1], depth=d, rgbd_stamp=max(min(rgb[0], d_stamp, t), t - 1e6),
                       lidar=scan[1], lidar_stamp=min(scan[0], t), lidar_max_range=max_range,
                       proprio=prop)


class LastGood:
    """The last valid observation of a plant (see the module docstring)."""

    def __init__(self, on_bad: Callable[[str], None]) -> None:
        self._on_bad = on_bad
        self._good: Observation | None = None

    def observe(self, t: float, build: Callable[[], Observation]) -> Observation:
        try:
            obs = build()
        except InvalidValue as err:  # bad data fails closed: the last good one, aging
            self._on_bad(f"observation: {err}"[:200])
            if self._good is None:
                raise PlantUnavailable(f"no valid observation yet: {err}") from err
            return dataclasses.replace(self._good, t=t)
        self._good = obs
        return obs


def wait_ready(missing: Callable[[], list[str]], timeout: float, where: str) -> None:
    """Poll ``missing`` (the topics with nothing delivered yet) until it is empty, or raise
    `PlantUnavailable` naming ``where`` and the silent topics after ``timeout`` s."""
    end = time.monotonic() + timeout
    while (silent := missing()) and time.monotonic() < end:
        time.sleep(0.02)
    if silent:
        raise PlantUnavailable(f"no robot answered on {where} within {timeout:.1f} s: "
                               f"nothing arrived on {', '.join(silent)}")
