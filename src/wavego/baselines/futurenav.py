"""The FutureNav-style auxiliary world model: a policy trained with a future-latent loss.

The action-only control's model (`wavego.baselines.policy.PolicyModel`) with the auxiliary
future-latent layer: ``wavego train --method futurenav`` adds the joint model's L_future
(ẑ_{t+j} against the EMA target encoder's latents of the true future frames) and the
variance hinge to the action and mode terms, so the shared encoders are shaped by predicting
the future. At inference the auxiliary layer does not run — no rollout — and the predictor
is the action-only one (`PolicyPredictor`): same cues, disagreement 0, latent held.
"""

from __future__ import annotations

import torch

from wavego.baselines.action_only import PolicyPredictor
from wavego.baselines.policy import PolicyModel
from wavego.predictor.config import ModelConfig
from wavego.predictor.model import init_weights


def build_futurenav(cfg: ModelConfig, seed: int) -> PolicyModel:
    model = PolicyModel(cfg, aux_future=True)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


class FutureNavPredictor(PolicyPredictor):
    """`PolicyPredictor` of a FutureNav-style checkpoint (the auxiliary layer stays off)."""

    name = "futurenav"
