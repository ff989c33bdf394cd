"""Prefix selectors: how many of the H predicted commands to execute (eq:adaptive-k).

All selectors share one interface: given the rollout, its step risks r̂ and the validity
G_t(k) of each candidate, return K_t and per-candidate diagnostics. K_t = 0 means "stop
and re-sense". Every selector honours G_t(k), so no selector can dispatch invalid commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from wavego.errors import ConfigError
from wavego.executor.config import CANDIDATES
from wavego.executor.prefix import Validity
from wavego.executor.risk import prefix_risk
from wavego.types import F64, Prediction, VetoCode


@dataclass(frozen=True)
class KDiagnostic:
    """Why candidate k was or was not admissible."""

    k: int
    prefix_risk: float  # R_t(k)
    cue: float  # the selector's own statistic over the first k steps (R_t(k) for risk)
    valid: bool  # G_t(k)
    admissible: bool


@dataclass(frozen=True, eq=False)
class Selection:
    """K_t, per-candidate diagnostics, and the veto when K_t = 0."""

    k: int
    selector: str
    per_k: tuple[KDiagnostic, ...]
    step_risk: F64  # (H,) r̂
    prefix_risk: F64  # (H,) R_t(1..H)
    veto: VetoCode = VetoCode.OK


class PrefixSelector(Protocol):
    """Anything that picks K_t from a rollout, its risks and the candidates' validity."""

    name: str

    def select(self, pred: Prediction, step_risk: F64, validity: tuple[Validity, ...]) -> (
        Selection
    ): ...


def _choose(
    name: str,
    cue_ok: list[tuple[float, bool]],
    step_risk: F64,
    validity: tuple[Validity, ...],
    fail_veto: VetoCode,
) -> Selection:
    """The longest candidate whose cue passes and whose G_t(k) holds, else K = 0."""
    risks = prefix_risk(step_risk)
    per_k = []
    best = 0
    for (cue, ok), v in zip(cue_ok, validity, strict=True):
        admissible = ok and v.valid
        per_k.append(KDiagnostic(v.k, float(risks[v.n - 1]), cue, v.valid, admissible))
        if admissible:
            best = max(best, v.k)
    veto = VetoCode.OK
    if best == 0:
        invalid = [v for v, (_, ok) in zip(validity, cue_ok, strict=True) if ok and not v.valid]
        veto = invalid[0].veto if invalid else fail_veto
    return Selection(best, name, tuple(per_k), step_risk, risks, veto)


class FixedK:
    """Always K = k (if G_t(k) holds, else 0): the fixed-length ablation rows.

    ``k`` must be one of the runtime's candidate lengths ``candidates`` (`RuntimeConfig`'s,
    default 4, 8, 16): any other k could never be selected, and the episode would die at its
    first selection. K = 0 ("stop and re-sense") is the outcome of a failed check, never a
    fixed choice, so ``FixedK(0)`` is refused too."""

    def __init__(self, k: int, candidates: tuple[int, ...] = CANDIDATES) -> None:
        if isinstance(k, bool) or not isinstance(k, int) or k not in candidates:
            raise ConfigError("k", k, f"must be an int among the candidate prefix lengths "
                                      f"{candidates}")
        self.k = k
        self.name = f"fixed{k}"

    def select(self, pred: Prediction, step_risk: F64, validity: tuple[Validity, ...]) -> (
        Selection
    ):
        if self.k not in [v.k for v in validity]:
            raise ConfigError("k", self.k, f"not among the candidates {[v.k for v in validity]}")
        cue_ok = [(float(v.k), v.k == self.k) for v in validity]
        return _choose(self.name, cue_ok, step_risk, validity, VetoCode.INVALID_COMMAND)


class _CueThresholdK:
    """Longest k whose largest per-step cue over the prefix stays at or below θ."""

    name = "cue"

    def __init__(self, threshold: float) -> None:
        if not (math.isfinite(threshold) and threshold >= 0):
            raise ConfigError("threshold", threshold, "must be finite and >= 0")
        self.threshold = threshold

    @staticmethod
    def cue(pred: Prediction) -> F64:
        """The per-step statistic this selector thresholds (subclasses choose it)."""
        return pred.disagreement

    def select(self, pred: Prediction, step_risk: F64, validity: tuple[Validity, ...]) -> (
        Selection
    ):
        cue = self.cue(pred)
        cue_ok = []
        for v in validity:
            peak = float(cue[: v.n].max())
            cue_ok.append((peak, peak <= self.threshold))
        return _choose(self.name, cue_ok, step_risk, validity, VetoCode.RISK_BUDGET)


class EntropyK(_CueThresholdK):
    """Action-entropy-only selection (ablation row "Action entropy only")."""

    name = "entropy"

    @staticmethod
    def cue(pred: Prediction) -> F64:
        return pred.action_entropy


class UncertaintyK(_CueThresholdK):
    """World-model-disagreement-only selection (ablation row "World uncertainty only")."""

    name = "uncertainty"

    @staticmethod
    def cue(pred: Prediction) -> F64:
        return pred.disagreement


class RiskBudgetK:
    """eq:adaptive-k: K_t = max({k ∈ 𝒦 : R_t(k) ≤ δ, G_t(k) = 1} ∪ {0})."""

    name = "risk"

    def __init__(self, delta: float) -> None:
        if not (math.isfinite(delta) and 0.0 <= delta <= 1.0):
            raise ConfigError("delta", delta, "the risk budget δ must lie in [0, 1]")
        self.delta = delta

    def select(self, pred: Prediction, step_risk: F64, validity: tuple[Validity, ...]) -> (
        Selection
    ):
        risks = prefix_risk(step_risk)
        cue_ok = [(float(risks[v.n - 1]), float(risks[v.n - 1]) <= self.delta) for v in validity]
        return _choose(self.name, cue_ok, step_risk, validity, VetoCode.RISK_BUDGET)
