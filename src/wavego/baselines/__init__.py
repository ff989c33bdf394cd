"""The paper's baselines (Table main-results), each a `Predictor` trained on our data.

* ``action_only`` — the joint predictor's encoders and an action head, no world-model terms;
* ``nwm_cem`` — an action-conditioned latent world model + cross-entropy-method planning
  toward the goal image's latent, its measured compute applied as simulated latency;
* ``futurenav`` — the policy with an auxiliary future-latent loss, no rollout at inference.

The fourth, NavWAM-style joint world–action, is the joint predictor itself
(`wavego.predictor`, ``wavego train --method navwam``). All run with fixed K = 8 and
interruption on (docs/baselines.md).
"""

from wavego.baselines.action_only import PolicyPredictor, build_action_only
from wavego.baselines.cem import CEMResult, cem_plan, interpolation
from wavego.baselines.checkpoint import BaselineCheckpoint, load_baseline, save_baseline
from wavego.baselines.config import METHODS, BaselineConfig, CEMConfig, NWMConfig
from wavego.baselines.factory import DEFAULT_CHECKPOINTS, baseline_predictor, load_predictor
from wavego.baselines.futurenav import FutureNavPredictor, build_futurenav
from wavego.baselines.latency import MeasuredPredictor
from wavego.baselines.methods import build_model, method_loss
from wavego.baselines.nwm import LatentWorldModel, build_nwm, nwm_loss
from wavego.baselines.nwm_cem import NWMCEMPredictor
from wavego.baselines.policy import PolicyHead, PolicyModel, policy_loss
from wavego.baselines.trainer import train_baseline

__all__ = [
    "DEFAULT_CHECKPOINTS", "METHODS", "BaselineCheckpoint", "BaselineConfig", "CEMConfig",
    "CEMResult", "FutureNavPredictor", "LatentWorldModel", "MeasuredPredictor", "NWMCEMPredictor",
    "NWMConfig", "PolicyHead", "PolicyModel", "PolicyPredictor", "baseline_predictor",
    "build_action_only", "build_futurenav", "build_model", "build_nwm", "cem_plan",
    "interpolation", "load_baseline", "load_predictor", "method_loss", "nwm_loss", "policy_loss",
    "save_baseline", "train_baseline",
]
