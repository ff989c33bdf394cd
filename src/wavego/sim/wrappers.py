"""The hybrid env for standard RL libraries: one normalised Box action, image-shaped depth.

    env = gymnasium.make("wavego:wavego/ImageNavFlat-v0")   # ImageNavFlatEnv, raw
    env = FlatAction(ImageNavEnv(episodes))                  # the action part as a wrapper
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The action is ``Box(-1, 1, (6,), float32)``: ``[vx, vy, wz, posture, mode_event, done]``.
The first four map affinely onto the native drive and posture boxes (-1 the low end, +1 the
high end, in SI units); ``mode_event`` splits [-1, 1] into four equal bins (none, wheel,
walk, crouch: ``MODE_EVENTS`` order); ``done`` is raised when the value exceeds
``done_threshold`` (default 0.5, so a uniform random action says done a quarter of the time).
Out-of-space or non-finite actions raise `InvalidAction`, naming the channel.

`ImageNavFlatEnv` (the registered `wavego/ImageNavFlat-v0`) is the same env with that action
and one observation change: ``depth`` is an ``(H, W, 1)`` uint8 image, metres x 255 /
``camera_max_depth`` rounded (Stable-Baselines3's ``MultiInputPolicy`` runs a CNN on uint8
images; a 2-D float depth is neither an image nor a vector to it). It is a subclass, not a
wrapper, so Gymnasium's and SB3's ``check_env`` see a raw env and pass without warnings.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wavego.errors import ConfigError, InvalidAction
from wavego.sim.env import MODE_EVENTS, ImageNavEnv

CHANNELS: tuple[str, ...] = ("vx", "vy", "wz", "posture", "mode_event", "done")
FLAT_BOX = spaces.Box(-1.0, 1.0, (len(CHANNELS),), np.float32)


class FlatActionMap:
    """The map from the flat ``[-1, 1]^6`` action to the native hybrid Dict action."""

    def __init__(self, native: spaces.Space[Any], done_threshold: float = 0.5) -> None:
        if not (math.isfinite(done_threshold) and -1.0 < done_threshold < 1.0):
            raise ConfigError("done_threshold", done_threshold, "must lie in (-1, 1)")
        if not isinstance(native, spaces.Dict) or not {"drive", "posture"} <= set(native):
            raise ConfigError("env.action_space", native, "needs ImageNavEnv's Dict action")
        drive, posture = native["drive"], native["posture"]
        if not (isinstance(drive, spaces.Box) and isinstance(posture, spaces.Box)):
            raise ConfigError("env.action_space", native, "drive and posture must be Boxes")
        self.low = np.concatenate([drive.low, posture.low]).astype(np.float64)
        self.high = np.concatenate([drive.high, posture.high]).astype(np.float64)
        self.done_threshold = float(done_threshold)

    def __call__(self, action: Any) -> dict[str, Any]:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidAction("action", action, "not numeric") from exc
        if a.shape != FLAT_BOX.shape:
            raise InvalidAction("action", action, f"shape {a.shape} != {FLAT_BOX.shape}")
        for name, v in zip(CHANNELS, a, strict=True):
            if not (math.isfinite(v) and -1.0 - 1e-6 <= v <= 1.0 + 1e-6):
                raise InvalidAction(name, float(v), "must be finite and lie in [-1, 1]")
        u = np.clip(a, -1.0, 1.0)
        si = self.low + (u[:4] + 1.0) * 0.5 * (self.high - self.low)  # (4,)
        si = np.clip(si, self.low, self.high)  # rounding never leaves the native box
        n = len(MODE_EVENTS)
        event = min(n - 1, int((u[4] + 1.0) * 0.5 * n))
        return {"drive": si[:3].astype(np.float32), "posture": si[3:].astype(np.float32),
                "mode_event": event, "done": int(u[5] > self.done_threshold)}


class FlatAction(gym.ActionWrapper[dict[str, Any], np.ndarray, dict[str, Any]]):
    """The native hybrid action of an `ImageNavEnv` from the flat Box (`FlatActionMap`)."""

    def __init__(self, env: gym.Env[dict[str, Any], dict[str, Any]],
                 done_threshold: float = 0.5) -> None:
        super().__init__(env)
        self._map = FlatActionMap(env.action_space, done_threshold)
        self.action_space = FLAT_BOX

    def action(self, action: np.ndarray) -> dict[str, Any]:
        return self._map(action)


class ImageNavFlatEnv(ImageNavEnv):
    """`wavego/ImageNavFlat-v0`: the flat Box action and a uint8 ``(H, W, 1)`` depth."""

    def __init__(self, *args: Any, done_threshold: float = 0.5, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._map = FlatActionMap(self.action_space, done_threshold)
        sc = self.cfg.sensors
        self._depth_scale = 255.0 / sc.camera_max_depth
        native = self.observation_space
        if not isinstance(native, spaces.Dict):
            raise ConfigError("observation_space", native, "ImageNavEnv's must be a Dict")
        self.observation_space = spaces.Dict({
            **native.spaces,
            "depth": spaces.Box(0, 255, (sc.camera_height, sc.camera_width, 1), np.uint8),
        })
        self.action_space = FLAT_BOX  # type: ignore[assignment]

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        return self._depth_image(obs), info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(self._map(action))
        return self._depth_image(obs), reward, terminated, truncated, info

    def _depth_image(self, obs: dict[str, Any]) -> dict[str, Any]:
        d = np.rint(np.clip(obs["depth"] * self._depth_scale, 0.0, 255.0)).astype(np.uint8)
        return {**obs, "depth": d[..., None]}  # (H, W, 1)
