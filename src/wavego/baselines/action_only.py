"""The action-only control: the joint predictor's encoders and an action head, nothing else.

Trained on the action NLL and mode cross-entropy of eq:loss alone (no future-latent,
inverse-dynamics, consistency or cue terms) by ``wavego train --method action_only``; it
predicts no latent. `PolicyPredictor` turns its outputs into the executor's `Prediction`
with the joint predictor's own post-processing (`wavego.predictor.inference.to_prediction`:
mode limits, posture snapping, entropy) and keeps only the cues it has:

* ``action_entropy``: Σ_c log(σ_c/σ_min) of its action Gaussian + the mode entropy;
* ``disagreement``: 0 (one head, no latent prediction: undefined, reported as 0);
* ``latent``: the current frame latent held over the H steps (no prediction);
* ``extra``: ``mode_confidence`` only (no clearance / continuation heads).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from wavego.baselines.policy import PolicyModel
from wavego.executor.protocols import PredictionContext
from wavego.predictor.config import ModelConfig
from wavego.predictor.inference import PostConfig, context_arrays, run_torch, to_prediction
from wavego.predictor.model import init_weights
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.types import Prediction


def build_action_only(cfg: ModelConfig, seed: int) -> PolicyModel:
    model = PolicyModel(cfg, aux_future=False)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


class PolicyPredictor:
    """A trained `PolicyModel` as the executor's `Predictor` at batch 1 (eager torch)."""

    name = "action_only"

    def __init__(self, model: PolicyModel, robot: RobotSpec = DEFAULT_ROBOT,
                 post: PostConfig | None = None, threads: int = 1) -> None:
        self.model = model.eval()
        self.cfg = model.cfg
        self.robot, self.post = robot, post or PostConfig()
        torch.set_num_threads(threads)

    def predict(self, context: PredictionContext) -> Prediction:
        raw = run_torch(self.model, context_arrays(context, self.cfg))
        pred = to_prediction(raw, context, self.cfg, self.robot, self.post)
        h = pred.horizon
        return dataclasses.replace(pred, disagreement=np.zeros(h),
                                   extra={"mode_confidence": pred.extra["mode_confidence"]})
