"""Conditional step risk r̂ (eq:step-risk), prefix risk R_t(k) (eq:prefix-risk), and an
explicitly untrained heuristic risk estimator.

The trained, calibrated risk model is `wavego.risk.CalibratedRiskEstimator` (artifact
``checkpoints/risk``, built by ``scripts/make_risk.sh``; docs/risk.md); the closed-loop runner
uses it for the predictor checkpoint it was calibrated for. `HeuristicRiskEstimator` is the
fallback for every other case: it combines the cues eq:step-risk names (world-model
disagreement, action entropy, obstacle proximity, dynamic-scene evidence, mode status, sensor
age) with hand-set weights so that `RiskBudgetK` runs end to end. Its numbers are not
calibrated probabilities; no reported figure should rest on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.errors import InvalidValue
from wavego.executor.protocols import RiskEstimator, TaskAwareRisk
from wavego.types import F64, HORIZON, Observation, Prediction, TaskState


def prefix_risk(step_risk: F64) -> F64:
    """R_t(k) = 1 − Π_{j≤k}(1 − r̂_{t+j}) for every k = 1..H (index k−1)."""
    out: F64 = 1.0 - np.cumprod(1.0 - step_risk, dtype=np.float64)
    return out


def call_step_risk(estimator: RiskEstimator, observation: Observation, prediction: Prediction,
                   task_state: TaskState) -> F64 | InvalidValue:
    """The estimator's r̂ checked (`check_step_risk`): ``step_risk_for`` with c_t where it
    takes it (`TaskAwareRisk`), else ``step_risk``. Exceptions propagate to the caller."""
    if isinstance(estimator, TaskAwareRisk):
        raw = estimator.step_risk_for(observation, prediction, task_state)
    else:
        raw = estimator.step_risk(observation, prediction)
    return check_step_risk(raw, prediction.horizon)


def check_step_risk(raw: Any, horizon: int = HORIZON) -> F64 | InvalidValue:
    """A risk estimator's output as a (H,) array in [0, 1], or why it cannot be used."""
    try:
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        return InvalidValue("step_risk", type(raw).__name__, "not convertible to floats")
    if arr.shape != (horizon,):
        return InvalidValue("step_risk", arr.shape, f"must have shape ({horizon},)")
    if not bool(np.isfinite(arr).all()) or bool((arr < 0).any()) or bool((arr > 1).any()):
        return InvalidValue("step_risk", arr.tolist(), "must be finite and in [0, 1]")
    return arr


@dataclass(frozen=True)
class HeuristicWeights:
    """Hand-set hazard weights (per step) of `HeuristicRiskEstimator`. Not learned."""

    base: float = 0.001
    disagreement: float = 0.1  # per unit of world-model disagreement
    entropy: float = 0.005  # per nat of action entropy
    proximity: float = 0.4  # at zero clearance, decaying linearly to 0 at proximity_scale
    proximity_scale: float = 0.6  # m
    dynamic: float = 0.2  # per unit of the optional "dynamic" cue in Prediction.extra
    mode_change: float = 0.05  # per step whose predicted mode differs from the current one
    sensor_age: float = 0.5  # per second of LiDAR age beyond nominal_age
    nominal_age: float = 0.07  # s
    step_dt: float = 0.1  # s, the command step used to integrate the predicted path


class HeuristicRiskEstimator:
    """Untrained, hand-set default r̂: hazard h_j = Σ w·cue_j, r̂_j = 1 − exp(−h_j).

    The calibrated model of the risk issue replaces it; until then it is a hand-set stand-in.
    Obstacle proximity is the distance from the predicted body centre after each step to the
    nearest LiDAR return, minus half the body length.
    """

    name = "heuristic-untrained"

    def __init__(self, weights: HeuristicWeights | None = None, half_length: float = 0.35) -> None:
        self.weights = weights or HeuristicWeights()
        self._half_length = half_length

    def step_risk(self, observation: Observation, prediction: Prediction) -> F64:
        w = self.weights
        h = prediction.horizon
        hazard = np.full(h, w.base)
        hazard += w.disagreement * prediction.disagreement
        hazard += w.entropy * prediction.action_entropy
        # a step that holds still does what K = 0 (stop and re-sense) would do: proximity
        # and dynamic hazard count on the steps that move, so waiting beside a wall or for
        # a mover to pass is not itself a risk that keeps K = 0 for ever
        moving = _moving(prediction.action, w.step_dt, self._half_length)
        dynamic = prediction.extra.get("dynamic")
        if dynamic is not None:
            hazard += w.dynamic * np.clip(dynamic, 0.0, None) * moving
        changed = np.fromiter((m != observation.mode for m in prediction.mode), bool, h)
        hazard += w.mode_change * changed
        age = observation.t - observation.lidar_stamp
        hazard += w.sensor_age * max(0.0, age - w.nominal_age)
        hazard += w.proximity * self._proximity(observation, prediction) * moving
        risk: F64 = 1.0 - np.exp(-hazard)
        return risk

    def _proximity(self, obs: Observation, pred: Prediction) -> F64:
        """(H,) in [0, 1]: 1 at contact, 0 beyond ``proximity_scale`` of clearance."""
        w = self.weights
        n = obs.lidar.shape[0]
        ranges = obs.lidar.astype(np.float64)
        hit = ranges < obs.lidar_max_range * (1.0 - 1e-6)
        if not bool(hit.any()):
            return np.zeros(pred.horizon)
        ang = 2.0 * math.pi * np.flatnonzero(hit) / n
        px, py = ranges[hit] * np.cos(ang), ranges[hit] * np.sin(ang)  # (P,)
        x, y = _integrate(pred.action, w.step_dt)  # (H,)
        d = np.hypot(px[None, :] - x[:, None], py[None, :] - y[:, None]).min(axis=1)
        gap = d - self._half_length
        prox: F64 = np.clip(1.0 - gap / w.proximity_scale, 0.0, 1.0)
        return prox


_STILL_M = 1e-3  # m (and rad at the footprint's half length) a step moves at most to count still


def _moving(action: F64, dt: float, half_length: float) -> F64:
    """(H,) 1.0 where a step moves the body (translation, or rotation at the footprint's
    end) by more than `_STILL_M`, else 0.0."""
    travel = np.hypot(action[:, 0], action[:, 1]) * dt + np.abs(action[:, 2]) * dt * half_length
    out: F64 = (travel > _STILL_M).astype(np.float64)
    return out


def _integrate(action: F64, dt: float) -> tuple[F64, F64]:
    """Body-centre positions after each step of holding ``action`` rows for ``dt``."""
    theta = np.concatenate(([0.0], np.cumsum(action[:-1, 2] * dt)))  # heading at step start
    c, s = np.cos(theta), np.sin(theta)
    dx = (c * action[:, 0] - s * action[:, 1]) * dt
    dy = (s * action[:, 0] + c * action[:, 1]) * dt
    return np.cumsum(dx), np.cumsum(dy)
