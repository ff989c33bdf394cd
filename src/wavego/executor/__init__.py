"""Robot-agnostic executor: risk-budgeted prefixes, per-tick interruption, gated hybrid
transitions, command TTL, audit records and the multi-rate runtime (paper §Method)."""

from wavego.executor.audit import (
    AUDIT_VERSION,
    AuditSink,
    ExecutionRecord,
    JsonlAudit,
    MemoryAudit,
    ObsSummary,
    read_audit,
)
from wavego.executor.checks import CheckInput, RuntimeChecks, velocity_residual
from wavego.executor.clearance import ClearanceChecker
from wavego.executor.config import (
    BackoffConfig,
    ClearanceConfig,
    FreshnessConfig,
    GateConfig,
    ResidualConfig,
    RuntimeConfig,
    TimingConfig,
)
from wavego.executor.counters import Counters
from wavego.executor.gate import FACTORS, GateOutcome, TransitionGate
from wavego.executor.loop import drive_plant
from wavego.executor.prefix import PrefixStep, Validity, build_steps, first_event, prefix_validity
from wavego.executor.protocols import (
    Plant,
    PredictionContext,
    Predictor,
    Reasoner,
    ReasonerContext,
    RiskEstimator,
)
from wavego.executor.risk import HeuristicRiskEstimator, HeuristicWeights, prefix_risk
from wavego.executor.runtime import Runtime
from wavego.executor.selectors import (
    EntropyK,
    FixedK,
    KDiagnostic,
    PrefixSelector,
    RiskBudgetK,
    Selection,
    UncertaintyK,
)
from wavego.executor.ttl import TTLGuard
from wavego.executor.validation import PredictorFailure, validate_prediction

__all__ = [
    "AUDIT_VERSION",
    "FACTORS",
    "AuditSink",
    "BackoffConfig",
    "CheckInput",
    "ClearanceChecker",
    "ClearanceConfig",
    "Counters",
    "EntropyK",
    "ExecutionRecord",
    "FixedK",
    "FreshnessConfig",
    "GateConfig",
    "GateOutcome",
    "HeuristicRiskEstimator",
    "HeuristicWeights",
    "JsonlAudit",
    "KDiagnostic",
    "MemoryAudit",
    "ObsSummary",
    "Plant",
    "PredictionContext",
    "Predictor",
    "PredictorFailure",
    "PrefixSelector",
    "PrefixStep",
    "Reasoner",
    "ReasonerContext",
    "ResidualConfig",
    "RiskBudgetK",
    "RiskEstimator",
    "Runtime",
    "RuntimeChecks",
    "RuntimeConfig",
    "Selection",
    "TTLGuard",
    "TimingConfig",
    "TransitionGate",
    "UncertaintyK",
    "Validity",
    "build_steps",
    "drive_plant",
    "first_event",
    "prefix_risk",
    "prefix_validity",
    "read_audit",
    "validate_prediction",
    "velocity_residual",
]
