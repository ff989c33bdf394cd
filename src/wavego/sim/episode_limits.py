"""Physical bounds of an episode spec: every position, radius, speed and time an episode
file may hold, checked by `EpisodeSpec` (so by `read_episodes` and `spec_from_dict` too).

An `InvalidValue` names the field (``goal_radius``, ``start[0]``, ``obstacles[2].radius``,
``obstacles[0].waypoints[1][0]``), the value and the allowed range with its unit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from wavego.errors import InvalidValue

if TYPE_CHECKING:
    from wavego.sim.episodes import EpisodeSpec

# Physical bounds of an episode (m, s, rad), generous around every generated and shipped one
# (scenes span under 20 m, goal radius 0.5 m, timeouts up to 80 s, movers of 0.18-0.28 m at
# up to 1.2 m/s): a value outside is an editing error or an attack, never an episode.
POSITION_LIMIT_M = 100.0  # |x| and |y| of every start, goal, goal-image pose and waypoint
YAW_LIMIT = 2 * math.pi
GOAL_RADIUS_M = 2.0  # (0, 2]
TIMEOUT_LIMIT_S = 3600.0  # (0, 1 h]
L_STAR_LIMIT_M = 1000.0  # (0, 1 km]
OBSTACLE_LIMITS = {"radius": 1.0, "height": 3.0, "speed": 5.0}  # (0, limit], m and m/s
OBSTACLE_START_LIMIT_S = TIMEOUT_LIMIT_S  # [0, 1 h]
MAX_OBSTACLES = 64
MAX_WAYPOINTS = 64


def _within(name: str, value: float, hi: float, unit: str, *, lo: float = 0.0,
            open_lo: bool = True) -> None:
    inside = (lo < value if open_lo else lo <= value) and value <= hi
    if not inside:
        raise InvalidValue(name, value, f"must lie in {'(' if open_lo else '['}{lo:g}, {hi:g}]"
                                        f" {unit}")


def check_bounds(spec: EpisodeSpec) -> None:
    """Physical bounds of ``spec`` (its types and finiteness are checked already)."""
    for name in ("start", "goal", "goal_image_pose"):
        for i, v in enumerate(getattr(spec, name)[:2]):
            _within(f"{name}[{i}]", v, POSITION_LIMIT_M, "m", lo=-POSITION_LIMIT_M,
                    open_lo=False)
    for name in ("start", "goal_image_pose"):
        _within(f"{name}[2]", getattr(spec, name)[2], YAW_LIMIT, "rad", lo=-YAW_LIMIT,
                open_lo=False)
    _within("goal_radius", spec.goal_radius, GOAL_RADIUS_M, "m")
    _within("timeout_s", spec.timeout_s, TIMEOUT_LIMIT_S, "s")
    _within("l_star", spec.l_star, L_STAR_LIMIT_M, "m")
    if len(spec.obstacles) > MAX_OBSTACLES:
        raise InvalidValue("obstacles", len(spec.obstacles), f"at most {MAX_OBSTACLES} movers")
    for k, ob in enumerate(spec.obstacles):
        pre = f"obstacles[{k}]."
        for name, hi in OBSTACLE_LIMITS.items():
            _within(pre + name, getattr(ob, name), hi, "m/s" if name == "speed" else "m")
        _within(pre + "start_time", ob.start_time, OBSTACLE_START_LIMIT_S, "s", open_lo=False)
        if len(ob.waypoints) > MAX_WAYPOINTS:
            raise InvalidValue(pre + "waypoints", len(ob.waypoints),
                               f"at most {MAX_WAYPOINTS} waypoints")
        for i, point in enumerate(ob.waypoints):
            for j, v in enumerate(point):
                _within(f"{pre}waypoints[{i}][{j}]", v, POSITION_LIMIT_M, "m",
                        lo=-POSITION_LIMIT_M, open_lo=False)
