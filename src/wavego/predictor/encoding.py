"""The one observation encoding: what the model sees, built the same way for training and run time.

A second adapter is where train/run mismatches hide (../shared/STYLE.md, "One path for
data"); before this module the simulator reached the model by two (the env's observation
dict at collection, the executor's `Observation` at run time), with depth and LiDAR stored
float16 and fed float32 at run time, and the proprio field order written out in three places.
Now:

* `FrameRecord.from_observation` is the only way an observation becomes data: the
  executor-format `Observation` (what `SimPlant` delivers at collection and what the runtime
  hands the predictor) -> the stored record. Depth and LiDAR are **float16** on both sides
  (storage is half the size; the model then sees the same rounding at run time as in
  training), proprioception float32 in `wavego.types.PROPRIO_FIELDS` order.
* `gather_history` is the only place a history is assembled from records: observations
  t-h .. t (indices clamped at the episode's first frame, so the oldest repeats) and the
  executed commands t-h .. t-1, with the rest command (zero drive, the oldest frame's measured
  body height) before the first step. The dataset calls it on a whole collection, the
  predictor on the runtime's short history (`runtime_history`).
* `model_arrays` is the only cast from stored dtypes to the model's input dtypes
  (`ModelInputs` field names), for torch and onnxruntime alike.

The task state goes through `wavego.predictor.batch.encode_task_state` / `encode_node` on
both sides: the recorder stores their output, run time calls them on the context's c_t.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.errors import ShapeError
from wavego.predictor.batch import ACTION_DIM, HISTORY, PROPRIO_DIM
from wavego.predictor.language import UNK
from wavego.types import Observation

# stored dtype of each frame array (`shards.SCHEMA`'s "frame.*" entries)
FRAME_DTYPES: dict[str, str] = {"rgb": "uint8", "depth": "float16", "lidar": "float16",
                                "proprio": "float32", "mode": "int8", "transition": "uint8",
                                "stamps": "float64", "time": "float64"}
# the same as numpy dtypes: a record's check compares dtypes, not their names (a name is
# formatted anew on every call, 40 % of a run-time history's cost)
_FRAME_NP_DTYPES: dict[str, np.dtype[Any]] = {k: np.dtype(v) for k, v in FRAME_DTYPES.items()}
# the context part of a sample, in the model's input order (`ModelInputs` fields)
CONTEXT_FIELDS: tuple[str, ...] = ("rgb", "depth", "lidar", "proprio", "mode_hist",
                                   "past_actions", "goal_rgb", "language", "has_language",
                                   "task_state", "node")
_MODEL_DTYPES: dict[str, type] = {
    "rgb": np.uint8, "depth": np.float32, "lidar": np.float32, "proprio": np.float32,
    "mode_hist": np.int64, "past_actions": np.float32, "goal_rgb": np.uint8,
    "language": np.int64, "has_language": np.bool_, "task_state": np.float32,
    "node": np.float32}


@dataclass(frozen=True, eq=False)
class FrameRecord:
    """One delivered observation as stored: the record both sides of the model read."""

    rgb: np.ndarray  # uint8 (S, S, 3)
    depth: np.ndarray  # float16 (S, S) metres
    lidar: np.ndarray  # float16 (N,) metres
    proprio: np.ndarray  # float32 (PROPRIO_DIM,) `PROPRIO_FIELDS` order
    mode: np.ndarray  # int8 () index into MODES
    transition: np.ndarray  # uint8 () a mode transition is running
    stamps: np.ndarray  # float64 (3,) capture stamps: rgbd, lidar, proprio
    time: np.ndarray  # float64 () delivery time

    def __post_init__(self) -> None:
        for name, dtype in _FRAME_NP_DTYPES.items():
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.dtype != dtype:
                raise ShapeError(name, getattr(arr, "dtype", type(arr).__name__),
                                 f"a stored frame's {name} is {FRAME_DTYPES[name]}")
        if self.proprio.shape != (PROPRIO_DIM,):
            raise ShapeError("proprio", self.proprio.shape, f"must be ({PROPRIO_DIM},)")

    @staticmethod
    def from_observation(obs: Observation) -> FrameRecord:
        """The stored form of ``obs`` (copies: a record outlives the sensor buffer)."""
        p = obs.proprio
        return FrameRecord(
            rgb=np.array(obs.rgb, np.uint8), depth=obs.depth.astype(np.float16),
            lidar=obs.lidar.astype(np.float16), proprio=p.vector(),
            mode=np.asarray(p.mode.index, np.int8),
            transition=np.asarray(p.transition_active, np.uint8),
            stamps=np.array([obs.rgbd_stamp, obs.lidar_stamp, p.stamp], np.float64),
            time=np.asarray(obs.t, np.float64))

    def arrays(self) -> dict[str, np.ndarray]:
        """Keyed like the shards' ``frame.*`` tensors (without the prefix)."""
        return {name: getattr(self, name) for name in FRAME_DTYPES}


def stack_frames(records: Sequence[FrameRecord]) -> dict[str, np.ndarray]:
    """Records -> one array per field, (F, ...) in stored dtypes."""
    if not records:
        raise ShapeError("frames", 0, "need at least one frame")
    return {name: np.stack([getattr(r, name) for r in records]) for name in FRAME_DTYPES}


_BACK = np.arange(HISTORY, -1, -1)  # h .. 0 steps back, oldest first


def gather_history(frames: Mapping[str, np.ndarray], exec_action: np.ndarray,
                   frame0: np.ndarray, step0: np.ndarray, t: np.ndarray
                   ) -> dict[str, np.ndarray]:
    """The history part of B samples, in stored dtypes.

    ``frames``: arrays with one row per frame (``stack_frames`` keys), ``exec_action``
    (steps, 4) the command executed after each frame; sample b is anchored at command step
    ``t[b]`` of an episode whose first frame row is ``frame0[b]`` and first step row
    ``step0[b]`` (an episode has one frame more than steps). Returns rgb, depth, lidar,
    proprio, mode_hist (B, T, ...) and past_actions (B, T-1, 4).
    """
    tt = np.asarray(t, np.int64)[:, None]
    fo = np.asarray(frame0, np.int64)[:, None]
    so = np.asarray(step0, np.int64)[:, None]
    hist = fo + np.maximum(tt - _BACK, 0)  # (B, T) frame rows, oldest first
    back = tt - _BACK[:-1]  # (B, T-1) steps t-h .. t-1
    before = back < 0
    if len(exec_action):
        past = exec_action[so + np.maximum(back, 0)].astype(np.float32)  # (B, T-1, 4)
    else:  # the first step of a run: no command executed yet
        past = np.zeros((*back.shape, ACTION_DIM), np.float32)
    proprio = frames["proprio"][hist]  # (B, T, 6)
    # before the first step: the rest command, holding the oldest frame's measured height
    past[..., :3][before] = 0.0
    past[..., 3] = np.where(before, proprio[:, :1, 3], past[..., 3])
    return {"rgb": frames["rgb"][hist], "depth": frames["depth"][hist],
            "lidar": frames["lidar"][hist], "proprio": proprio,
            "mode_hist": frames["mode"][hist].astype(np.int64), "past_actions": past}


def runtime_history(history: Sequence[Observation],
                    past_actions: Sequence[Sequence[float]]) -> dict[str, np.ndarray]:
    """The runtime's history (observations once per command step, the current one last;
    ``past_actions[i]`` executed between ``history[i]`` and ``history[i + 1]``) as one
    sample through `gather_history`, exactly as a collected episode at that step."""
    if not history:
        raise ShapeError("history", 0, "need at least the current observation")
    n = min(len(history), len(past_actions) + 1, HISTORY + 1)
    obs = list(history)[-n:]
    acts = [tuple(float(v) for v in a) for a in list(past_actions)[len(past_actions) - n + 1:]]
    if any(len(a) != ACTION_DIM for a in acts):
        raise ShapeError("past_actions", [len(a) for a in acts], f"each has {ACTION_DIM} values")
    frames = stack_frames([FrameRecord.from_observation(o) for o in obs])
    exec_action = np.array(acts, np.float32).reshape(len(acts), ACTION_DIM)
    zero = np.zeros(1, np.int64)
    return gather_history(frames, exec_action, zero, zero, np.array([n - 1]))


def model_arrays(context: Mapping[str, np.ndarray], vocab_size: int | None = None
                 ) -> dict[str, np.ndarray]:
    """Stored-dtype context arrays (`CONTEXT_FIELDS`, leading batch dim) -> the model's
    input arrays: float32 depth/LiDAR, int64 ids, contiguous. With ``vocab_size``, ids the
    model has no embedding for become UNK (a user's language at run time)."""
    out: dict[str, np.ndarray] = {}
    for name in CONTEXT_FIELDS:
        out[name] = np.ascontiguousarray(context[name], dtype=_MODEL_DTYPES[name])
    if vocab_size is not None:
        out["language"] = np.where(out["language"] >= vocab_size, UNK, out["language"])
    return out
