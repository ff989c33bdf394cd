"""The risk artifact: round trip, tamper and garbage refused, the estimator in the runner."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from risk_helpers import observation, prediction, ring_scan

from wavego._atomic import sha256_file
from wavego.assembly import (
    FALLBACK_THRESHOLDS,
    RunConfig,
    make_risk_estimator,
    make_selector,
    resolved_threshold,
)
from wavego.executor import HeuristicRiskEstimator, RiskBudgetK
from wavego.executor.risk import check_step_risk
from wavego.risk.artifact import (
    CalibratedRiskEstimator,
    RiskArtifact,
    RiskArtifactError,
    load_risk_artifact,
    save_risk_artifact,
)
from wavego.risk.cues import CueConfig
from wavego.risk.labels import FailureConfig
from wavego.risk.model import FEATURES, HazardModel
from wavego.types import HORIZON

CKPT = Path("checkpoints/predictor")


def _artifact(predictor_id: str = "0" * 64) -> RiskArtifact:
    rng = np.random.default_rng(0)
    f = len(FEATURES)
    model = HazardModel(np.linspace(-4, -2, HORIZON), rng.normal(scale=0.3, size=f),
                        np.zeros(f), np.ones(f), 1.1, -0.2)
    return RiskArtifact(model, CueConfig(), FailureConfig(), predictor_id,
                        {"delta": 0.07, "entropy_threshold": 4.5,
                         "uncertainty_threshold": 0.002}, {"note": "test"})


def test_round_trip_and_the_estimator_output_is_valid(tmp_path: Path) -> None:
    save_risk_artifact(tmp_path, _artifact())
    art = load_risk_artifact(tmp_path)
    np.testing.assert_array_equal(art.model.weights, _artifact().model.weights)
    assert art.thresholds["delta"] == 0.07 and art.failure == FailureConfig()
    est = CalibratedRiskEstimator(art)
    obs = observation(1.0, ring_scan([(1.2, 0.0, 0.3)]))
    r = check_step_risk(est.step_risk(obs, prediction(1.0)))
    assert not isinstance(r, Exception) and r.shape == (HORIZON,)


def test_the_banded_shifts_round_trip_and_change_the_hazard(tmp_path: Path) -> None:
    art = _artifact()
    d = np.r_[np.zeros(4), np.full(4, 0.7), np.full(HORIZON - 8, -0.3)]
    banded = RiskArtifact(art.model.with_calibration(1.1, -0.2, d), art.cues, art.failure,
                          art.predictor_id, art.thresholds, art.info)
    save_risk_artifact(tmp_path / "b", banded)
    back = load_risk_artifact(tmp_path / "b")
    assert back.model.calib_offsets is not None
    np.testing.assert_array_equal(back.model.calib_offsets, d)
    x = np.random.default_rng(1).normal(size=(HORIZON, len(FEATURES)))
    np.testing.assert_array_equal(back.model.hazard(x), banded.model.hazard(x))
    assert not np.allclose(back.model.hazard(x)[4:], art.model.hazard(x)[4:])
    save_risk_artifact(tmp_path / "plain", art)  # the plain calibration: no shifts written
    assert "calib_offsets" not in json.loads((tmp_path / "plain" / "risk.json").read_text())[
        "model"]
    assert load_risk_artifact(tmp_path / "plain").model.calib_offsets is None


@pytest.mark.parametrize("damage", ["tamper", "garbage", "shape", "manifest", "format"])
def test_a_damaged_artifact_is_refused_with_a_typed_error(tmp_path: Path, damage: str) -> None:
    save_risk_artifact(tmp_path, _artifact())
    body = json.loads((tmp_path / "risk.json").read_text())
    if damage == "tamper":
        body["model"]["calib_b"] = 5.0
        (tmp_path / "risk.json").write_text(json.dumps(body))
    elif damage == "garbage":
        (tmp_path / "risk.json").write_bytes(b"\x80\x04not json")
    elif damage == "manifest":
        (tmp_path / "manifest.json").write_text("[]")
    else:
        if damage == "shape":
            body["model"]["weights"] = [1.0, 2.0]
        else:
            body["format"] = "pickle"
        (tmp_path / "risk.json").write_text(json.dumps(body))
        manifest = json.loads((tmp_path / "manifest.json").read_text())
        manifest["files"]["risk.json"] = sha256_file(tmp_path / "risk.json")
        (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(RiskArtifactError):
        load_risk_artifact(tmp_path)


def test_the_runner_uses_the_artifact_only_for_its_own_predictor(tmp_path: Path) -> None:
    ours = tmp_path / "ours"
    save_risk_artifact(ours, _artifact(sha256_file(CKPT / "manifest.json")))
    learned = RunConfig(predictor="learned", risk_artifact=str(ours))
    assert isinstance(make_risk_estimator(learned), CalibratedRiskEstimator)
    sel = make_selector(RunConfig(predictor="learned", risk_artifact=str(ours)))
    assert isinstance(sel, RiskBudgetK) and sel.delta == 0.07
    assert resolved_threshold(learned, "entropy_threshold") == 4.5
    assert resolved_threshold(RunConfig(predictor="learned", risk_artifact=str(ours),
                                        delta=0.3), "delta") == 0.3
    reference = RunConfig(predictor="reference", risk_artifact=str(ours))
    assert isinstance(make_risk_estimator(reference), HeuristicRiskEstimator)
    assert resolved_threshold(reference, "delta") == FALLBACK_THRESHOLDS["delta"]
    other = tmp_path / "other"
    save_risk_artifact(other, _artifact("f" * 64))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = make_risk_estimator(RunConfig(predictor="learned", risk_artifact=str(other)))
    assert isinstance(est, HeuristicRiskEstimator) and caught
    missing = RunConfig(predictor="learned", risk_artifact=str(tmp_path / "none"))
    assert isinstance(make_risk_estimator(missing), HeuristicRiskEstimator)
