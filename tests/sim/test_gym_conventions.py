"""Gymnasium conventions: registration from a fresh interpreter, a finite time limit, bounded
spaces, ``check_env`` without warnings, and the flat-Box env for standard RL libraries."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import wavego.sim
from wavego.errors import ConfigError, InvalidAction
from wavego.sim.config import SimConfig
from wavego.sim.env import ImageNavEnv
from wavego.sim.episode_limits import TIMEOUT_LIMIT_S
from wavego.sim.episodes import EpisodeSpec, make_suite
from wavego.sim.wrappers import FlatAction, FlatActionMap, ImageNavFlatEnv

FRESH = """
import sys
import gymnasium as gym
env = gym.make({id!r})
obs, _ = env.reset(seed=0)
assert env.observation_space.contains(obs)
print(type(env.unwrapped).__name__, env.spec.max_episode_steps)
"""


@pytest.fixture(scope="module")
def episodes() -> list[EpisodeSpec]:
    return make_suite("id", 2, 0)


@pytest.mark.parametrize(("env_id", "cls"), [("wavego:wavego/ImageNav-v0", "ImageNavEnv"),
                                             ("wavego:wavego/ImageNavFlat-v0", "ImageNavFlatEnv")])
def test_make_in_a_fresh_interpreter(env_id: str, cls: str) -> None:
    out = subprocess.run([sys.executable, "-c", FRESH.format(id=env_id)], capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    assert out == [cls, str(wavego.sim.MAX_EPISODE_STEPS)]


def test_registration_loads_gymnasium_only() -> None:
    code = ("import sys, gymnasium as gym, wavego\n"
            "assert 'wavego/ImageNav-v0' in gym.registry and 'wavego/ImageNavFlat-v0' in "
            "gym.registry\n"
            "print(sorted(m for m in ('mujoco', 'torch', 'wavego.sim.env') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == "[]"


def test_time_limit_is_finite_and_never_binds_before_the_episode_timeout() -> None:
    assert SimConfig().command_s == wavego.sim.COMMAND_S
    spec = gym.spec(wavego.sim.ENV_ID)
    assert spec.max_episode_steps == wavego.sim.MAX_EPISODE_STEPS
    assert math.isfinite(spec.max_episode_steps)
    assert spec.max_episode_steps * SimConfig().command_s >= TIMEOUT_LIMIT_S - 1e-9


def _warnings_of(env: gym.Env[object, object]) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    return [str(w.message) for w in caught]


def test_native_env_observations_are_bounded(episodes: list[EpisodeSpec]) -> None:
    env = ImageNavEnv(episodes)
    for space in env.observation_space.spaces.values():
        if isinstance(space, gym.spaces.Box):
            assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    found = _warnings_of(env)
    # what is left is the SB3 recommendation for the SI-unit drive and posture boxes
    assert found and all("symmetric and normalized" in w for w in found), found


def test_flat_env_passes_check_env_without_warnings(episodes: list[EpisodeSpec]) -> None:
    env = gym.make(wavego.sim.FLAT_ENV_ID, episodes=episodes)
    assert _warnings_of(env.unwrapped) == []


def test_flat_env_passes_stable_baselines3_check_env(episodes: list[EpisodeSpec]) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(ImageNavFlatEnv(episodes), warn=True)
    assert [str(w.message) for w in caught] == []


def test_flat_action_maps_onto_the_native_boxes(episodes: list[EpisodeSpec]) -> None:
    native = ImageNavEnv(episodes).action_space
    amap = FlatActionMap(native)
    lo = amap([-1, -1, -1, -1, -1, -1])
    hi = amap([1, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(lo["drive"], native["drive"].low)
    np.testing.assert_allclose(hi["posture"], native["posture"].high)
    assert (lo["mode_event"], lo["done"], hi["mode_event"], hi["done"]) == (0, 0, 3, 1)
    mid = amap([0, 0, 0, 0, -0.1, 0.5])
    np.testing.assert_allclose(mid["drive"], (native["drive"].low + native["drive"].high) / 2,
                               atol=1e-6)
    assert (mid["mode_event"], mid["done"]) == (1, 0)  # bin [-0.5, 0); 0.5 is not above 0.5
    assert native.contains(mid)


@pytest.mark.parametrize(("action", "field"), [([0, 0, 0, 0, 0, 1.5], "done"),
                                               ([0, float("nan"), 0, 0, 0, 0], "vy"),
                                               ([0, 0, 0], "action")])
def test_flat_action_refuses_bad_input(episodes: list[EpisodeSpec], action: list[float],
                                       field: str) -> None:
    env = FlatAction(ImageNavEnv(episodes))
    env.reset(seed=0)
    with pytest.raises(InvalidAction) as err:
        env.step(np.asarray(action, np.float32))
    assert field in str(err.value)


def test_flat_done_threshold_is_checked(episodes: list[EpisodeSpec]) -> None:
    with pytest.raises(ConfigError, match="done_threshold"):
        ImageNavFlatEnv(episodes, done_threshold=1.0)


def test_flat_env_is_the_native_env_with_an_image_depth(episodes: list[EpisodeSpec]) -> None:
    native, flat = ImageNavEnv(episodes), ImageNavFlatEnv(episodes)
    a, _ = native.reset(seed=4, options={"episode_index": 1})
    b, _ = flat.reset(seed=4, options={"episode_index": 1})
    step = np.array([0.2, 0.0, 0.1, 0.0, -1.0, -1.0], np.float32)
    for _ in range(3):
        a, *_ = native.step(FlatActionMap(native.action_space)(step))
        b, *_ = flat.step(step)
    np.testing.assert_array_equal(a["rgb"], b["rgb"])
    scale = 255.0 / native.cfg.sensors.camera_max_depth
    assert b["depth"].shape == (*a["depth"].shape, 1) and b["depth"].dtype == np.uint8
    np.testing.assert_array_equal(b["depth"][..., 0],
                                  np.rint(np.clip(a["depth"] * scale, 0, 255)).astype(np.uint8))


def test_stable_baselines3_ppo_trains_on_the_flat_env(episodes: list[EpisodeSpec],
                                                      tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    import torch

    # without a folder, SB3's logger makes an empty SB3-<date> folder in the system temp
    # folder on every run
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))

    torch.set_num_threads(1)
    model = sb3.PPO("MultiInputPolicy", ImageNavFlatEnv(episodes), n_steps=16, batch_size=8,
                    n_epochs=1, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(32)
    assert model.num_timesteps == 32
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(),
                                                      strict=True))
