"""Localisation on a route: only forward, progress in [0, 1], and the last node reached by a
robot that drives on its own drifting odometry."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.robot_spec import Mode
from wavego.route import Route, RouteStats
from wavego.route.tracker import LiveRoute, RouteTracker, TrackerConfig
from wavego.sim.odometry import Odometry, OdometryConfig
from wavego.types import U8

STATS = RouteStats(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0))


def _route(points: list[tuple[float, float]], modes: list[Mode] | None = None) -> Route:
    """A route through ``points`` (odometry frame = world frame, start at the origin)."""
    n = len(points)
    yaws = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in itertools.pairwise(points)]
    poses = np.array([(x, y, yaws[min(i, n - 2)]) for i, (x, y) in enumerate(points)])
    poses[0, 2] = 0.0
    return Route("t", np.zeros((n, 4, 4, 3), np.uint8), np.ones((n, 4, 4), np.float32), poses,
                 tuple(modes or [Mode.WHEEL] * n), poses.copy(), STATS)


def _l_route() -> Route:
    """4 m east, then 3 m north, a node every 0.5 m; walk from (4, 1.5) on."""
    pts = [(0.5 * k, 0.0) for k in range(9)] + [(4.0, 0.5 * k) for k in range(1, 7)]
    modes = [Mode.WALK if (x == 4.0 and y >= 1.5) else Mode.WHEEL for x, y in pts]
    return _route(pts, modes)


def _dense(route: Route, step: float = 0.02) -> list[tuple[float, float, float]]:
    out = []
    p = route.poses
    for a, b in itertools.pairwise(p):
        d = math.dist(a[:2], b[:2])
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        for k in range(max(1, round(d / step))):
            t = k * step / d
            out.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), heading))
    out.append((float(p[-1, 0]), float(p[-1, 1]), float(p[-1, 2])))
    return out


def test_fed_its_own_poses_the_tracker_walks_every_node_in_order() -> None:
    route = _l_route()
    tracker = RouteTracker(route)
    fixes = [tracker.update(p) for p in _dense(route)]
    idx = [f.index for f in fixes]
    assert idx[0] == 1 and idx[-1] == route.n - 1
    assert all(b - a in (0, 1) for a, b in itertools.pairwise(idx))
    assert set(idx) == set(range(1, route.n))
    prog = [f.progress for f in fixes]
    assert all(b >= a for a, b in itertools.pairwise(prog))
    assert prog[0] == 0.0 and prog[-1] == pytest.approx(1.0)
    assert fixes[-1].last and fixes[-1].distance == pytest.approx(0.0, abs=1e-9)


def test_the_fix_gives_the_next_node_in_the_body_frame_with_its_mode() -> None:
    route = _l_route()
    tracker = RouteTracker(route)
    fix = tracker.update((0.0, 0.0, math.pi / 2))  # at the start, facing north
    assert fix.index == 1 and not fix.last and fix.mode is Mode.WHEEL
    assert (fix.dx, fix.dy) == pytest.approx((0.0, -0.5), abs=1e-9)  # node 1 is on the right
    assert fix.dyaw == pytest.approx(-math.pi / 2)
    assert fix.distance == pytest.approx(0.5)
    ref = fix.node_ref()
    assert (ref.index, ref.mode, ref.last) == (1, Mode.WHEEL, False)
    for p in _dense(route)[:260]:  # up the north leg, past the walk node
        fix = tracker.update(p)
    assert fix.mode is Mode.WALK


def test_the_index_never_goes_back_and_a_far_jump_is_not_taken() -> None:
    route = _l_route()
    tracker = RouteTracker(route, TrackerConfig(window=3))
    tracker.update((2.0, 0.0, 0.0))  # on node 4: nodes 1..3 are passed
    assert tracker.index == 4
    tracker.update((0.0, 0.0, 0.0))  # odometry glitch back to the start
    assert tracker.index == 4
    tracker.update((4.0, 3.0, math.pi / 2))  # and to the goal: off the window's stretches
    assert tracker.index == 4
    tracker.update((3.5, 0.0, 0.0))  # on node 7: the window 4..6 is passed ...
    assert tracker.index == 4 + 3  # ... and no node beyond it was considered


def test_a_route_that_doubles_back_is_not_cut_short() -> None:
    out = [(0.5 * k, 0.0) for k in range(7)]
    back = [(3.0 - 0.5 * k, 0.6) for k in range(7)]
    route = _route(out + back)
    tracker = RouteTracker(route, TrackerConfig(window=6))
    for p in _dense(route)[:100]:  # 2 m along the outbound leg, heading east
        tracker.update(p)
    assert tracker.index == 5  # not a node of the leg back, 0.6 m to the side


def test_a_robot_steering_on_its_own_drifting_odometry_reaches_the_last_node() -> None:
    """Kinematic closed loop: the robot steers towards the next node as its odometry sees it;
    both the route's and the robot's odometry drift (the route was recorded with exact
    odometry here, the robot drifts at the default magnitudes)."""
    route = _l_route()
    for seed in range(5):
        odo = Odometry((0.0, 0.0, 0.0), OdometryConfig(), np.random.default_rng(seed))
        live = LiveRoute(RouteTracker(route), odo.pose)
        true = (0.0, 0.0, 0.0)
        for _ in range(2000):
            fix = live.locate()
            if fix.last and fix.distance < 0.1:
                break
            turn = math.atan2(fix.dy, fix.dx)
            v = 0.5 if abs(turn) < 0.7 else 0.0
            wz = max(min(2.5 * turn, 1.5), -1.5)
            x, y, yaw = true
            true = (x + v * 0.02 * math.cos(yaw), y + v * 0.02 * math.sin(yaw), yaw + wz * 0.02)
            odo.update(true, 0.02)
        assert fix.last and fix.distance < 0.1, seed
        assert fix.progress > 0.95
        assert math.dist(true[:2], (4.0, 3.0)) < 0.5  # the drift of one 7 m run


def test_live_route_start_node_and_corrector_hook() -> None:
    route = _l_route()

    class Skip:
        def propose(self, route: Route, index: int, rgb: U8) -> int | None:
            return index + 2

    tracker = RouteTracker(route, corrector=Skip())
    live = LiveRoute(tracker, lambda: (0.0, 0.0, 0.0))
    assert live.start_node().index == 1
    assert tracker.update((0.0, 0.0, 0.0), np.zeros((4, 4, 3), np.uint8)).index == 3  # taken


def test_bad_tracker_config_names_the_field() -> None:
    with pytest.raises(ConfigError, match="reach"):
        TrackerConfig(reach=0.0)
    with pytest.raises(ConfigError, match="window"):
        TrackerConfig(window=0)
    with pytest.raises(ConfigError, match="register_goal_every"):
        TrackerConfig(register_goal_every=-0.1)
    with pytest.raises(ConfigError, match="register_goal_turn"):
        TrackerConfig(register_goal_turn=math.nan)


def _scan_with_return_at(x: float, y: float, beams: int = 360, max_range: float = 8.0
                         ) -> tuple[np.ndarray, float]:
    """A scan (body frame) with one return, on the beam nearest the bearing of (x, y)."""
    ranges = np.full(beams, max_range, np.float32)
    beam = round(math.atan2(y, x) / (2 * math.pi) * beams) % beams
    ranges[beam] = math.hypot(x, y)
    return ranges, max_range


def test_reached_needs_the_way_on_in_sight_when_a_scan_is_given() -> None:
    """0.25 m short of node 2 (within reach): the tracker moves on to node 3 only when no
    return lies within sight_half_width of the straight line to node 3 — a doorway's jamb
    beside that line keeps node 2, the door's entry, as the target; within close_reach the
    node counts whatever the scan says; without a scan, or with the test off, reach alone."""
    route = _route([(0.5 * k, 0.0) for k in range(6)])
    cfg = TrackerConfig(register=None)
    pose = (0.75, 0.0, 0.0)  # 0.25 m before node 2 at (1.0, 0); node 3 is 0.75 m ahead
    jamb = _scan_with_return_at(0.5, 0.3)  # 0.3 m beside the line to node 3
    far = _scan_with_return_at(0.5, 0.6)  # outside the 0.35 m corridor
    behind = _scan_with_return_at(-0.5, 0.1)  # behind the robot
    assert cfg.sight_half_width == 0.35 and cfg.close_reach < 0.25 <= cfg.reach

    def index(scan: tuple[np.ndarray, float] | None, config: TrackerConfig = cfg,
              at: tuple[float, float, float] = pose) -> int:
        tracker = RouteTracker(route, config)
        tracker.index = 2
        return tracker.update(at, None, scan).index

    assert index(jamb) == 2
    assert index(far) == 3 and index(behind) == 3 and index(None) == 3
    assert index(jamb, TrackerConfig(register=None, sight_half_width=None)) == 3
    assert index(jamb, at=(0.9, 0.0, 0.0)) == 3  # 0.1 m from node 2: close_reach


def test_close_reach_may_not_exceed_reach() -> None:
    with pytest.raises(ConfigError, match="close_reach"):
        TrackerConfig(reach=0.2, close_reach=0.3)
    with pytest.raises(ConfigError, match="sight_half_width"):
        TrackerConfig(sight_half_width=0.0)
