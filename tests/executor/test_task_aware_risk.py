"""The runtime calls a task-aware risk estimator (`TaskAwareRisk`) with the task state it
holds at each prefix selection, and a plain one as before."""

from __future__ import annotations

import numpy as np
from pointbot import ConstPredictor, PointBot, goal_image

from wavego.executor import FixedK, Runtime, RuntimeConfig, drive_plant
from wavego.reasoner import initial_task_state
from wavego.types import HORIZON, Observation, Prediction, TaskState


class _TaskAware:
    def __init__(self, runtime: list[Runtime]) -> None:
        self.runtime = runtime
        self.seen: list[tuple[TaskState, TaskState]] = []

    def step_risk(self, observation: Observation, prediction: Prediction) -> np.ndarray:
        raise AssertionError("a task-aware estimator is called with c_t")

    def step_risk_for(self, observation: Observation, prediction: Prediction,
                      task_state: TaskState) -> np.ndarray:
        self.seen.append((task_state, self.runtime[0].task_state))
        return np.zeros(HORIZON)


def test_a_task_aware_estimator_gets_the_runtimes_task_state_at_every_selection() -> None:
    holder: list[Runtime] = []
    risk = _TaskAware(holder)
    rt = Runtime(predictor=ConstPredictor((0.3, 0.0, 0.0)), risk=risk, selector=FixedK(4),
                 goal_image=goal_image(), task_state=initial_task_state(None),
                 config=RuntimeConfig())
    holder.append(rt)
    drive_plant(rt, PointBot(), 60)
    assert len(risk.seen) >= 2  # a selection per prefix
    assert all(given is held for given, held in risk.seen)
