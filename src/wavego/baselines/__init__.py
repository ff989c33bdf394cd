"""The paper's baselines (Table main-results), each a `Predictor` trained on our data, each
one folder of this package (docs/baselines.md, "Adding a method"):

* ``action_only`` — the joint predictor's encoders and an action head, no world-model terms;
* ``nwm_cem`` — an action-conditioned latent world model + cross-entropy-method planning
  toward the goal image's latent, its measured compute applied as simulated latency;
* ``futurenav`` — the policy with an auxiliary future-latent loss, no rollout at inference.

The fourth, NavWAM-style joint world–action, is the joint predictor itself
(`wavego.predictor`, ``wavego train --method navwam``). All run with fixed K = 8 and
interruption on (docs/baselines.md).

Light to import (no torch): the registration and the configs. The shared machinery that
needs torch is imported from its own module: `wavego.baselines.checkpoint` (save, load),
`wavego.baselines.factory` (a checkpoint as a `Predictor`), `wavego.baselines.trainer`,
`wavego.baselines.policy` (the model two methods share), `wavego.baselines.latency`.
"""

from wavego.baselines.config import BaselineConfig, CEMConfig, NWMConfig
from wavego.baselines.registry import baseline_model, baseline_names, baselines, get_baseline
from wavego.baselines.spec import BaselineModel, BaselineSpec

__all__ = [
    "BaselineConfig",
    "BaselineModel",
    "BaselineSpec",
    "CEMConfig",
    "NWMConfig",
    "baseline_model",
    "baseline_names",
    "baselines",
    "get_baseline",
]
