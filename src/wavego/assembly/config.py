"""`RunConfig`: what one closed-loop run varies, by name, and the hand-set defaults it falls
back on. Validated at construction, so a bad name fails before any episode runs.

The names a config may hold (predictors, selectors, reasoners) are listed here once; the CLI's
choices and the factories of `wavego.assembly.build` read them. The predictors are the two of
the core (the privileged reference and the learned joint model) and every baseline folder of
`wavego.baselines` (its registry), so a new baseline needs no line here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from wavego import paths
from wavego.baselines.registry import baseline_names
from wavego.errors import ConfigError
from wavego.executor import HeuristicWeights, RuntimeConfig
from wavego.reasoner import BuiltinReasonerConfig
from wavego.reasoner.vlm import VLMConfig

PREDICTORS: tuple[str, ...] = ("reference", "learned", *baseline_names())
REASONERS: tuple[str, ...] = ("builtin", "vlm")
SELECTORS: tuple[str, ...] = ("fixed4", "fixed8", "fixed16", "entropy", "uncertainty", "risk")
# the hand-set thresholds used where no risk artifact calibrated them (not tuned values)
FALLBACK_THRESHOLDS = {"delta": 0.2, "entropy_threshold": 1.0, "uncertainty_threshold": 0.15}


class Setting(StrEnum):
    """What the robot is given besides its goal image (shared/DESIGN.md, "Settings").

    ``route`` (default): a prior traversal of the scene (`wavego.teach`), localised on from
    the robot's drifting odometry; the task state carries the next node. ``image``: the goal
    image alone, reported as it is."""

    ROUTE = "route"
    IMAGE = "image"


class Invalidation(StrEnum):
    """What the evaluator counts as invalidating pending commands (`wavego.eval.reaction`):
    a run's setting, so it lives with the run's config."""

    FROZEN = "frozen"
    SCHEDULED = "scheduled"


def runner_risk_weights() -> HeuristicWeights:
    """The untrained heuristic's weights as this runner uses them: its default LiDAR
    proximity term (0.4 per step from 0.6 m of gap, with the body as a 0.35 m disc) makes
    every door and wall-side pass K = 0 at any useful δ, and its per-step mode-change term
    (0.05 on every step of a proposal chunk) vetoes every transition; both are softened here.
    Hand-set,
    not calibrated; the calibrated risk model replaces all of this."""
    return HeuristicWeights(proximity=0.04, proximity_scale=0.3, mode_change=0.01)


@dataclass(frozen=True)
class RunConfig:
    """What one closed-loop run varies. Thresholds are hand-set defaults, not tuned values."""

    predictor: str = "reference"
    selector: str = "risk"
    interruption: bool = True
    # thresholds; None: the value chosen on `calib` in the risk artifact when it applies
    # (learned predictor, same checkpoint), else the hand-set `FALLBACK_THRESHOLDS`
    delta: float | None = None  # risk budget δ of RiskBudgetK
    entropy_threshold: float | None = None  # EntropyK θ (nats)
    uncertainty_threshold: float | None = None  # UncertaintyK θ
    seed: int = 0  # env reset seed (sensor noise)
    invalidation: Invalidation = Invalidation.FROZEN
    risk_weights: HeuristicWeights = field(default_factory=runner_risk_weights)
    reasoner: BuiltinReasonerConfig = field(default_factory=BuiltinReasonerConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    # "builtin" (default) or "vlm": a served vision-language model (`vlm` says where; its API
    # key is read from the environment variable that `VLMConfig.api_key_env` names)
    reasoner_backend: str = "builtin"
    vlm: VLMConfig | None = None
    # the learned predictor's checkpoint folder, and the terminal-event head that gives its
    # rollouts a goal cue (None: no cue, the reasoner falls back to image similarity)
    checkpoint: str = paths.PREDICTOR
    goal_head: str | None = paths.GOAL_HEAD
    # the calibrated risk model (`wavego calibrate`); used by selector "risk" when it was
    # calibrated for this predictor checkpoint, else the untrained heuristic (None: always)
    risk_artifact: str | None = paths.RISK
    # route memory (default) or the goal image alone; where recorded routes are cached
    setting: Setting = Setting.ROUTE
    route_cache: str = paths.ROUTES

    def __post_init__(self) -> None:
        if self.predictor not in PREDICTORS:
            raise ConfigError("predictor", self.predictor, f"must be one of {PREDICTORS}")
        if self.selector not in SELECTORS:
            raise ConfigError("selector", self.selector, f"must be one of {SELECTORS}")
        if self.reasoner_backend not in REASONERS:
            raise ConfigError("reasoner_backend", self.reasoner_backend,
                              f"must be one of {REASONERS}")
        if not isinstance(self.invalidation, Invalidation):
            object.__setattr__(self, "invalidation", Invalidation(self.invalidation))
        if not isinstance(self.setting, Setting):
            try:
                object.__setattr__(self, "setting", Setting(self.setting))
            except ValueError:
                raise ConfigError("setting", self.setting,
                                  f"must be one of {[s.value for s in Setting]}") from None
