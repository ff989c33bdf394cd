"""The Gymnasium contract of `wavego/ImageNav-v0` and its bad-input behaviour."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import wavego.sim  # noqa: F401  (registers the env)
from wavego.errors import InvalidAction, ResetNeeded
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec, make_suite


@pytest.fixture(scope="module")
def episodes() -> list[EpisodeSpec]:
    return make_suite("id", 3, 0)


def _action(drive: tuple[float, float, float] = (0.5, 0.0, 0.2), event: int = 0,
            done: int = 0) -> dict[str, object]:
    return {"drive": np.asarray(drive, np.float32), "posture": np.array([0.34], np.float32),
            "mode_event": event, "done": done}


def test_check_env_passes(episodes: list[EpisodeSpec]) -> None:
    check_env(ImageNavEnv(episodes), skip_render_check=True)


def test_registered_id_makes_the_env(episodes: list[EpisodeSpec]) -> None:
    env = gym.make("wavego/ImageNav-v0", episodes=episodes)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    env.close()


def test_same_seed_gives_identical_observations_and_infos(episodes: list[EpisodeSpec]) -> None:
    rng = np.random.default_rng(3)
    actions = [_action((float(rng.uniform(0, 1)), 0.0, float(rng.uniform(-1, 1))))
               for _ in range(25)]
    runs = []
    for _ in range(2):
        env = ImageNavEnv(episodes)
        obs, info = env.reset(seed=7)
        trace = [(obs, info)]
        for a in actions:
            obs, _, _, _, info = env.step(a)
            trace.append((obs, info))
        runs.append(trace)
    for (o1, i1), (o2, i2) in zip(*runs, strict=True):
        assert i1 == i2
        for key in o1:
            np.testing.assert_array_equal(o1[key], o2[key])


def test_step_is_one_command_step_and_stamps_age_as_configured(
        episodes: list[EpisodeSpec]) -> None:
    env = ImageNavEnv(episodes)
    obs, _ = env.reset(seed=0)
    t0 = float(obs["time"][0])
    obs, *_ = env.step(_action())
    assert float(obs["time"][0]) - t0 == pytest.approx(0.1)
    rgbd_stamp, lidar_stamp, proprio_stamp = obs["stamps"]
    now = float(obs["time"][0])
    assert now - rgbd_stamp == pytest.approx(0.1)  # 10 Hz, 50 ms latency: captured one step ago
    assert now - lidar_stamp == pytest.approx(0.05)  # 20 Hz, 20 ms latency
    assert now - proprio_stamp == pytest.approx(0.0)


@pytest.mark.parametrize(("field", "value"), [
    ("drive", [np.nan, 0.0, 0.0]),
    ("drive", [0.0, 0.0]),
    ("drive", [9.0, 0.0, 0.0]),
    ("posture", [np.inf]),
    ("mode_event", 7),
    ("done", 2),
])
def test_bad_actions_raise_invalid_action_naming_the_field(
        episodes: list[EpisodeSpec], field: str, value: object) -> None:
    env = ImageNavEnv(episodes)
    env.reset(seed=0)
    action = _action()
    action[field] = value
    with pytest.raises(InvalidAction) as err:
        env.step(action)
    assert err.value.field == field
    assert field in str(err.value)


def test_step_before_reset_raises_reset_needed(episodes: list[EpisodeSpec]) -> None:
    with pytest.raises(ResetNeeded):
        ImageNavEnv(episodes).step(_action())


def test_done_ends_the_episode_and_a_further_step_needs_reset(
        episodes: list[EpisodeSpec]) -> None:
    env = ImageNavEnv(episodes)
    env.reset(seed=0, options={"episode_index": 0})
    _, reward, terminated, truncated, info = env.step(_action(done=1))
    assert terminated and not truncated and reward == 0.0
    assert info["metrics"]["success"] is False  # declared done at the start, far from the goal
    with pytest.raises(ResetNeeded):
        env.step(_action())


def test_wheel_mode_masks_lateral_drive(episodes: list[EpisodeSpec]) -> None:
    env = ImageNavEnv(episodes)
    env.reset(seed=0)
    _, _, _, _, info = env.step(_action((0.2, 0.3, 0.0)))
    assert info["applied_drive"] == [pytest.approx(0.2), 0.0, 0.0]
