"""The hazard model: R(k) monotone in k, recovery of a known hazard, calibration variants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from risk_helpers import synthetic_hazard

from wavego.errors import ShapeError
from wavego.executor.risk import prefix_risk
from wavego.risk.calibration import KS, cumulative_risk, ece, ece_null, prefix_metrics
from wavego.risk.cues import SCALAR_CUES, STEP_CUES
from wavego.risk.model import (
    HazardModel,
    band_offsets,
    design,
    fit_banded_prefix_platt,
    fit_hazard,
    fit_platt,
    fit_prefix_platt,
    person_period,
)
from wavego.types import HORIZON

W = np.array([0.8, -0.5, 0.3])
BASE = np.linspace(-4.0, -3.0, HORIZON)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=HORIZON, max_size=HORIZON))
def test_prefix_risk_is_monotone_in_k(raw: list[float]) -> None:
    r = np.array(raw)
    risk = cumulative_risk(r)
    assert np.all(np.diff(risk) >= -1e-12)
    assert np.all((risk >= 0) & (risk <= 1))
    np.testing.assert_allclose(risk, prefix_risk(r), atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.2, 3.0), st.floats(-3.0, 3.0))
def test_fitted_model_risk_is_monotone_in_k(seed: int, a: float, b: float) -> None:
    rng = np.random.default_rng(seed)
    f = 5
    model = HazardModel(rng.normal(size=HORIZON), rng.normal(size=f), rng.normal(size=f),
                        rng.uniform(0.5, 2.0, size=f), a, b)
    risk = cumulative_risk(model.hazard(rng.normal(scale=3.0, size=(7, HORIZON, f))))
    assert np.all(np.diff(risk, axis=1) >= -1e-12)


def test_known_hazard_is_recovered_with_small_calibration_error() -> None:
    rng = np.random.default_rng(0)
    x, _, fail_j, n_obs = synthetic_hazard(3000, rng, W, BASE)
    rows, y, off = person_period(x, fail_j, n_obs)
    model = fit_hazard(rows, y, off, l2=0.1)
    xt, true_h, fj, no = synthetic_hazard(3000, np.random.default_rng(1), W, BASE)
    fitted_h = model.hazard(xt)
    assert float(np.abs(fitted_h - true_h).mean()) < 0.01
    true_r, fit_r = cumulative_risk(true_h), cumulative_risk(fitted_h)
    for k in KS:
        assert float(np.abs(fit_r[:, k - 1] - true_r[:, k - 1]).mean()) < 0.03
    metrics = prefix_metrics(fit_r, fj, no)
    assert all(metrics[k].ece < 0.04 for k in KS), {k: metrics[k].ece for k in KS}
    # ... and the effects themselves (standardised features -> original scale)
    np.testing.assert_allclose(model.weights / model.std, W, atol=0.15)


def test_a_miscalibrated_hazard_is_repaired_by_either_calibration() -> None:
    rng = np.random.default_rng(2)
    x, _, fail_j, n_obs = synthetic_hazard(2000, rng, W, BASE)
    truth = HazardModel(BASE, W, np.zeros(3), np.ones(3))
    wrong = truth.with_calibration(0.5, 1.5)  # overconfident risks
    bad = prefix_metrics(cumulative_risk(wrong.hazard(x)), fail_j, n_obs)
    assert max(bad[k].ece for k in KS) > 0.1
    z = truth.raw_logits(x) * 0.5 + 1.5  # what the wrong model outputs, as raw logits
    a, b = fit_prefix_platt(z, fail_j, n_obs, KS)
    fixed = HazardModel(BASE * 0.5 + 1.5, W * 0.5, np.zeros(3), np.ones(3), a, b)
    good = prefix_metrics(cumulative_risk(fixed.hazard(x)), fail_j, n_obs)
    assert max(good[k].ece for k in KS) < 0.04
    rows, y, off = person_period(x, fail_j, n_obs)
    a2, b2 = fit_platt(rows @ (W * 0.5) + (BASE * 0.5 + 1.5)[off], y)
    assert abs(a2 - 2.0) < 0.25 and abs(b2 + 3.0) < 0.5  # inverts the distortion


def test_the_calibrated_null_bounds_a_calibrated_model_and_not_a_biased_one() -> None:
    """ece_null: what a perfectly calibrated model scores at 95 % on these predictions —
    a calibrated sample lands under it about 95 % of the time, a biased one above it."""
    rng = np.random.default_rng(5)
    p = rng.uniform(0.2, 0.8, 600)
    bound = ece_null(p, np.random.default_rng(0))
    assert 0.02 < bound < 0.08  # the noise floor of 600 predictions, not 0
    inside = [ece(p, (rng.random(600) < p).astype(float)) <= bound for _ in range(200)]
    assert 0.88 <= np.mean(inside) <= 0.99
    biased = (rng.random(600) < np.clip(p + 0.12, 0, 1)).astype(float)
    assert ece(p, biased) > bound
    assert ece_null(p, np.random.default_rng(0)) == bound  # seeded: reproducible


def test_band_offsets_shift_each_band_after_the_first() -> None:
    d = band_offsets(np.array([0.5, -1.0]), KS)
    assert d.shape == (HORIZON,)
    assert (d[:4] == 0).all() and (d[4:8] == 0.5).all() and (d[8:] == -1.0).all()
    with pytest.raises(ShapeError, match="shifts"):
        band_offsets(np.zeros(3), KS)
    with pytest.raises(ShapeError, match="calib_offsets"):
        HazardModel(BASE, W, np.zeros(3), np.ones(3), 1.0, 0.0, np.zeros(HORIZON - 1))


def test_the_banded_calibration_repairs_what_one_shift_cannot() -> None:
    """A hazard off by a different amount early and late (the prefix model's k = 8 bias):
    one (a, b) trades R(4) against R(8); a shift per band repairs both, and R(k) stays
    monotone in k."""
    rng = np.random.default_rng(4)
    truth_d = band_offsets(np.array([1.2, 0.4]), KS)
    x, _, fail_j, n_obs = synthetic_hazard(3000, rng, W, BASE + truth_d)
    model = HazardModel(BASE, W, np.zeros(3), np.ones(3))  # knows the effects, not the shift
    z = model.raw_logits(x)
    a, b = fit_prefix_platt(z, fail_j, n_obs, KS)
    plain = prefix_metrics(cumulative_risk(model.with_calibration(a, b).hazard(x)),
                           fail_j, n_obs)
    a2, b2, d = fit_banded_prefix_platt(z, fail_j, n_obs, KS)
    banded = model.with_calibration(a2, b2, d)
    risk = cumulative_risk(banded.hazard(x))
    fixed = prefix_metrics(risk, fail_j, n_obs)
    assert max(plain[k].ece for k in KS) > 0.04, {k: plain[k].ece for k in KS}
    assert max(fixed[k].ece for k in KS) < 0.03, {k: fixed[k].ece for k in KS}
    assert (np.diff(risk, axis=1) >= 0).all()
    assert abs(d[5] - 1.2) < 0.4 and abs(d[12] - 0.4) < 0.4 and d[0] == 0.0
    # the person-period logits see the same shift at their offsets
    rows, _, off = person_period(x, fail_j, n_obs)
    np.testing.assert_allclose(banded.calibrate(rows @ W + BASE[off], off),
                               a2 * (rows @ W + BASE[off]) + b2 + d[off])


def test_person_period_stops_after_the_first_failure_and_at_censoring() -> None:
    x = np.zeros((3, HORIZON, 2))
    rows, y, off = person_period(x, np.array([3, 0, 0]), np.array([16, 16, 5]))
    assert len(rows) == 3 + 16 + 5
    assert y.sum() == 1 and off[np.flatnonzero(y)[0]] == 2


def test_design_has_one_column_per_feature_and_is_finite() -> None:
    rng = np.random.default_rng(3)
    step = rng.normal(size=(4, HORIZON, len(STEP_CUES)))
    step[..., 0] = np.abs(step[..., 0])
    scalar = np.abs(rng.normal(size=(4, len(SCALAR_CUES))))
    from wavego.risk.model import FEATURES

    x = design(step, scalar)
    assert x.shape == (4, HORIZON, len(FEATURES)) and np.isfinite(x).all()



def test_first_window_columns_are_their_feature_at_the_first_stall_offset_only() -> None:
    """A stall is first observable at j = LATE_FROM and judged on the window 1..LATE_FROM:
    each `FIRST_WINDOW` feature gets a column equal to it there and 0 at every other j, and
    the columns before them are those of the earlier list (an older artifact reads them)."""
    from wavego.risk.model import FEATURES, FIRST_WINDOW, LATE_FROM

    rng = np.random.default_rng(4)
    step = rng.normal(size=(3, HORIZON, len(STEP_CUES)))
    step[..., 0] = np.abs(step[..., 0])
    scalar = np.abs(rng.normal(size=(3, len(SCALAR_CUES))))
    x = design(step, scalar)
    j = np.arange(1, HORIZON + 1)
    for name in FIRST_WINDOW:
        first = x[..., FEATURES.index(f"{name}_first")]
        base = x[..., FEATURES.index(name)]
        np.testing.assert_array_equal(first[:, j == LATE_FROM], base[:, j == LATE_FROM])
        assert not first[:, j != LATE_FROM].any()
    assert FEATURES[-len(FIRST_WINDOW):] == tuple(f"{n}_first" for n in FIRST_WINDOW)
    assert x[:, LATE_FROM - 1, FEATURES.index("slow_first")].any()  # not a column of zeros

def test_ece_is_zero_for_perfect_frequencies_and_large_when_wrong() -> None:
    p = np.repeat([0.05, 0.55], 1000)
    y = np.concatenate([np.arange(1000) < 50, np.arange(1000) < 550]).astype(float)
    assert ece(p, y) < 1e-9
    assert ece(1.0 - p, y) > 0.4
