"""The conditional-risk model (eq:step-risk, eq:prefix-risk): failure labels, the six cues,
the hazard model, prefix-level calibration, distribution-free budgets and the artifact.

The pipeline that collects data, fits, calibrates and sweeps thresholds closed loop is
`wavego.calibrate`: it runs episodes, so it sits above the runner, while this model sits
below the assembly that builds a run's risk estimator from the artifact."""

from wavego.risk.artifact import (
    DEFAULT_RISK_ARTIFACT,
    CalibratedRiskEstimator,
    RiskArtifact,
    RiskArtifactError,
    load_risk_artifact,
    save_risk_artifact,
)
from wavego.risk.calibration import KS, brier, cumulative_risk, ece, prefix_metrics, reliability
from wavego.risk.conformal import (
    BudgetChoice,
    conformal_risk_control,
    learn_then_test,
    prefix_losses,
    select_k,
    unit_losses,
)
from wavego.risk.cues import CueConfig, Cues, CueTracker, ScanMemory, compute_cues
from wavego.risk.labels import FailureConfig, Timeline, failed_within, prefix_outcome
from wavego.risk.model import FEATURES, HazardModel, design, fit_hazard, person_period

__all__ = [
    "DEFAULT_RISK_ARTIFACT",
    "FEATURES",
    "KS",
    "BudgetChoice",
    "CalibratedRiskEstimator",
    "CueConfig",
    "CueTracker",
    "Cues",
    "FailureConfig",
    "HazardModel",
    "RiskArtifact",
    "RiskArtifactError",
    "ScanMemory",
    "Timeline",
    "brier",
    "compute_cues",
    "conformal_risk_control",
    "cumulative_risk",
    "design",
    "ece",
    "failed_within",
    "fit_hazard",
    "learn_then_test",
    "load_risk_artifact",
    "person_period",
    "prefix_losses",
    "prefix_metrics",
    "prefix_outcome",
    "reliability",
    "save_risk_artifact",
    "select_k",
    "unit_losses",
]
