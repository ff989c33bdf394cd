"""On-policy data (DAgger): the learned predictor drives, the expert still labels.

Imitation from expert rollouts alone leaves the learner in states the expert never visits —
in closed loop the learned policy drifts, the executor's emergency stop halts it a few
centimetres from a wall, and nothing in the data says what to do there (measured: 208 of
223 dispatches of an `id` episode ended in an e-stop). DAgger (Ross et al., 2011) fixes the
distribution: the *learner* executes, the expert is asked what it would do in every state
the learner reaches, and that answer is the label.

`PolicyDriver` is the executing side of such a collection. The recorder hands it, each
command step, the `PredictionContext` the runtime would build (one observation per command
step, the command executed over each interval, c_t as the runner makes it), and every
``chunk`` command steps it draws who
executes the next chunk: the expert (probability ``expert_share``, noise as usual) or the
learned predictor, whose chunk is then played open loop like a fixed-K prefix. The executor's
independent emergency stop (`ClearanceChecker.emergency`) is applied to the learner's commands, so
the data holds the stopped-at-a-wall states the runtime produces. The expert's labels are
recorded either way (`wavego.predictor.record`).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from wavego import paths
from wavego.errors import ConfigError
from wavego.executor.clearance import ClearanceChecker
from wavego.executor.config import ClearanceConfig
from wavego.executor.protocols import PredictionContext
from wavego.robot_spec import RobotSpec

if TYPE_CHECKING:  # torch loads only when a policy collection runs
    from wavego.predictor.inference import LearnedPredictor

Drive = tuple[float, float, float]
Action4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class PolicyConfig:
    """Who executes during an on-policy collection."""

    checkpoint: str  # the learned predictor's checkpoint folder
    expert_share: float = 0.25  # β: chance that a chunk is executed by the (noisy) expert
    chunk: int = 8  # command steps played per prediction (the fixed-K prefix)
    estop: bool = True  # apply the executor's emergency stop to the learner's commands
    history: int = 4  # observations in the predictor's context (as `RuntimeConfig.history`)

    def __post_init__(self) -> None:
        if not isinstance(self.checkpoint, str) or not self.checkpoint:
            raise ConfigError("checkpoint", self.checkpoint, "must name a checkpoint folder")
        if not (isinstance(self.expert_share, int | float)
                and 0.0 <= float(self.expert_share) <= 1.0):
            raise ConfigError("expert_share", self.expert_share, "must be a probability")
        for name, lo, hi in (("chunk", 1, 16), ("history", 1, 16)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ConfigError(name, value, f"must be an integer in [{lo}, {hi}]")

    def checkpoint_sha256(self) -> str:
        """Hash of the checkpoint's manifest: the collection's content depends on it."""
        path = paths.locate(self.checkpoint) / "manifest.json"
        try:
            return hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            raise ConfigError("checkpoint", self.checkpoint, f"has no readable manifest: {exc}"
                              ) from exc

    def to_dict(self) -> dict[str, object]:
        return {"checkpoint": self.checkpoint, "checkpoint_manifest_sha256":
                self.checkpoint_sha256(), "expert_share": float(self.expert_share),
                "chunk": self.chunk, "estop": self.estop, "history": self.history}


@lru_cache(maxsize=2)
def _predictor(checkpoint: str, manifest_sha256: str) -> LearnedPredictor:
    """One loaded predictor per worker process and checkpoint version."""
    del manifest_sha256  # part of the cache key only
    from wavego.predictor.inference import LearnedPredictor

    return LearnedPredictor(checkpoint, threads=1)


class PolicyDriver:
    """One episode's executing policy. Draws only from the generator it is given."""

    def __init__(self, config: PolicyConfig, robot: RobotSpec, rng: np.random.Generator
                 ) -> None:
        self.cfg = config
        self.robot = robot
        self.rng = rng
        self.predictor = _predictor(config.checkpoint, config.checkpoint_sha256())
        self.clearance = ClearanceChecker(robot, ClearanceConfig())
        self._chunk: list[Drive] = []
        self.learner_steps = 0
        self.estops = 0

    def drive(self, ctx: PredictionContext) -> Drive | None:
        """The learner's command for this step, or None when the expert executes it."""
        if not self._chunk:
            if self.rng.uniform() < self.cfg.expert_share:
                self._chunk = [(math.nan, 0.0, 0.0)] * self.cfg.chunk  # expert's turn
            else:
                keep = self.cfg.history - 1  # the runtime's `RuntimeConfig.history`
                ctx = PredictionContext(
                    ctx.observation, ctx.goal_image, ctx.language, ctx.task_state, ctx.mode,
                    ctx.history[max(len(ctx.history) - keep - 1, 0):],
                    ctx.past_actions[max(len(ctx.past_actions) - keep, 0):])
                pred = self.predictor.predict(ctx)
                self._chunk = [tuple(float(v) for v in pred.action[j])  # type: ignore[misc]
                               for j in range(self.cfg.chunk)]
        step = self._chunk.pop(0)
        if math.isnan(step[0]):
            return None
        self.learner_steps += 1
        drive = self.robot.limits[ctx.mode].clip(step)
        if self.cfg.estop and self.clearance.emergency(ctx.observation, drive):
            self.estops += 1
            return (0.0, 0.0, 0.0)
        return drive

    def reset_chunk(self) -> None:
        """Drop the rest of the chunk (the expert took over: a switch point or the goal)."""
        self._chunk = []
