"""The baseline methods by name: how each is built and what loss trains it."""

from __future__ import annotations

from torch import Tensor, nn

from wavego.baselines.action_only import build_action_only
from wavego.baselines.config import BaselineConfig
from wavego.baselines.futurenav import build_futurenav
from wavego.baselines.nwm import LatentWorldModel, build_nwm, nwm_loss
from wavego.baselines.policy import PolicyModel, policy_loss
from wavego.errors import ConfigError
from wavego.predictor.losses import TargetEncoder
from wavego.predictor.model import ModelInputs
from wavego.predictor.tensors import Targets


def build_model(cfg: BaselineConfig, seed: int) -> nn.Module:
    """A freshly initialised model of ``cfg.method``, deterministic in ``seed``."""
    m = cfg.train.model
    if cfg.method == "action_only":
        return build_action_only(m, seed)
    if cfg.method == "futurenav":
        return build_futurenav(m, seed)
    if cfg.method == "nwm_cem":
        return build_nwm(m, cfg.nwm, seed)
    raise ConfigError("method", cfg.method, "has no model")


def uses_target(cfg: BaselineConfig) -> bool:
    """Whether the method's loss has a future-latent term (and so an EMA target encoder)."""
    return cfg.method in ("futurenav", "nwm_cem")


def method_loss(model: nn.Module, target: TargetEncoder | None, x: ModelInputs, y: Targets,
                cfg: BaselineConfig, future_idx: Tensor) -> tuple[Tensor, dict[str, float]]:
    """The training loss of ``cfg.method`` on one batch, and its logs."""
    w = cfg.train.loss
    if isinstance(model, PolicyModel):
        return policy_loss(model, target, x, y, w, future_idx)
    if isinstance(model, LatentWorldModel):
        if target is None:
            raise ConfigError("target", None, "the world model's loss needs the EMA target")
        return nwm_loss(model, target, x, y, w, future_idx)
    raise ConfigError("model", type(model).__name__, "is not a baseline model")
