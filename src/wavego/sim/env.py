"""`wavego/ImageNav-v0`: image-goal navigation for a wheel-legged robot, as a Gymnasium env.

One `step` is one 0.1 s command step (5 controller ticks of 20 ms, 4 physics steps each). The
action is a hybrid command: body-frame drive (vx, vy, wz), a body-height posture target, a
mode event (0 none, 1 wheel, 2 walk, 3 crouch) and a done flag. The low-level controller clips
the drive to the current mode's limits and zeroes masked channels; what it actually applied
is in ``info["applied_drive"]``. Out-of-space or non-finite actions raise `InvalidAction`.

Observations are the latest *delivered* sensor readings, each with its capture stamp, so the
agent sees latency exactly as configured. ``env.unwrapped.world`` is the privileged world for
the evaluator and the expert; an agent must not read it.

Reward: 1 on a successful done, else 0 (the benchmark scores episodes with `EpisodeMetrics`).

Every observation Box is bounded: images, depth and LiDAR by the sensors' ranges; the stamps
and the time by the longest episode (`TIME_BOUND_S`); proprioception by the robot: roll and
pitch in [-pi, pi], body height in (0, 2 x the tallest mode height], each velocity within
`SPEED_BOUND_FACTOR` x the largest command limit of its channel (a reading outside, which only
a physics blow-up produces, is clipped to the bound).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wavego.errors import InvalidAction, InvalidValue, ResetNeeded
from wavego.robot_spec import MODES, Mode
from wavego.sim.config import SimConfig
from wavego.sim.episode_limits import TIMEOUT_LIMIT_S
from wavego.sim.episodes import EpisodeSpec, make_suite
from wavego.sim.groundtruth import EpisodeMetrics, spl_term
from wavego.sim.scene import FAMILIES, generate_scene
from wavego.sim.world import World
from wavego.types import PROPRIO_FIELDS, Proprio

MODE_EVENTS: tuple[Mode | None, ...] = (None, *MODES)
ODOMETRY_STREAM = 0x0D0  # key of the odometry generator, derived from the world's seed
SPEED_BOUND_FACTOR = 4.0  # proprio velocity bound: this x the largest command limit
TIME_BOUND_S = TIMEOUT_LIMIT_S + 1.0  # the sensor warm-up and the last step fit in the 1 s


def _drive_box(cfg: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    lims = cfg.controller.robot.limits.values()
    lo = np.array([min(lim.bounds()[i][0] for lim in lims) for i in range(3)], np.float32)
    hi = np.array([max(lim.bounds()[i][1] for lim in lims) for i in range(3)], np.float32)
    return lo, hi


def _height_box(cfg: SimConfig) -> tuple[float, float]:
    lims = cfg.controller.robot.limits.values()
    return min(lim.height[0] for lim in lims), max(lim.height[1] for lim in lims)


def proprio_box(cfg: SimConfig) -> spaces.Box:
    """Bounds of the proprio vector, in `PROPRIO_FIELDS` order (vx vy wz body_height roll
    pitch), derived from the robot's limits."""
    lo, hi = _drive_box(cfg)
    speed = SPEED_BOUND_FACTOR * np.maximum(np.abs(lo), np.abs(hi))
    tallest = 2.0 * _height_box(cfg)[1]
    low = np.array([*(-speed), 0.0, -math.pi, -math.pi], np.float32)
    high = np.array([*speed, tallest, math.pi, math.pi], np.float32)
    return spaces.Box(low, high, (len(PROPRIO_FIELDS),), np.float32)


class ImageNavEnv(gym.Env[dict[str, Any], dict[str, Any]]):
    """Image-goal navigation over a fixed list of episodes (or one suite drawn on the fly)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012  (gym API)

    def __init__(self, episodes: Sequence[EpisodeSpec] | None = None, suite: str = "id",
                 config: SimConfig | None = None, render_mode: str | None = None) -> None:
        self.cfg = config or SimConfig()
        if render_mode not in (None, "rgb_array"):
            raise InvalidValue("render_mode", render_mode, "supported: None, 'rgb_array'")
        self.render_mode = render_mode
        self._episodes = list(episodes) if episodes is not None else None
        self._suite = suite
        sc = self.cfg.sensors
        h, w = sc.camera_height, sc.camera_width
        image = spaces.Box(0, 255, (h, w, 3), np.uint8)
        pbox = proprio_box(self.cfg)
        self._proprio_low, self._proprio_high = pbox.low, pbox.high
        self.observation_space = spaces.Dict({
            "rgb": image,
            "depth": spaces.Box(0.0, sc.camera_max_depth, (h, w), np.float32),
            "lidar": spaces.Box(0.0, sc.lidar_max_range, (sc.lidar_beams,), np.float32),
            "goal_rgb": image,
            "proprio": pbox,
            "mode": spaces.Discrete(len(MODES)),
            "transition": spaces.Discrete(2),
            "stamps": spaces.Box(0.0, TIME_BOUND_S, (3,), np.float64),  # rgbd, lidar, proprio
            "time": spaces.Box(0.0, TIME_BOUND_S, (1,), np.float64),
        })
        lo, hi = _drive_box(self.cfg)
        hlo, hhi = _height_box(self.cfg)
        self._action_spaces: dict[str, spaces.Box] = {
            "drive": spaces.Box(lo, hi, (3,), np.float32),
            "posture": spaces.Box(hlo, hhi, (1,), np.float32),
        }
        self.action_space = spaces.Dict({
            **self._action_spaces,
            "mode_event": spaces.Discrete(len(MODE_EVENTS)),
            "done": spaces.Discrete(2),
        })
        self.world: World | None = None
        self.episode: EpisodeSpec | None = None
        self._goal_rgb = np.zeros((h, w, 3), np.uint8)
        self._finished = False

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        opts = options or {}
        ep = self._pick_episode(opts)
        self.episode = ep
        scene = generate_scene(FAMILIES[ep.family], ep.scene_seed)
        world_seed = int(self.np_random.integers(2**63))
        world_rng = np.random.default_rng(world_seed)
        # odometry draws from its own stream, so every other stream is what it was before
        odometry_rng = np.random.default_rng([world_seed, ODOMETRY_STREAM])
        self.world = World(scene, ep.start, ep.obstacles, self.cfg, world_rng, ep.start_mode,
                           odometry_rng=odometry_rng)
        self._goal_rgb = self.world.render_view(ep.goal_image_pose)[0]
        # sensor warm-up, in whole command steps: every channel has delivered once
        while True:
            for _ in range(self.cfg.ticks_per_command):
                self.world.tick((0.0, 0.0, 0.0))
            if None not in self._readings():
                break
        self._finished = False
        return self._obs(), self._info(None)

    def step(self, action: Mapping[str, Any]) -> tuple[dict[str, Any], float, bool, bool,
                                                        dict[str, Any]]:
        world, ep = self.world, self.episode
        if world is None or ep is None or self._finished:
            raise ResetNeeded("call reset() before step() (and after an episode ends)")
        drive, posture, mode_event, done = self._parse(action)
        if done:
            world.tally.done_t = world.time
            world.tally.done_dist = math.dist(world.pose()[:2], ep.goal)
            world.tally.done_mode = world.mode
            self._finished = True
            metrics = self.metrics()
            info = self._info(None)
            info["metrics"] = metrics.as_dict()
            return self._obs(), float(metrics.success), True, False, info
        applied = world.tick(drive, posture, mode_event)
        for _ in range(self.cfg.ticks_per_command - 1):
            world.tick(drive, posture, None)
        truncated = world.time >= ep.timeout_s - 1e-9
        info = self._info(applied.drive if applied is not None else None)
        if truncated:
            self._finished = True
            info["metrics"] = self.metrics().as_dict()
        return self._obs(), 0.0, False, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.world is None:
            return None
        reading = self.world.snapshot().rgbd
        return None if reading is None else np.asarray(reading.payload[0])

    # ------------------------------------------------------------------ evaluation
    def metrics(self) -> EpisodeMetrics:
        """Ground-truth metrics of the current episode so far (final once it ended)."""
        world, ep = self.world, self.episode
        if world is None or ep is None:
            raise ResetNeeded("no episode: call reset() first")
        t = world.tally
        success = (t.done_t is not None and t.done_t <= ep.timeout_s
                   and t.done_dist is not None and t.done_dist <= ep.goal_radius
                   and (ep.terminal_mode is None or t.done_mode == ep.terminal_mode))
        end = t.done_t if t.done_t is not None else world.time
        return EpisodeMetrics(
            success=success, spl=spl_term(success, ep.l_star, t.path_length),
            path_length=t.path_length, l_star=ep.l_star, collisions=t.collisions,
            completion_time=end, timed_out=t.done_t is None and world.time >= ep.timeout_s,
            deadlock=t.deadlock, head_strikes=t.head_strikes,
            transitions_dispatched=t.transitions_dispatched,
            transitions_failed=t.transitions_failed,
            transitions_rejected=t.transitions_rejected,
            final_goal_distance=math.dist(world.pose()[:2], ep.goal))

    # ------------------------------------------------------------------ helpers
    def _pick_episode(self, opts: Mapping[str, Any]) -> EpisodeSpec:
        if "episode" in opts:
            ep = opts["episode"]
            if not isinstance(ep, EpisodeSpec):
                raise InvalidValue("options.episode", type(ep).__name__, "must be EpisodeSpec")
            return ep
        if self._episodes is None:
            seed = int(self.np_random.integers(2**31))
            return make_suite(self._suite, 1, seed)[0]
        if "episode_index" in opts:
            idx = opts["episode_index"]
            if not (isinstance(idx, int) and 0 <= idx < len(self._episodes)):
                raise InvalidValue("options.episode_index", idx,
                                   f"must be an int in [0, {len(self._episodes)})")
            return self._episodes[idx]
        return self._episodes[int(self.np_random.integers(len(self._episodes)))]

    def _parse(self, action: Mapping[str, Any]) -> tuple[tuple[float, float, float], float,
                                                        Mode | None, bool]:
        if not isinstance(action, Mapping):
            raise InvalidAction("action", type(action).__name__, "must be a dict")
        missing = [k for k in ("drive", "posture", "mode_event", "done") if k not in action]
        if missing:
            raise InvalidAction(missing[0], None, "missing from the action")
        sp = self._action_spaces
        drive = self._box("drive", action["drive"], sp["drive"])
        posture = self._box("posture", action["posture"], sp["posture"])
        event = self._discrete("mode_event", action["mode_event"], len(MODE_EVENTS))
        done = self._discrete("done", action["done"], 2)
        return ((float(drive[0]), float(drive[1]), float(drive[2])), float(posture[0]),
                MODE_EVENTS[event], bool(done))

    @staticmethod
    def _box(name: str, value: Any, space: spaces.Box) -> np.ndarray:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidAction(name, value, "not numeric") from exc
        if arr.shape != space.shape:
            raise InvalidAction(name, value, f"shape {arr.shape} != {space.shape}")
        if not np.all(np.isfinite(arr)):
            raise InvalidAction(name, value, "not finite")
        tol = 1e-6
        if np.any(arr < space.low - tol) or np.any(arr > space.high + tol):
            raise InvalidAction(name, value,
                                f"outside [{space.low.tolist()}, {space.high.tolist()}]")
        return arr

    @staticmethod
    def _discrete(name: str, value: Any, n: int) -> int:
        if isinstance(value, bool | np.bool_):
            value = int(value)
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value.item()
        if not isinstance(value, int | np.integer) or not 0 <= int(value) < n:
            raise InvalidAction(name, value, f"must be an integer in [0, {n})")
        return int(value)

    def _world(self) -> World:
        if self.world is None:
            raise ResetNeeded("no episode: call reset() first")
        return self.world

    def _readings(self) -> tuple[Any, Any, Any]:
        snap = self._world().snapshot()
        return snap.rgbd, snap.lidar, snap.proprio

    def _obs(self) -> dict[str, Any]:
        rgbd, lidar, prop = self._readings()
        p: Proprio = prop.payload
        return {
            # copies: a reading stays current over several steps, and users keep what we return
            "rgb": rgbd.payload[0].copy(), "depth": rgbd.payload[1].copy(),
            "lidar": lidar.payload.copy(), "goal_rgb": self._goal_rgb.copy(),
            "proprio": np.clip(p.vector(), self._proprio_low, self._proprio_high),
            "mode": p.mode.index, "transition": int(p.transition_active),
            "stamps": np.array([rgbd.stamp, lidar.stamp, prop.stamp], np.float64),
            "time": np.array([self._world().time], np.float64),
        }

    def _info(self, applied: tuple[float, float, float] | None) -> dict[str, Any]:
        w = self._world()
        return {"t": w.time, "mode": str(w.mode), "collisions": w.tally.collisions,
                "path_length": w.tally.path_length,
                "applied_drive": None if applied is None else list(applied)}
