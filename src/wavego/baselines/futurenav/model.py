"""The FutureNav-style model: a `PolicyModel` with the auxiliary future-latent layer."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from wavego.baselines.config import BaselineConfig
from wavego.baselines.policy import PolicyModel, PolicyPredictor, policy_loss
from wavego.baselines.spec import BaselineModel
from wavego.errors import ConfigError
from wavego.predictor.config import ModelConfig
from wavego.predictor.losses import TargetEncoder
from wavego.predictor.model import ModelInputs, init_weights
from wavego.predictor.tensors import Targets
from wavego.robot_spec import RobotSpec


def build_futurenav(cfg: ModelConfig, seed: int) -> PolicyModel:
    model = PolicyModel(cfg, aux_future=True)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


class FutureNavPredictor(PolicyPredictor):
    """`PolicyPredictor` of a FutureNav-style checkpoint (the auxiliary layer stays off)."""

    name = "futurenav"


def _policy(model: nn.Module) -> PolicyModel:
    if not isinstance(model, PolicyModel):
        raise ConfigError("model", type(model).__name__, "futurenav needs a PolicyModel")
    return model


def _predictor(model: nn.Module, cfg: BaselineConfig, robot: RobotSpec,
               rng: np.random.Generator | None) -> FutureNavPredictor:
    del cfg, rng  # no planner: nothing to configure or seed
    return FutureNavPredictor(_policy(model), robot)


def _loss(model: nn.Module, target: TargetEncoder | None, x: ModelInputs, y: Targets,
          cfg: BaselineConfig, future_idx: Tensor) -> tuple[Tensor, dict[str, float]]:
    return policy_loss(_policy(model), target, x, y, cfg.train.loss, future_idx)


MODEL = BaselineModel(build=lambda cfg, seed: build_futurenav(cfg.train.model, seed),
                      predictor=_predictor, loss=_loss)
