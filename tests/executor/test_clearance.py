"""The swept-footprint clearance check along the pending prefix."""

from __future__ import annotations

import numpy as np

from wavego.executor import ClearanceChecker, ClearanceConfig
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import Observation, Proprio


def _scan_with_point(x: float, y: float, n: int = 360, max_range: float = 8.0) -> Observation:
    """A scan whose only return is the beam pointing at (x, y) in the body frame."""
    ranges = np.full(n, max_range, np.float32)
    beam = round(np.arctan2(y, x) / (2 * np.pi / n)) % n
    ranges[beam] = np.hypot(x, y)
    rgb = np.zeros((4, 4, 3), np.uint8)
    prop = Proprio(vx=0.0, vy=0.0, wz=0.0, body_height=0.34, roll=0.0, pitch=0.0,
                   mode=Mode.WALK, stamp=1.0)
    return Observation(t=1.0, rgb=rgb, depth=np.ones((4, 4), np.float32), rgbd_stamp=1.0,
                       lidar=ranges, lidar_stamp=1.0, lidar_max_range=max_range, proprio=prop)


def _checker() -> ClearanceChecker:
    return ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig())


def test_an_obstacle_ahead_blocks_the_current_command_only_when_in_reach() -> None:
    obs = _scan_with_point(1.2, 0.0)
    assert _checker().swept_clear(obs, (0.5, 0.0, 0.0), 0.1)  # 0.1 s at 0.5 m/s: short of it
    # ... but the rest of the prefix drives into it: cancelled now, not when it is next
    assert not _checker().swept_clear(obs, (0.5, 0.0, 0.0), 0.1, queue=((0.5, 0.0, 0.0),) * 15)


def test_a_robot_inside_the_margin_may_back_or_slide_away_but_never_push_deeper() -> None:
    front = _scan_with_point(0.37, 0.0)  # inside the inflated footprint (half length 0.35+0.05)
    assert not _checker().swept_clear(front, (0.3, 0.0, 0.0), 0.1)  # pushing into it
    assert _checker().swept_clear(front, (-0.3, 0.0, 0.0), 0.1)  # backing away
    side = _scan_with_point(0.0, 0.18)  # inside the inflated half width (0.155 + 0.05)
    assert not _checker().swept_clear(side, (0.0, 0.2, 0.0), 0.1)  # sideways into it
    assert _checker().swept_clear(side, (0.0, -0.2, 0.0), 0.1)  # sideways away from it
    # sliding along it keeps its 2.5 cm gap: allowed (the margin is not a wall)
    assert _checker().swept_clear(side, (0.3, 0.0, 0.0), 0.1)
    assert not _checker().swept_clear(side, (0.0, 0.0, 0.8), 0.1)  # turning in place into it


def test_a_robot_nosed_into_a_corner_can_back_out() -> None:
    # measured deadlock (id-0019): a wall return 0.04 m inside the inflated half width at the
    # front-right corner; the old rule asked every sample to reduce the penetration, which
    # backing straight out does not (the lateral depth stays), so every back-off was refused
    corner = _scan_with_point(0.339, -0.165)
    assert _checker().swept_clear(corner, (-0.2, 0.0, 0.0), 0.1, queue=((-0.2, 0.0, 0.0),) * 3)
    assert not _checker().swept_clear(corner, (0.0, -0.2, 0.0), 0.1)  # sideways into it
    assert not _checker().swept_clear(corner, (0.0, 0.0, -0.5), 0.1)  # swinging the nose in


def test_a_turn_sweeps_the_corners() -> None:
    corner = _scan_with_point(0.30, 0.30)  # clear of the footprint, in the corner's arc
    assert _checker().swept_clear(corner, (0.0, 0.0, 0.0), 0.1)
    assert not _checker().swept_clear(corner, (0.0, 0.0, 1.0), 0.1, queue=((0.0, 0.0, 1.0),) * 4)


def test_the_estop_stops_translation_towards_a_return_not_away_from_it() -> None:
    ahead = _scan_with_point(0.35 + 0.08, 0.0)  # 8 cm in front of the nose
    assert _checker().emergency(ahead, (0.3, 0.0, 0.0))
    assert not _checker().emergency(ahead, (-0.3, 0.0, 0.0))


def test_a_creeping_turn_beside_a_wall_passes_the_estop_unless_it_pushes_into_it() -> None:
    # measured deadlock: a 0.01–0.05 m/s forward creep plus a turn next to a wall was stopped
    # with its turn, every time, and the robot never rotated free
    wall = _scan_with_point(0.35 + 0.06, 0.0)  # 6 cm in front: within the 0.12 m stop distance
    assert not _checker().emergency(wall, (0.03, 0.0, 0.5))  # creep + turn: clear for 0.1 s
    assert not _checker().emergency(wall, (0.0, 0.0, 0.5))
    touching = _scan_with_point(0.35 + 0.002, 0.0)  # 2 mm from the nose
    assert _checker().emergency(touching, (0.03, 0.0, 0.0))  # the creep pushes into it
    assert not _checker().emergency(touching, (-0.03, 0.0, 0.0))
