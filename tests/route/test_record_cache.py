"""Route recording and its cache: deterministic from the episode, cached, self-healing, and
working for episode files and suite seeds made before route memory."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import save

from wavego._atomic import sha256_file
from wavego.errors import RouteRecordingFailed
from wavego.robot_spec import Mode
from wavego.route import Route, RouteConfig
from wavego.sim.episodes import EpisodeSpec, make_suite, read_episodes, write_episodes
from wavego.teach.cache import RouteCache, RouteCacheWarning, route_key
from wavego.teach.record import record_route, route_seed


@pytest.fixture(scope="module")
def episode() -> EpisodeSpec:
    return make_suite("id", 4, 0)[3]  # the shortest of the first four (l* 3.5 m)


@pytest.fixture(scope="module")
def route(episode: EpisodeSpec) -> Route:
    return record_route(episode)


def test_route_has_spaced_nodes_a_start_and_the_goal_image(episode: EpisodeSpec,
                                                           route: Route) -> None:
    from wavego.sim.env import ImageNavEnv
    assert route.n >= 4
    assert route.poses[0].tolist() == [0.0, 0.0, 0.0]  # the odometry frame starts at the start
    assert route.true_poses[0].tolist() == pytest.approx(list(episode.start), abs=1e-9)
    gaps = np.hypot(*np.diff(route.poses[:-1, :2], axis=0).T)
    assert gaps.max() < 0.5 + 0.15  # a frame every ~0.1 m of a 1 m/s drive
    assert route.rgb.dtype == np.uint8 and route.rgb.shape[1:] == (64, 64, 3)
    assert route.depth.dtype == np.float32 and route.depth.shape[1:] == (64, 64)
    env = ImageNavEnv()
    obs, _ = env.reset(seed=0, options={"episode": episode})
    assert np.array_equal(route.rgb[-1], obs["goal_rgb"])  # the last node is the goal image
    assert route.true_poses[-1].tolist() == pytest.approx(list(episode.goal_image_pose))
    assert route.modes[-1] is (episode.terminal_mode or route.modes[-2])
    assert math.dist(route.poses[-1, :2], route.poses[0, :2]) > 1.0
    assert not route.rgb.flags.writeable and not route.poses.flags.writeable


def test_recording_is_deterministic(episode: EpisodeSpec, route: Route) -> None:
    assert record_route(episode).same_as(route)
    assert route_seed(episode) == route_seed(dataclasses.replace(episode))


def test_route_ignores_id_suite_and_movers(episode: EpisodeSpec) -> None:
    other = dataclasses.replace(episode, id="dynamic_ood-0003", suite="dynamic_ood",
                                obstacles=())
    assert route_seed(other) == route_seed(episode)
    assert route_key(other) == route_key(episode)
    assert route_key(episode, RouteConfig(spacing=0.7)) != route_key(episode)


def test_cache_hit_returns_identical_arrays(tmp_path: Path, episode: EpisodeSpec,
                                            route: Route) -> None:
    cache = RouteCache(tmp_path)
    first = cache.get(episode)
    assert first.same_as(route) and cache.recorded == 1
    second = RouteCache(tmp_path).get(episode)
    assert second.same_as(route)
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".json", ".safetensors"]


@pytest.mark.parametrize("damage", ["truncate_arrays", "garble_json", "drop_arrays", "wrong_key",
                                    "wrong_shape"])
def test_corrupt_cache_is_reported_and_recorded_again(tmp_path: Path, episode: EpisodeSpec,
                                                      route: Route, damage: str) -> None:
    cache = RouteCache(tmp_path)
    key = cache.key(episode)
    cache.store(key, route)
    arrays, side = cache.paths(key)
    if damage == "truncate_arrays":
        arrays.write_bytes(arrays.read_bytes()[: arrays.stat().st_size // 2])
    elif damage == "garble_json":
        side.write_text('{"format": 1, "key"')
    elif damage == "drop_arrays":
        arrays.unlink()
    elif damage == "wrong_key":
        meta = json.loads(side.read_text())
        side.write_text(json.dumps({**meta, "key": "0" * 64}))
    else:  # a well-formed file whose hash matches, holding arrays that do not fit
        arrays.write_bytes(save({**{k: v.copy() for k, v in route.arrays().items()},
                                 "poses": np.zeros((route.n, 2))}))
        meta = json.loads(side.read_text())
        side.write_text(json.dumps({**meta, "arrays_sha256": sha256_file(arrays)}))
    with pytest.warns(RouteCacheWarning, match=side.name):
        again = cache.get(episode)
    assert again.same_as(route) and cache.recorded == 1
    assert RouteCache(tmp_path).load(episode) is not None  # healed on disk


def test_episode_file_from_before_routes_and_a_new_seed_work(tmp_path: Path) -> None:
    path = tmp_path / "old.jsonl"
    write_episodes(path, make_suite("id", 1, 424242))  # a seed never used before
    (ep,) = read_episodes(path)
    assert "route" not in path.read_text()
    r = RouteCache(tmp_path / "routes").get(ep)
    assert r.episode_id == ep.id and r.n >= 2


def test_unreachable_goal_raises_a_typed_error_naming_the_episode(
        episode: EpisodeSpec) -> None:
    # 2 s is too short for any attempt to reach a goal 3.5 m away
    bad = dataclasses.replace(episode, id="id-bad")
    with pytest.raises(RouteRecordingFailed, match="id-bad") as info:
        record_route(bad, RouteConfig(attempts=1, timeout_s=2.0))
    assert info.value.episode_id == "id-bad"


def test_node_modes_are_the_modes_the_way_needs(episode: EpisodeSpec, route: Route) -> None:
    assert route.modes[0] is episode.start_mode
    assert set(route.modes[:-1]) <= set(episode.ref_modes)
    assert route.modes[-1] in (*episode.ref_modes, Mode.CROUCH)
