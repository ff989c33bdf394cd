"""Node registration (`wavego.route.register`) and its use by the tracker: a node's depth
image and a live scan taken elsewhere in the same scene align to the true relative pose; a
match that the geometry cannot pin down is refused; the tracker moves the route onto a match
and then measures the goal's distance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.route import Route
from wavego.route.register import (
    RegisterConfig,
    register,
    scan_points,
    spread,
    support_spread,
    view_points,
)
from wavego.route.tracker import RouteTracker, relative
from wavego.sim.episodes import EpisodeSpec, make_suite
from wavego.teach.record import record_route

LIDAR_Z = 0.405  # body height 0.34 + the mount's 0.065 (wheel mode)


@pytest.fixture(scope="module")
def episode() -> EpisodeSpec:
    return make_suite("id", 4, 0)[3]


@pytest.fixture(scope="module")
def route(episode: EpisodeSpec) -> Route:
    return record_route(episode)


@pytest.fixture(scope="module")
def world(episode: EpisodeSpec):  # type: ignore[no-untyped-def]
    from wavego.sim.env import ImageNavEnv
    env = ImageNavEnv()
    env.reset(seed=0, options={"episode": episode})
    yield env.world
    env.close()


def _scan(world, pose: tuple[float, float, float]) -> np.ndarray:  # type: ignore[no-untyped-def]
    return world.lidar.scan(world.data, (pose[0], pose[1], LIDAR_Z), pose[2])


def test_view_points_lie_on_the_scan_from_the_same_pose(world, episode: EpisodeSpec
                                                        ) -> None:  # type: ignore[no-untyped-def]
    """The camera band back-projected through the mount lands on what the LiDAR sees from the
    same pose: the geometry (intrinsics, pitch, offset, z-depth) is right."""
    pose = episode.goal_image_pose
    pts = view_points(world.render_view(pose)[1])
    scan = scan_points(_scan(world, pose), world.lidar.max_range)
    assert len(pts) >= 30
    d = np.min(np.hypot(*(pts[:, None, :] - scan[None, :, :]).transpose(2, 0, 1)), axis=1)
    assert np.mean(d < 0.05) > 0.8, np.quantile(d, [0.5, 0.9])


@pytest.mark.parametrize("back,turn", [(2, 0.0), (2, -2.5), (3, 0.0), (3, 1.5)])
def test_register_recovers_the_node_pose_from_a_drifted_estimate(
        world, episode: EpisodeSpec, route: Route, back: int, turn: float) -> None:  # type: ignore[no-untyped-def]
    """The robot on the teach run's path 0.5 / 1.05 m before the goal, facing its way or
    turned; the odometry's estimate of the goal node 0.5 m and 0.1 rad off: registration
    lands within 5 cm. (From 1.5 m on, this goal's view is mostly occluded and the match is
    refused — measured, not asserted.)"""
    p = route.true_poses[-back]
    robot = (float(p[0]), float(p[1]), float(p[2]) + turn)
    true = relative(robot, episode.goal_image_pose)
    node = view_points(world.render_view(episode.goal_image_pose)[1])
    scan = scan_points(_scan(world, robot), world.lidar.max_range)
    estimate = (true[0] + 0.35, true[1] - 0.35, true[2] + 0.1)
    match = register(node, scan, estimate)
    assert match is not None
    assert math.hypot(match.dx - true[0], match.dy - true[1]) < 0.05
    assert abs(match.dyaw - true[2]) < 0.03
    assert match.inlier_share >= RegisterConfig().min_inlier_share


def _wall(x0: float, y0: float, x1: float, y1: float, step: float = 0.05) -> np.ndarray:
    n = max(2, int(math.hypot(x1 - x0, y1 - y0) / step))
    t = np.linspace(0.0, 1.0, n)
    return np.stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)], axis=1)


def test_a_corner_is_registered_a_corridor_is_refused() -> None:
    """Two walls meeting pin the pose down; two parallel walls leave the position along them
    free, and the match is refused (ambiguity), not guessed."""
    corner = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5), _wall(-1.0, 1.5, 1.0, 1.5)])
    dense = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5, 0.01), _wall(-1.0, 1.5, 1.0, 1.5, 0.01)])
    c, s = math.cos(0.05), math.sin(0.05)
    moved = dense @ np.array([[c, s], [-s, c]]) + np.array([0.2, -0.1])  # node -> robot
    # (point-to-point ICP is as fine as the scan's sampling: a scan as sparse as the node's
    # points lets a pose 2 cm / 0.02 rad off pair every point as well as the true one)
    match = register(corner, moved, (0.0, 0.0, 0.0))
    assert match is not None
    assert (match.dx, match.dy, match.dyaw) == pytest.approx((0.2, -0.1, 0.05), abs=0.01)

    corridor = np.concatenate([_wall(-3.0, -0.8, 3.0, -0.8), _wall(-3.0, 0.8, 3.0, 0.8)])
    assert register(corridor, corridor + np.array([0.3, 0.0]), (0.0, 0.0, 0.0)) is None


def test_too_little_structure_is_refused() -> None:
    few = _wall(1.0, 0.0, 1.0, 0.5)  # 10 points
    assert register(few, few, (0.0, 0.0, 0.0)) is None
    empty = scan_points(np.full(360, 8.0, np.float32), 8.0)
    assert empty.shape == (0, 2)
    corner = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5), _wall(-1.0, 1.5, 1.0, 1.5)])
    assert register(corner, empty, (0.0, 0.0, 0.0)) is None
    # a match further from the estimate than max_shift is refused
    assert register(corner, corner + np.array([1.0, 1.0]), (0.0, 0.0, 0.0),
                    RegisterConfig(search_xy=0.8, max_shift=0.5)) is None


@pytest.mark.parametrize("field,value", [("band_deg", 0.0), ("trim", 1.5), ("min_points", 0),
                                         ("search_yaw", -0.1), ("ambiguity_share", 1.0),
                                         ("max_shift", math.nan), ("alternative_grid", 1),
                                         ("movable_extent", 0.0), ("cluster_link", -1.0),
                                         ("weak_max_turn", -0.1)])
def test_config_errors_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        RegisterConfig(**{field: value})


def test_tracker_moves_a_drifted_route_onto_the_scan_and_measures_the_goal(
        world, episode: EpisodeSpec, route: Route) -> None:  # type: ignore[no-untyped-def]
    """A route whose odometry frame is off by 0.35 m and 3°: near the goal the tracker
    registers the goal node, the fix says ``registered`` and its distance is the true one
    within 5 cm (odometry alone: off by the drift)."""
    sx, sy, syaw = episode.start
    start = (sx, sy, syaw)
    truth = np.array([relative(start, tuple(p)) for p in route.true_poses])  # start frame
    c, s = math.cos(0.05), math.sin(0.05)
    drifted = truth.copy()
    drifted[:, 0] = c * truth[:, 0] - s * truth[:, 1] + 0.25
    drifted[:, 1] = s * truth[:, 0] + c * truth[:, 1] - 0.25
    drifted[:, 2] = truth[:, 2] + 0.05
    bad = dataclasses.replace(route, poses=drifted)
    tracker = RouteTracker(bad)
    gx, gy, _ = episode.goal_image_pose
    p = route.true_poses[-3]  # 1.05 m before the goal
    robot_world = (float(p[0]), float(p[1]), float(p[2]))
    odo = relative(start, robot_world)  # exact odometry: the drift is all in the route
    scan = (_scan(world, robot_world), world.lidar.max_range)
    true_d = math.dist(robot_world[:2], (gx, gy))
    fixes = [tracker.update(odo, None, scan) for _ in range(3)]
    assert not RouteTracker(bad).update(odo).registered  # no scan: odometry only
    fix = fixes[-1]
    assert fix.registered and not fix.last  # one node short of the goal, 1.05 m from it
    assert abs(fix.goal_distance - true_d) < 0.05
    assert tracker.matches >= 1 and tracker.attempts >= tracker.matches
    # the goal node where the scan says (odometry frame), against odometry alone
    assert math.dist(tracker.poses[-1, :2], truth[-1, :2]) < 0.05
    assert math.dist(bad.poses[-1, :2], truth[-1, :2]) > 0.25


def test_one_flat_wall_is_refused_and_an_alternative_start_escapes_a_wrong_estimate() -> None:
    """A view of a single wall pins nothing along it (refused by the spread check, whatever
    the inlier share); a search seeded only from an estimate 0.9 m off misses a corner that
    a second seed (the uncorrected odometry) finds."""
    wall = _wall(1.0, -1.5, 1.0, 1.5)
    dense_wall = _wall(1.0, -3.0, 1.0, 3.0, 0.01)
    assert register(wall, dense_wall, (0.0, 0.3, 0.0)) is None
    corner = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5), _wall(-1.0, 1.5, 1.0, 1.5)])
    dense = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5, 0.01), _wall(-1.0, 1.5, 1.0, 1.5, 0.01)])
    far = (0.9, -0.9, 0.0)
    assert register(corner, dense, far) is None
    found = register(corner, dense, far, alternatives=((0.1, 0.1, 0.0),))
    assert found is not None and math.hypot(found.dx, found.dy) < 0.02


def _box(cx: float, cy: float, half: float = 0.15) -> np.ndarray:
    return np.concatenate([_wall(cx - half, cy - half, cx + half, cy - half),
                           _wall(cx - half, cy + half, cx + half, cy + half),
                           _wall(cx - half, cy - half, cx - half, cy + half)])


def test_a_view_pinned_by_one_small_object_moves_no_further_than_ambiguity_m() -> None:
    """calib-0092's false goal match: a wall and one small object (a mover, seen by the teach
    run). Along the wall only the object pins the view, and where the object stands now it
    pulls the match 0.5 m off (as in closed loop): refused, a weak view's match further than
    `ambiguity_m` from the estimate; the object where it was and the estimate 0.15 m off:
    matched. A corner with the same object is not weak, a long return is structure, and
    ``movable_extent=None`` restores the old registration."""
    wall = _wall(1.2, -2.0, 1.2, 2.0)
    view = np.concatenate([wall, _box(0.5, -0.6)])
    now = np.concatenate([_wall(1.2, -3.0, 1.2, 3.0, 0.01), _box(0.5, -0.1)])  # moved 0.5 m
    assert spread(view) >= RegisterConfig().min_spread  # the spread test lets it through ...
    old = register(view, now, (0.0, 0.0, 0.0), RegisterConfig(movable_extent=None))
    assert old is not None and old.dy == pytest.approx(0.5, abs=0.05) and not old.weak
    assert support_spread(view) < RegisterConfig().min_spread  # ... without the object: a wall
    assert register(view, now, (0.0, 0.0, 0.0)) is None
    still = np.concatenate([_wall(1.2, -3.0, 1.2, 3.0, 0.01), _box(0.5, -0.6)])
    near = register(view, still, (0.0, 0.15, 0.0))
    assert near is not None and near.weak and math.hypot(near.dx, near.dy) < 0.02
    corner = np.concatenate([wall, _wall(-1.0, 2.0, 1.2, 2.0), _box(0.5, -0.6)])
    dense = np.concatenate([_wall(1.2, -3.0, 1.2, 2.0, 0.01), _wall(-1.0, 2.0, 1.2, 2.0, 0.01),
                            _box(0.5, -0.6)])
    assert support_spread(corner) >= RegisterConfig().min_spread
    found = register(corner, dense, (0.1, 0.1, 0.0))
    assert found is not None and math.hypot(found.dx, found.dy) < 0.02 and not found.weak
    long_return = np.concatenate([wall, _wall(0.0, -1.0, 0.0, 0.2)])  # 1.2 m > 0.8
    assert support_spread(long_return) == pytest.approx(spread(long_return))


def test_a_weak_view_turns_the_node_no_more_than_weak_max_turn() -> None:
    """calib-0185's false goal match turned the node 0.16 rad from the estimate, the right
    weak matches of 200 calib episodes <= 0.128 rad (docs/route.md): a weak view turned 0.2 rad
    from the estimate is refused under a 0.15 rad bound and matched without it; turned 0.08
    rad, or from an estimate already turned, it is matched; a corner is not bounded."""
    view = np.concatenate([_wall(1.2, -2.0, 1.2, 2.0), _box(0.5, -0.6)])
    dense = np.concatenate([_wall(1.2, -3.0, 1.2, 3.0, 0.01), _box(0.5, -0.6)])
    bound, free = RegisterConfig(weak_max_turn=0.15), RegisterConfig(weak_max_turn=None)

    def turned(pts: np.ndarray, a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return pts @ np.array([[c, s], [-s, c]])

    assert register(view, turned(dense, 0.2), (0.0, 0.0, 0.0), bound) is None
    loose = register(view, turned(dense, 0.2), (0.0, 0.0, 0.0), free)
    assert loose is not None and loose.weak and loose.dyaw == pytest.approx(0.2, abs=0.01)
    small = register(view, turned(dense, 0.08), (0.0, 0.0, 0.0), bound)
    assert small is not None and small.dyaw == pytest.approx(0.08, abs=0.01)
    ahead = register(view, turned(dense, 0.2), (0.0, 0.0, 0.2), bound)
    assert ahead is not None and ahead.dyaw == pytest.approx(0.2, abs=0.01)
    corner = np.concatenate([_wall(1.2, -2.0, 1.2, 2.0), _wall(-1.0, 2.0, 1.2, 2.0)])
    corner_dense = np.concatenate([_wall(1.2, -3.0, 1.2, 2.0, 0.01),
                                   _wall(-1.0, 2.0, 1.2, 2.0, 0.01)])
    fixed = register(corner, turned(corner_dense, 0.2), (0.0, 0.0, 0.0), bound)
    assert fixed is not None and not fixed.weak and fixed.dyaw == pytest.approx(0.2, abs=0.01)


def test_near_the_goal_a_robot_that_stands_still_is_not_registered_again(
        world, episode: EpisodeSpec, route: Route) -> None:  # type: ignore[no-untyped-def]
    """Near the goal a registration is due once the robot has moved `register_goal_every`
    or turned `register_goal_turn` since the last try, not at every update: standing still
    would only repeat the same answer (and was most of a deadlocked episode's wall time)."""
    start = tuple(episode.start)
    p = route.true_poses[-3]  # 1.05 m before the goal: near it
    robot_world = (float(p[0]), float(p[1]), float(p[2]))
    odo = relative(start, robot_world)
    scan = (_scan(world, robot_world), world.lidar.max_range)
    tracker = RouteTracker(route)
    tracker.update(odo, None, scan)  # far try (no fix yet): the first one always runs
    tracker.update(odo, None, scan)  # now near the goal: its first near try runs
    tries = tracker.attempts
    assert tries >= 2
    for _ in range(3):
        tracker.update(odo, None, scan)
    assert tracker.attempts == tries  # unmoved: no new try
    cfg = tracker.config
    nudged = (odo[0], odo[1], odo[2] + 0.9 * cfg.register_goal_turn)
    tracker.update(nudged, None, scan)
    assert tracker.attempts == tries
    turned = (odo[0], odo[1], odo[2] + 1.01 * cfg.register_goal_turn)
    tracker.update(turned, None, scan)
    assert tracker.attempts > tries
    tries = tracker.attempts
    c, s = math.cos(turned[2]), math.sin(turned[2])
    step = 1.01 * cfg.register_goal_every
    tracker.update((turned[0] + c * step, turned[1] + s * step, turned[2]), None, scan)
    assert tracker.attempts > tries


def test_an_alternative_seed_is_one_start_unless_its_grid_is_asked_for(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The estimate gets the 3 x 3 grid of starts; each alternative its own pose alone
    (`alternative_grid` False, the default) or the same grid (True)."""
    import wavego.route.register as reg_mod

    seen: list[list[tuple[float, float, float]]] = []
    real = reg_mod.icp_from

    def counting(src, dst, starts, *rest):  # type: ignore[no-untyped-def]
        seen.append(list(starts))
        return real(src, dst, starts, *rest)

    monkeypatch.setattr(reg_mod, "icp_from", counting)
    corner = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5), _wall(-1.0, 1.5, 1.0, 1.5)])
    dense = np.concatenate([_wall(1.0, -1.5, 1.0, 1.5, 0.01), _wall(-1.0, 1.5, 1.0, 1.5, 0.01)])
    alt = ((0.1, 0.1, 0.0),)
    one = register(corner, dense, (0.9, -0.9, 0.0), alternatives=alt)
    grid = register(corner, dense, (0.9, -0.9, 0.0), RegisterConfig(alternative_grid=True),
                    alternatives=alt)
    assert [len(s) for s in seen] == [10, 18]
    assert seen[0][:9] == seen[1][:9] and seen[0][9] == alt[0] == seen[1][9]
    assert one is not None and grid is not None
    assert math.hypot(one.dx, one.dy) < 0.02 and math.hypot(grid.dx, grid.dy) < 0.02
