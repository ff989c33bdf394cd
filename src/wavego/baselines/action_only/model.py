"""The action-only control's model: a `PolicyModel` without the auxiliary future layer."""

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


def build_action_only(cfg: ModelConfig, seed: int) -> PolicyModel:
    model = PolicyModel(cfg, aux_future=False)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


class ActionOnlyPredictor(PolicyPredictor):
    """`PolicyPredictor` of an action-only checkpoint."""

    name = "action_only"


def _policy(model: nn.Module) -> PolicyModel:
    if not isinstance(model, PolicyModel):
        raise ConfigError("model", type(model).__name__, "action_only needs a PolicyModel")
    return model


def _predictor(model: nn.Module, cfg: BaselineConfig, robot: RobotSpec,
               rng: np.random.Generator | None) -> ActionOnlyPredictor:
    del cfg, rng  # no planner: nothing to configure or seed
    return ActionOnlyPredictor(_policy(model), robot)


def _loss(model: nn.Module, target: TargetEncoder | None, x: ModelInputs, y: Targets,
          cfg: BaselineConfig, future_idx: Tensor) -> tuple[Tensor, dict[str, float]]:
    return policy_loss(_policy(model), target, x, y, cfg.train.loss, future_idx)


MODEL = BaselineModel(build=lambda cfg, seed: build_action_only(cfg.train.model, seed),
                      predictor=_predictor, loss=_loss)
