"""A baseline checkpoint folder as the executor's `Predictor`, by method (its ``MODEL``)."""

from __future__ import annotations

import numpy as np

from wavego.baselines.checkpoint import BaselineCheckpoint, load_baseline
from wavego.baselines.registry import baseline_model
from wavego.executor.protocols import Predictor
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec


def baseline_predictor(ckpt: BaselineCheckpoint, robot: RobotSpec = DEFAULT_ROBOT,
                       rng: np.random.Generator | None = None) -> Predictor:
    """A fresh predictor on a loaded checkpoint (the model is shared, not copied).

    ``rng``: a planner's generator (NWM + CEM's default: seeded from ``cem.seed``, so each
    fresh predictor plans the same way whatever ran before it).
    """
    return baseline_model(ckpt.method).predictor(ckpt.model, ckpt.config, robot, rng)


def load_predictor(path: str, method: str | None = None,
                   robot: RobotSpec = DEFAULT_ROBOT) -> Predictor:
    """`baseline_predictor` of the checkpoint folder ``path`` (hash-checked)."""
    return baseline_predictor(load_baseline(path, method), robot)
