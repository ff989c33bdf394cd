"""Distribution-free budgets: choose δ so the failure rate of the selected prefixes is bounded.

The paper offers δ only as an estimated budget. Here the selection rule of eq:adaptive-k
(without the validity test: K(δ) = max{k ∈ 𝒦 : R_t(k) ≤ δ} ∪ {0}) is applied offline to
calibration units with observed outcomes, giving a loss L_i(δ) ∈ [0, 1] per unit — the share
of its replanning times whose selected prefix failed (K = 0 never fails; an outcome that
was not observed counts as a failure, conservatively). L is non-decreasing in δ because a
larger budget only lengthens prefixes. With n exchangeable units:

* **learn-then-test** (`learn_then_test`): Hoeffding–Bentkus p-values for H_δ: E[L(δ)] > α,
  tested in increasing δ (fixed-sequence, no multiplicity correction needed); the largest δ
  of the rejected run gives P(E[L(δ̂)] ≤ α) ≥ 1 − ε (Angelopoulos et al., "Learn then Test").
* **conformal risk control** (`conformal_risk_control`): δ̂ = max{δ : n/(n+1) · L̄_n(δ) +
  1/(n+1) ≤ α} gives E[L_{n+1}(δ̂)] ≤ α in expectation (Angelopoulos et al., 2022).

Units are episodes in the CLI (replanning times inside one episode are not exchangeable).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.stats import binom

from wavego.errors import ConfigError
from wavego.risk.calibration import KS
from wavego.types import F64


def select_k(risk: F64, delta: float, ks: tuple[int, ...] = KS) -> np.ndarray:
    """K(δ) per record from R_t(k) (R, H): the longest k with R_t(k) <= δ, else 0."""
    out = np.zeros(risk.shape[0], np.int64)
    for k in ks:
        out = np.where(risk[:, k - 1] <= delta + 1e-15, k, out)
    return out


def prefix_losses(risk: F64, fail_j: np.ndarray, n_obs: np.ndarray, deltas: F64,
                  ks: tuple[int, ...] = KS) -> F64:
    """(R, D) loss 1{the prefix K(δ) failed} per record and δ (unknown outcome: 1)."""
    out = np.zeros((risk.shape[0], len(deltas)))
    for d, delta in enumerate(deltas):
        k = select_k(risk, float(delta), ks)
        failed = (fail_j >= 1) & (fail_j <= k)
        unknown = (k > 0) & ~failed & (n_obs < k)
        out[:, d] = (failed | unknown).astype(np.float64)
    return out


def unit_losses(losses: F64, groups: np.ndarray | None) -> F64:
    """Mean loss per unit (rows of the same group), or the rows themselves without groups."""
    if groups is None:
        return losses
    keys, inv = np.unique(groups, return_inverse=True)
    sums = np.zeros((len(keys), losses.shape[1]))
    np.add.at(sums, inv, losses)
    counts = np.bincount(inv, minlength=len(keys))[:, None]
    out: F64 = sums / counts
    return out


def _h1(a: float, b: float) -> float:
    a = min(max(a, 1e-12), 1 - 1e-12)
    return a * math.log(a / b) + (1 - a) * math.log((1 - a) / (1 - b))


def hb_p_value(mean_loss: float, n: int, alpha: float) -> float:
    """Hoeffding–Bentkus p-value of H0: E[L] > α from the mean of n losses in [0, 1]."""
    if mean_loss >= alpha:
        return 1.0
    hoeffding = math.exp(-n * _h1(mean_loss, alpha))
    bentkus = math.e * float(binom.cdf(math.ceil(n * mean_loss), n, alpha))
    return min(hoeffding, bentkus, 1.0)


@dataclass(frozen=True)
class BudgetChoice:
    """The δ a distribution-free rule picked, and what it rests on."""

    method: str
    alpha: float  # the bound on the expected prefix failure rate
    epsilon: float  # 1 − confidence (0 for the in-expectation rule)
    delta: float | None  # None: no δ of the grid satisfies the rule (use K = 0 only)
    n_units: int
    calib_rate: float | None  # mean unit loss at δ̂ on the calibration units

    def to_dict(self) -> dict[str, float | int | str | None]:
        return asdict(self)


def _check(alpha: float, epsilon: float, units: F64, deltas: F64) -> None:
    if not 0 < alpha < 1:
        raise ConfigError("alpha", alpha, "must lie in (0, 1)")
    if not 0 <= epsilon < 1:
        raise ConfigError("epsilon", epsilon, "must lie in [0, 1)")
    if units.ndim != 2 or units.shape[1] != len(deltas) or units.shape[0] < 1:
        raise ConfigError("units", units.shape, f"must be (n >= 1, {len(deltas)})")
    if np.any(np.diff(deltas) <= 0):
        raise ConfigError("deltas", deltas.tolist(), "must be increasing")


def learn_then_test(units: F64, deltas: F64, alpha: float, epsilon: float) -> BudgetChoice:
    """Fixed-sequence LTT over increasing δ with Hoeffding–Bentkus p-values."""
    _check(alpha, epsilon, units, deltas)
    n = units.shape[0]
    best: int | None = None
    for d in range(len(deltas)):
        if hb_p_value(float(units[:, d].mean()), n, alpha) > epsilon:
            break
        best = d
    return BudgetChoice("learn-then-test (Hoeffding-Bentkus)", alpha, epsilon,
                        None if best is None else float(deltas[best]), n,
                        None if best is None else float(units[:, best].mean()))


def conformal_risk_control(units: F64, deltas: F64, alpha: float) -> BudgetChoice:
    """CRC with a loss bounded by 1: the largest δ with (n L̄ + 1)/(n + 1) <= α."""
    _check(alpha, 0.0, units, deltas)
    n = units.shape[0]
    ok = (n * units.mean(axis=0) + 1.0) / (n + 1.0) <= alpha
    best: int | None = None
    for d in range(len(deltas)):  # the loss is monotone: take the leading run
        if not ok[d]:
            break
        best = d
    return BudgetChoice("conformal risk control", alpha, 0.0,
                        None if best is None else float(deltas[best]), n,
                        None if best is None else float(units[:, best].mean()))


def rate_at(units: F64, deltas: F64, delta: float | None) -> float:
    """Mean unit loss at ``delta`` (a grid value; None: K = 0 always, loss 0)."""
    if delta is None:
        return 0.0
    d = int(np.argmin(np.abs(deltas - delta)))
    return float(units[:, d].mean())
