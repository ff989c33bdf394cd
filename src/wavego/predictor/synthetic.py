"""Synthetic, correctly shaped `Batch`es and `PredictionContext`s for tests and benchmarks.

The content is random but has a little structure (frames drift smoothly, actions are
smooth, the mode is constant per sample) so that a model can fit it. It is never training
data for a reported figure.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from wavego.executor.protocols import PredictionContext
from wavego.predictor.batch import (
    ACTION_DIM,
    DISP_DIM,
    HISTORY,
    LANG_LEN,
    NODE_ABSENT,
    NODE_DIM,
    PROPRIO_DIM,
    TASK_DIM,
    Batch,
    encode_node,
)
from wavego.robot_spec import MODES, Mode
from wavego.types import HORIZON, NodeRef, Observation, Proprio, Subgoal, TaskState


def synthetic_batch(rng: np.random.Generator, b: int, side: int = 64, beams: int = 360,
                    episode_offset: int = 0) -> Batch:
    """``b`` random samples; every array has the dtype and shape of the data contract."""
    t, h = HISTORY + 1, HORIZON
    n = t + h
    base = rng.integers(0, 256, (b, 1, side, side, 3)).astype(np.float32)
    drift = rng.normal(0, 6, (b, n, 1, 1, 3)).cumsum(axis=1)
    frames = np.clip(base + drift, 0, 255).astype(np.uint8)  # (B, T+H, S, S, 3)
    depth = (rng.uniform(0.3, 9.0, (b, 1, side, side)) + rng.normal(0, 0.05, (b, n, 1, 1))
             .cumsum(axis=1)).clip(0.0, 10.0).astype(np.float16)
    lidar = (rng.uniform(0.3, 8.0, (b, 1, beams)) + rng.normal(0, 0.05, (b, n, 1))
             .cumsum(axis=1)).clip(0.0, 8.0).astype(np.float16)
    mode = rng.integers(0, len(MODES), b)
    act = rng.normal(0, 0.3, (b, 1, ACTION_DIM)) + rng.normal(0, 0.05, (b, n, ACTION_DIM))
    act[..., 3] = 0.3 + 0.02 * act[..., 3]
    act = act.astype(np.float32)
    proprio = rng.normal(0, 0.2, (b, t, PROPRIO_DIM)).astype(np.float32)
    proprio[..., :3] = act[:, :t, :3]
    proprio[..., 3] = 0.3
    ends = rng.integers(h // 2, h + 4, b)
    valid = np.arange(h)[None, :] < ends[:, None]
    lang = np.zeros((b, LANG_LEN), np.int32)
    has = rng.uniform(size=b) < 0.5
    lang[has, :5] = rng.integers(2, 20, (int(has.sum()), 5))
    task = rng.uniform(0, 1, (b, TASK_DIM)).astype(np.float32)
    node = np.zeros((b, NODE_DIM), np.float32)  # drawn after the rest: earlier draws unchanged
    node[:, :7] = rng.uniform(-1, 1, (b, 7))
    node[:, NODE_ABSENT] = rng.uniform(size=b) < 0.3
    disp = rng.normal(0, 2, (b, DISP_DIM)).astype(np.float32)
    return Batch(
        rgb=frames[:, :t], depth=depth[:, :t], lidar=lidar[:, :t], proprio=proprio,
        mode_hist=np.repeat(mode[:, None], t, axis=1).astype(np.int64),
        past_actions=act[:, : t - 1], goal_rgb=frames[:, -1], language=lang,
        has_language=has, task_state=task, node=node, target_action=act[:, t - 1: t - 1 + h],
        target_mode=np.repeat(mode[:, None], h, axis=1).astype(np.int64),
        future_rgb=frames[:, t:], future_depth=depth[:, t:], future_lidar=lidar[:, t:],
        valid=valid, displacement=disp,
        displacement_valid=np.stack([node[:, NODE_ABSENT] == 0, np.ones(b, bool)], axis=1),
        weight=np.ones(b, np.float32),
        episode=np.arange(b, dtype=np.int64) + episode_offset,
        step=np.zeros(b, np.int64),
    )


def conditioned_batch(rng: np.random.Generator, b: int, side: int = 64, beams: int = 360,
                      episode_offset: int = 0) -> Batch:
    """`synthetic_batch` whose "expert" turns towards the next node (wz = 1.2 · sin of its
    bearing, rad/s) and drives at the speed its goal image names (a red goal 0.5 m/s, a
    blue one 0.1 m/s): a model fits it only by reading both inputs, so a swap of either
    must move its actions (the swap test's positive control; `wavego.predictor.offline`)."""
    base = synthetic_batch(rng, b, side, beams, episode_offset)
    bearing = rng.uniform(-np.pi, np.pi, b)
    dist = rng.uniform(0.3, 2.0, b)
    node = np.stack([encode_node(NodeRef(0, float(d * np.cos(a)), float(d * np.sin(a)), 0.0,
                                         Mode.WHEEL, False)) for a, d in zip(bearing, dist,
                                                                             strict=True)])
    red = rng.uniform(size=b) < 0.5
    goal = rng.integers(0, 40, (b, side, side, 3)).astype(np.uint8)
    goal[red, ..., 0] += 200
    goal[~red, ..., 2] += 200
    act = base.target_action.copy()
    act[..., 0] = np.where(red, 0.5, 0.1)[:, None]
    act[..., 2] = (1.2 * np.sin(bearing))[:, None]
    disp = base.displacement.copy()
    disp[:, 0], disp[:, 1] = dist * np.cos(bearing), dist * np.sin(bearing)
    return replace(base, node=node.astype(np.float32), goal_rgb=goal, target_action=act,
                   displacement=disp, displacement_valid=np.ones((b, 2), bool))


class SyntheticDataset:
    """A stand-in for `ShardDataset`: a fixed pool of synthetic samples, sampled with a rng
    (``conditioned``: the `conditioned_batch` pool)."""

    def __init__(self, n: int, seed: int = 0, side: int = 64, beams: int = 360,
                 episode_offset: int = 0, conditioned: bool = False) -> None:
        make = conditioned_batch if conditioned else synthetic_batch
        self.pool = make(np.random.default_rng(seed), n, side, beams, episode_offset)

    def __len__(self) -> int:
        return len(self.pool)

    def sample(self, rng: np.random.Generator, b: int) -> Batch:
        return self.pool.take(rng.integers(0, len(self.pool), b))


def synthetic_observation(rng: np.random.Generator, t: float, mode: Mode = Mode.WHEEL,
                          height: float = 0.34) -> Observation:
    """A 64×64 RGB-D + 360-beam observation with random content."""
    return Observation(
        t=t, rgb=rng.integers(0, 256, (64, 64, 3), dtype=np.uint8),
        depth=rng.uniform(0.2, 9.0, (64, 64)).astype(np.float32), rgbd_stamp=t - 0.05,
        lidar=rng.uniform(0.2, 8.0, 360).astype(np.float32), lidar_stamp=t - 0.02,
        lidar_max_range=8.0,
        proprio=Proprio(vx=0.3, vy=0.0, wz=0.1, body_height=height, roll=0.0, pitch=0.0,
                        mode=mode, stamp=t))


def synthetic_context(rng: np.random.Generator, n_hist: int = 0, n_past: int = 0,
                      language: str | None = None, mode: Mode = Mode.WHEEL) -> PredictionContext:
    """A context; with ``n_hist`` / ``n_past`` it also carries the optional ``history`` and
    ``past_actions`` fields (set on the frozen dataclass whether or not it declares them)."""
    obs = [synthetic_observation(rng, 1.0 + 0.1 * k, mode) for k in range(max(1, n_hist))]
    ctx = PredictionContext(
        observation=obs[-1], goal_image=rng.integers(0, 256, (64, 64, 3), dtype=np.uint8),
        language=language,
        task_state=TaskState(0.2, 1.0, Subgoal.APPROACH, 0.7, (Subgoal.APPROACH, Subgoal.STOP)),
        mode=mode)
    if n_hist:
        object.__setattr__(ctx, "history", tuple(obs))
    if n_past:
        object.__setattr__(ctx, "past_actions", tuple((0.2, 0.0, 0.1, 0.34)
                                                      for _ in range(n_past)))
    return ctx
