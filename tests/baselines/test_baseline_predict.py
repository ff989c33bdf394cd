"""Every baseline's predictions satisfy the executor's protocol in every mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wavego.baselines import baseline_names
from wavego.baselines.factory import load_predictor
from wavego.baselines.latency import MeasuredPredictor
from wavego.baselines.nwm_cem.predictor import NWMCEMPredictor
from wavego.executor import PredictorFailure, validate_prediction
from wavego.executor.protocols import call_latency
from wavego.predictor.synthetic import synthetic_context
from wavego.robot_spec import DEFAULT_ROBOT, MODES, Mode
from wavego.types import HORIZON, Prediction


@pytest.mark.parametrize("method", baseline_names())
@pytest.mark.parametrize(("n_hist", "mode", "language"), [
    (0, Mode.WHEEL, None), (2, Mode.WALK, "go to the blue panel"), (4, Mode.CROUCH, None)])
def test_predictions_are_valid(method: str, n_hist: int, mode: Mode, language: str | None,
                               tiny_ckpts: dict[str, Path]) -> None:
    pred_fn = load_predictor(str(tiny_ckpts[method]), method)
    ctx = synthetic_context(np.random.default_rng(n_hist), n_hist, max(n_hist - 1, 0),
                            language, mode)
    pred = pred_fn.predict(ctx)
    assert isinstance(pred, Prediction)
    assert pred.latent.shape[0] == HORIZON and pred.action.shape == (HORIZON, 3)
    arrays: list[np.ndarray] = [pred.latent, pred.action, pred.posture, pred.action_entropy,
                                pred.disagreement, *pred.extra.values()]
    for arr in arrays:
        assert np.isfinite(arr).all()
    assert (pred.action_entropy >= 0).all() and (pred.disagreement >= 0).all()
    assert not isinstance(validate_prediction(pred, ctx, 3), PredictorFailure)
    assert all(m in MODES for m in pred.mode)
    for j, m in enumerate(pred.mode):
        lim = DEFAULT_ROBOT.limits[m]
        assert lim.admits(tuple(pred.action[j]))
        if m == ctx.observation.mode:
            assert lim.height[0] - 1e-9 <= pred.posture[j] <= lim.height[1] + 1e-9
    if method == "nwm_cem":  # plans drive only: never a mode change; a spread of futures
        assert set(pred.mode) == {mode} and pred.disagreement.max() > 0
        assert "goal_distance" in pred.extra
    else:  # one head, no latent prediction: persistence, disagreement 0
        assert (pred.disagreement == 0).all()
        assert np.allclose(pred.latent, pred.latent[0])
        assert set(pred.extra) == {"mode_confidence"}


def test_nwm_entropy_is_that_of_the_planner(tiny_ckpts: dict[str, Path]) -> None:
    p = load_predictor(str(tiny_ckpts["nwm_cem"]), "nwm_cem")
    assert isinstance(p, NWMCEMPredictor)
    pred = p.predict(synthetic_context(np.random.default_rng(0), 3, 2))
    res = p.last_plan
    assert res is not None
    mask = np.array(DEFAULT_ROBOT.limits[Mode.WHEEL].mask)
    ent = np.log(np.maximum(res.std, 1e-12) / p.cem.min_std)[:, mask].clip(min=0).sum(-1)
    assert np.allclose(pred.action_entropy, ent)
    assert p.last_latency is not None and p.last_latency > 0 and len(p.latencies) == 1


class _Slow:
    def __init__(self, inner: object, wait: float) -> None:
        self.inner, self.wait = inner, wait

    def predict(self, context: object) -> object:
        import time

        time.sleep(self.wait)
        return self.inner.predict(context)  # type: ignore[attr-defined]


def test_measured_compute_becomes_the_simulated_latency(tiny_ckpts: dict[str, Path]) -> None:
    inner = load_predictor(str(tiny_ckpts["nwm_cem"]), "nwm_cem")
    ctx = synthetic_context(np.random.default_rng(0), 2, 1)
    fast = MeasuredPredictor(inner, floor=0.12)
    assert fast.simulated_latency is None and call_latency(fast, 0.12) == 0.12
    fast.predict(ctx)
    assert fast.last_latency is not None
    assert fast.simulated_latency == max(0.12, fast.last_latency)
    slow = MeasuredPredictor(_Slow(inner, 0.05), floor=0.01)  # type: ignore[arg-type]
    slow.predict(ctx)
    assert call_latency(slow, 0.01) >= 0.05  # what the runtime applies
