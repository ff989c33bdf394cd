"""The distribution-free budgets hold on synthetic exchangeable data at the stated rate."""

from __future__ import annotations

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.risk.conformal import (
    conformal_risk_control,
    hb_p_value,
    learn_then_test,
    prefix_losses,
    select_k,
    unit_losses,
)

DELTAS = np.linspace(0.0, 1.0, 41)
ALPHA, EPS = 0.15, 0.1


def _units(n: int, rng: np.random.Generator) -> np.ndarray:
    """Exchangeable units: a deliberately miscalibrated risk score s (the model says s, the
    truth fails with probability s**0.5 for a prefix chosen at budget >= s)."""
    s = rng.random(n)
    fails = rng.random(n) < np.sqrt(s)
    # loss(δ) = 1{prefix selected (s <= δ) and failed}: non-decreasing in δ
    return ((s[:, None] <= DELTAS[None, :]) & fails[:, None]).astype(float)


def test_learn_then_test_bound_holds_at_the_stated_confidence() -> None:
    rng = np.random.default_rng(0)
    true_risk = _units(100_000, rng).mean(axis=0)  # E[L(δ)] per grid value
    violations, picked = 0, 0
    trials = 200
    for _ in range(trials):
        choice = learn_then_test(_units(300, rng), DELTAS, ALPHA, EPS)
        if choice.delta is not None:
            picked += 1
            violations += bool(true_risk[np.argmin(np.abs(DELTAS - choice.delta))] > ALPHA)
    assert picked > trials // 2  # it is not vacuous
    assert violations / trials <= EPS  # P(E[L(δ̂)] > α) <= ε


def test_conformal_risk_control_holds_in_expectation() -> None:
    rng = np.random.default_rng(1)
    losses = []
    for _ in range(400):
        cal, test = _units(100, rng), _units(1, rng)
        choice = conformal_risk_control(cal, DELTAS, ALPHA)
        d = 0 if choice.delta is None else int(np.argmin(np.abs(DELTAS - choice.delta)))
        losses.append(0.0 if choice.delta is None else float(test[0, d]))
    # E[L_{n+1}] <= α; 400 Bernoulli draws: allow 3 standard errors
    assert float(np.mean(losses)) <= ALPHA + 3 * np.sqrt(ALPHA * (1 - ALPHA) / 400)


def test_an_unattainable_bound_picks_no_budget() -> None:
    units = np.ones((50, len(DELTAS)))
    units[:, 0] = 0.0
    units[:, 1:] = 1.0
    assert learn_then_test(units[:, 1:], DELTAS[1:], 0.1, 0.1).delta is None
    assert hb_p_value(0.5, 100, 0.1) == 1.0 and hb_p_value(0.0, 200, 0.1) < 1e-6


def test_prefix_losses_follow_the_selection_rule_and_are_monotone() -> None:
    risk = np.tile(np.linspace(0.01, 0.5, 16), (3, 1))
    assert list(select_k(risk, 0.05)) == [0, 0, 0]
    assert list(select_k(risk, risk[0, 7])) == [8, 8, 8]
    fail_j, n_obs = np.array([6, 0, 12]), np.array([16, 16, 10])
    losses = prefix_losses(risk, fail_j, n_obs, DELTAS)
    assert np.all(np.diff(losses, axis=1) >= 0)
    k16 = losses[:, -1]
    assert list(k16) == [1.0, 0.0, 1.0]  # failed; survived; unobserved past 10 counts as failed
    grouped = unit_losses(losses, np.array([0, 0, 1]))
    assert grouped.shape == (2, len(DELTAS)) and grouped[0, -1] == 0.5


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        learn_then_test(np.zeros((5, 3)), np.array([0.1, 0.2, 0.3]), 1.5, 0.1)
    with pytest.raises(ConfigError, match="deltas"):
        conformal_risk_control(np.zeros((5, 3)), np.array([0.3, 0.2, 0.1]), 0.1)
