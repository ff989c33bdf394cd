"""The training sample of eq:data-tuple, as numpy arrays: the contract between the data
pipeline (`wavego collect`, the dataset reader) and the model (training and inference).

One `Batch` holds B samples. For sample b anchored at command step t of an episode:

* history (h + 1 = `HISTORY + 1` steps, oldest first, the last one is step t): RGB, depth,
  LiDAR, proprioception, mode — each as *delivered* to the agent at that step (stamped
  sensing, latency included), never ground truth;
* the ``HISTORY`` executed drive+posture commands between them (what the robot actually got,
  noise included: the data holds recoveries);
* the goal image, optional language (token ids, ``has_language`` False → the model's null
  token), the structured task state c_t (`encode_task_state`) and its next route node
  (`encode_node`; the "no node" flag in the image-goal setting);
* targets for j = 1..H: the expert's labels (drive, posture, mode) for steps t..t+H-1 and
  the observations at t+1..t+H (for the future-latent loss), with a validity mask where the
  episode ended before t + j;
* the target displacements of the auxiliary loss: the next node's and the goal's true
  position in the robot's true body frame (ground truth from collection, never an input),
  each with a validity flag (no node in the image setting; no label in old collections);
* a stratification weight and provenance (episode index, step).

Shapes use B (batch), T = HISTORY + 1, H = HORIZON, S = image side, N = LiDAR beams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from wavego.errors import InvalidValue, ShapeError
from wavego.robot_spec import MODES
from wavego.types import HORIZON, PROPRIO_FIELDS, NodeRef, Subgoal, TaskState

HISTORY = 3  # h: preceding observation intervals in the history (h + 1 observations)
SUBGOALS: tuple[Subgoal, ...] = tuple(Subgoal)
# p, s (squashed), one-hot u, κ, multi-hot b (pending dependencies)
TASK_DIM = 3 + 2 * len(SUBGOALS)
PROPRIO_DIM = len(PROPRIO_FIELDS)  # in `wavego.types.PROPRIO_FIELDS` order
ACTION_DIM = 4  # vx, vy, wz, posture (body-height target)
LANG_LEN = 16  # token ids per instruction (0 = padding)
# the next node: dx, dy (clipped, /NODE_RANGE), bearing cos/sin, dyaw cos/sin, distance
# (clipped, /NODE_RANGE), required-mode one-hot, last, absent ("no node": image setting)
NODE_RANGE = 3.0  # m: nodes are 0.5 m apart; a node further than this reads as this far
NODE_DIM = 7 + len(MODES) + 2
NODE_ABSENT = NODE_DIM - 1  # index of the "no node" flag
NODE_LAST = NODE_DIM - 2  # index of the "next node is the goal" flag
# target displacements (aux loss): next node (dx, dy), goal (dx, dy), metres, body frame
DISP_DIM = 4


def encode_task_state(ts: TaskState) -> np.ndarray:
    """c_t as a fixed-size float vector (TASK_DIM,): the model's view of eq:semantic-state."""
    out = np.zeros(TASK_DIM, np.float32)
    out[0] = ts.progress
    out[1] = np.tanh(ts.evidence / 5.0)  # evidence is unbounded; squash to (0, 1)
    out[2] = ts.confidence
    out[3 + SUBGOALS.index(ts.subgoal)] = 1.0
    for dep in ts.dependencies:
        out[3 + len(SUBGOALS) + SUBGOALS.index(dep)] = 1.0
    return out


def encode_node(node: NodeRef | None) -> np.ndarray:
    """The next route node as a fixed-size float vector (NODE_DIM,): zeros and the "no
    node" flag when there is none (the image-goal setting). Positions are clipped to
    ±`NODE_RANGE` (a stale or far node still points the right way through its bearing)."""
    out = np.zeros(NODE_DIM, np.float32)
    if node is None:
        out[NODE_ABSENT] = 1.0
        return out
    dist = math.hypot(node.dx, node.dy)
    out[0] = min(max(node.dx / NODE_RANGE, -1.0), 1.0)
    out[1] = min(max(node.dy / NODE_RANGE, -1.0), 1.0)
    if dist > 1e-6:  # bearing: undefined on top of the node, left at (0, 0) there
        out[2], out[3] = node.dx / dist, node.dy / dist
    out[4], out[5] = math.cos(node.dyaw), math.sin(node.dyaw)
    out[6] = min(dist / NODE_RANGE, 1.0)
    out[7 + node.mode.index] = 1.0
    out[NODE_LAST] = float(node.last)
    return out


@dataclass(frozen=True, eq=False)
class Batch:
    """B training samples. Integer mode ids index `wavego.robot_spec.MODES`."""

    rgb: np.ndarray  # uint8 (B, T, S, S, 3)
    depth: np.ndarray  # float16 (B, T, S, S) metres
    lidar: np.ndarray  # float16 (B, T, N) metres
    proprio: np.ndarray  # float32 (B, T, PROPRIO_DIM)
    mode_hist: np.ndarray  # int64 (B, T)
    past_actions: np.ndarray  # float32 (B, T - 1, ACTION_DIM) executed commands
    goal_rgb: np.ndarray  # uint8 (B, S, S, 3)
    language: np.ndarray  # int32 (B, LANG_LEN)
    has_language: np.ndarray  # bool (B,)
    task_state: np.ndarray  # float32 (B, TASK_DIM)
    node: np.ndarray  # float32 (B, NODE_DIM) `encode_node` of c_t's next node
    target_action: np.ndarray  # float32 (B, H, ACTION_DIM) expert labels for t .. t+H-1
    target_mode: np.ndarray  # int64 (B, H)
    future_rgb: np.ndarray  # uint8 (B, H, S, S, 3) observations at t+1 .. t+H
    future_depth: np.ndarray  # float16 (B, H, S, S)
    future_lidar: np.ndarray  # float16 (B, H, N)
    valid: np.ndarray  # bool (B, H): False where the episode ended before t + j
    displacement: np.ndarray  # float32 (B, DISP_DIM) true node / goal offsets (aux labels)
    displacement_valid: np.ndarray  # bool (B, 2): node label, goal label present
    weight: np.ndarray  # float32 (B,) stratification weight
    episode: np.ndarray  # int64 (B,) provenance
    step: np.ndarray  # int64 (B,)

    def __post_init__(self) -> None:
        b = self.rgb.shape[0]
        if self.rgb.ndim != 5 or self.rgb.shape[-1] != 3:
            raise ShapeError("rgb", self.rgb.shape, "must be (B, T, S, S, 3)")
        t, s = self.rgb.shape[1], self.rgb.shape[2]
        n = self.lidar.shape[-1]
        expect = {
            "depth": (b, t, s, s), "lidar": (b, t, n), "proprio": (b, t, PROPRIO_DIM),
            "mode_hist": (b, t), "past_actions": (b, t - 1, ACTION_DIM),
            "goal_rgb": (b, s, s, 3), "language": (b, LANG_LEN), "has_language": (b,),
            "task_state": (b, TASK_DIM), "node": (b, NODE_DIM),
            "target_action": (b, HORIZON, ACTION_DIM), "target_mode": (b, HORIZON),
            "future_rgb": (b, HORIZON, s, s, 3),
            "future_depth": (b, HORIZON, s, s), "future_lidar": (b, HORIZON, n),
            "valid": (b, HORIZON), "displacement": (b, DISP_DIM),
            "displacement_valid": (b, 2), "weight": (b,), "episode": (b,), "step": (b,),
        }
        for name, shape in expect.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ShapeError(name, got, f"expected {shape}")
        if np.any((self.mode_hist < 0) | (self.mode_hist >= len(MODES))):
            raise InvalidValue("mode_hist", self.mode_hist.min(), "mode ids index MODES")

    def __len__(self) -> int:
        return int(self.rgb.shape[0])

    def take(self, idx: np.ndarray) -> Batch:
        """A sub-batch (fancy indexing along B)."""
        return Batch(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})
