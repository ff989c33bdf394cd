"""The untrained heuristic r̂: waiting beside a wall or for a mover is not itself a hazard."""

from __future__ import annotations

import numpy as np

from wavego.executor import HeuristicRiskEstimator
from wavego.executor.validation import validate_prediction
from wavego.reasoner import initial_task_state
from wavego.robot_spec import Mode
from wavego.types import Observation, Prediction, Proprio


def _obs_with_wall(gap: float) -> Observation:
    ranges = np.full(360, 8.0, np.float32)
    ranges[355:] = ranges[:6] = 0.35 + gap  # a wall just ahead
    prop = Proprio(vx=0.0, vy=0.0, wz=0.0, body_height=0.34, roll=0.0, pitch=0.0,
                   mode=Mode.WALK, stamp=1.0)
    return Observation(t=1.0, rgb=np.zeros((4, 4, 3), np.uint8),
                       depth=np.ones((4, 4), np.float32), rgbd_stamp=1.0, lidar=ranges,
                       lidar_stamp=1.0, lidar_max_range=8.0, proprio=prop)


def _prediction(drive: tuple[float, float, float], dynamic: float) -> Prediction:
    h = 16
    raw = {"latent": np.zeros((h, 4), np.float32), "action": np.tile(np.array(drive), (h, 1)),
           "posture": np.full(h, 0.34), "mode": (Mode.WALK,) * h,
           "action_entropy": np.zeros(h), "disagreement": np.zeros(h),
           "extra": {"dynamic": np.full(h, dynamic)}}
    obs = _obs_with_wall(0.05)

    class _Ctx:
        observation = obs
        mode = Mode.WALK
        task_state = initial_task_state(None)

    pred = validate_prediction(raw, _Ctx(), 1)  # type: ignore[arg-type]
    assert isinstance(pred, Prediction)
    return pred


def test_holding_still_beside_a_wall_and_a_mover_adds_no_proximity_or_mover_hazard() -> None:
    est = HeuristicRiskEstimator()
    obs = _obs_with_wall(0.05)
    still = est.step_risk(obs, _prediction((0.0, 0.0, 0.0), dynamic=1.0))
    moving = est.step_risk(obs, _prediction((0.3, 0.0, 0.0), dynamic=1.0))
    assert np.all(still < 0.01)  # base hazard only
    assert np.all(moving > 0.2)  # driving at the wall with a mover about: high
