"""NWM + CEM's `BaselineModel`: the world model of `nwm`, planned over by `predictor`."""

from __future__ import annotations

import numpy as np
from torch import Tensor, nn

from wavego.baselines.config import BaselineConfig
from wavego.baselines.nwm_cem.nwm import LatentWorldModel, build_nwm, nwm_loss
from wavego.baselines.nwm_cem.predictor import NWMCEMPredictor
from wavego.baselines.spec import BaselineModel
from wavego.errors import ConfigError
from wavego.predictor.losses import TargetEncoder
from wavego.predictor.model import ModelInputs
from wavego.predictor.tensors import Targets
from wavego.robot_spec import RobotSpec


def _world_model(model: nn.Module) -> LatentWorldModel:
    if not isinstance(model, LatentWorldModel):
        raise ConfigError("model", type(model).__name__, "nwm_cem needs a LatentWorldModel")
    return model


def _predictor(model: nn.Module, cfg: BaselineConfig, robot: RobotSpec,
               rng: np.random.Generator | None) -> NWMCEMPredictor:
    return NWMCEMPredictor(_world_model(model), cfg.cem, robot, rng=rng)


def _loss(model: nn.Module, target: TargetEncoder | None, x: ModelInputs, y: Targets,
          cfg: BaselineConfig, future_idx: Tensor) -> tuple[Tensor, dict[str, float]]:
    if target is None:
        raise ConfigError("target", None, "the world model's loss needs the EMA target")
    return nwm_loss(_world_model(model), target, x, y, cfg.train.loss, future_idx)


MODEL = BaselineModel(build=lambda cfg, seed: build_nwm(cfg.train.model, cfg.nwm, seed),
                      predictor=_predictor, loss=_loss)
