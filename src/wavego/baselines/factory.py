"""A baseline checkpoint folder as the executor's `Predictor`, by method."""

from __future__ import annotations

import numpy as np

from wavego.baselines.action_only import PolicyPredictor
from wavego.baselines.checkpoint import BaselineCheckpoint, load_baseline
from wavego.baselines.futurenav import FutureNavPredictor
from wavego.baselines.nwm import LatentWorldModel
from wavego.baselines.nwm_cem import NWMCEMPredictor
from wavego.baselines.policy import PolicyModel
from wavego.errors import ConfigError
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec

DEFAULT_CHECKPOINTS: dict[str, str] = {m: f"checkpoints/{m}"
                                       for m in ("action_only", "nwm_cem", "futurenav")}


def baseline_predictor(ckpt: BaselineCheckpoint, robot: RobotSpec = DEFAULT_ROBOT,
                       rng: np.random.Generator | None = None
                       ) -> PolicyPredictor | NWMCEMPredictor:
    """A fresh predictor on a loaded checkpoint (the model is shared, not copied).

    ``rng``: the CEM planner's generator (default: seeded from ``cem.seed``, so each fresh
    predictor plans the same way whatever ran before it).
    """
    model, cfg = ckpt.model, ckpt.config
    if cfg.method == "nwm_cem" and isinstance(model, LatentWorldModel):
        return NWMCEMPredictor(model, cfg.cem, robot, rng=rng)
    if isinstance(model, PolicyModel):
        if cfg.method == "action_only":
            return PolicyPredictor(model, robot)
        if cfg.method == "futurenav":
            return FutureNavPredictor(model, robot)
    raise ConfigError("method", cfg.method, f"does not fit its model {type(model).__name__}")


def load_predictor(path: str, method: str | None = None,
                   robot: RobotSpec = DEFAULT_ROBOT) -> PolicyPredictor | NWMCEMPredictor:
    """`baseline_predictor` of the checkpoint folder ``path`` (hash-checked)."""
    return baseline_predictor(load_baseline(path, method), robot)
