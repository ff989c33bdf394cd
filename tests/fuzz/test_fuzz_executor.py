"""Fuzzing the executor's inputs: raw predictor outputs, observations, task states, and a
runtime driven on the real world by a predictor that returns arbitrary garbage.

Properties: validation returns a `Prediction` or a `PredictorFailure` and never raises;
building an `Observation` either succeeds or raises a typed `InvalidValue`; parsing a task
state returns a `TaskState` or a `MalformedTaskState`; the runtime never raises and never
publishes a command that is non-finite, outside the mode's limits and mask, past its TTL, or
a motion from a rollout that failed validation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from wavego.assembly import runner_risk_weights
from wavego.errors import InvalidValue, MalformedTaskState
from wavego.executor import (
    HeuristicRiskEstimator,
    MemoryAudit,
    PredictionContext,
    RiskBudgetK,
    Runtime,
    validate_prediction,
)
from wavego.executor.validation import RAW_KEYS, PredictorFailure
from wavego.reasoner import initial_task_state
from wavego.robot_spec import DEFAULT_ROBOT, MODES, Mode
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import make_suite
from wavego.sim.plant import SimPlant
from wavego.types import HORIZON, Observation, Prediction, Proprio, parse_task_state

FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
DTYPES = st.sampled_from([np.float64, np.float32, np.float16, np.int64, np.uint8, np.bool_])
SHAPES = st.one_of(st.just((HORIZON,)), st.just((HORIZON, 3)), st.just((HORIZON, 4)),
                   hnp.array_shapes(min_dims=0, max_dims=3, max_side=18))


def _array(shape: tuple[int, ...], dtype: Any, fill: float) -> np.ndarray:
    if np.dtype(dtype).kind != "f" and not (math.isfinite(fill) and abs(fill) < 1e6):
        fill = 0.0
    with np.errstate(all="ignore"):  # float16 overflows to inf: that is the point
        return np.full(shape, fill).astype(dtype)


ARRAYS = st.builds(_array, SHAPES, DTYPES, FLOATS)
JUNK = st.one_of(st.none(), st.integers(), FLOATS, st.text(max_size=5),
                 st.lists(FLOATS, max_size=17), st.sampled_from(list(Mode)))
VALUES = st.one_of(ARRAYS, JUNK)


def _good_raw(drive: tuple[float, float, float] = (0.3, 0.0, 0.0),
              mode: Mode = Mode.WHEEL) -> dict[str, Any]:
    h = HORIZON
    return {"latent": np.zeros((h, 4), np.float32), "action": np.tile(np.array(drive), (h, 1)),
            "posture": np.full(h, 0.33), "mode": (mode,) * h,
            "action_entropy": np.full(h, 0.5), "disagreement": np.zeros(h)}


RAW = st.one_of(
    st.dictionaries(st.sampled_from([*RAW_KEYS, "extra", "bogus"]), VALUES, max_size=8),
    st.builds(lambda key, value: {**_good_raw(), key: value},
              st.sampled_from([*RAW_KEYS, "extra"]), VALUES),
    JUNK,
)


@pytest.fixture(scope="module")
def ctx() -> PredictionContext:
    obs = _observation(np.zeros((4, 4, 3), np.uint8), np.full((4, 4), 5.0, np.float32),
                       np.full(16, 8.0, np.float32), 1.0)
    return PredictionContext(obs, np.zeros((4, 4, 3), np.uint8), None,
                             initial_task_state(None), Mode.WHEEL)


def _observation(rgb: Any, depth: Any, lidar: Any, t: Any, stamp: Any = 0.9,
                 speed: Any = 0.0) -> Observation:
    prop = Proprio(vx=speed, vy=0.0, wz=0.0, body_height=0.33, roll=0.0, pitch=0.0,
                   mode=Mode.WHEEL, stamp=0.95)
    return Observation(t=t, rgb=rgb, depth=depth, rgbd_stamp=stamp, lidar=lidar,
                       lidar_stamp=stamp, lidar_max_range=8.0, proprio=prop)


@FUZZ
@given(RAW)
def test_validation_never_raises(ctx: PredictionContext, raw: Any) -> None:
    out = validate_prediction(raw, ctx, 1)
    assert isinstance(out, Prediction | PredictorFailure)
    if isinstance(out, Prediction):
        assert np.isfinite(out.action).all() and out.action.shape == (HORIZON, 3)


@FUZZ
@given(st.one_of(ARRAYS, JUNK), st.one_of(ARRAYS, JUNK), st.one_of(ARRAYS, JUNK), FLOATS,
       FLOATS)
def test_observation_is_valid_or_a_typed_error(rgb: Any, depth: Any, lidar: Any, t: float,
                                               stamp: float) -> None:
    try:
        obs = _observation(rgb, depth, lidar, t, stamp)
    except InvalidValue:
        return
    assert math.isfinite(obs.t) and obs.lidar.dtype == np.float32 and not obs.lidar.flags.writeable


TASK = st.one_of(
    st.dictionaries(st.sampled_from(["progress", "evidence", "subgoal", "confidence",
                                     "dependencies", "extra"]),
                    st.one_of(JUNK, st.lists(st.one_of(st.text(max_size=12), JUNK), max_size=6),
                              st.sampled_from(["explore", "approach", "stop", "done"])),
                    max_size=6),
    st.builds(lambda k, v: {**initial_task_state(Mode.CROUCH).to_dict(), k: v},
              st.sampled_from(["progress", "evidence", "subgoal", "confidence",
                               "dependencies"]),
              st.one_of(JUNK, st.lists(st.one_of(st.text(max_size=12), JUNK), max_size=6))),
    JUNK,
)


@FUZZ
@given(TASK)
def test_task_state_parse_never_raises(raw: Any) -> None:
    out = parse_task_state(raw)
    assert isinstance(out, MalformedTaskState) or out.subgoal in out.dependencies or (
        not out.dependencies)


# ------------------------------------------------------------------ the runtime on the world

class _Garbage:
    """A predictor whose every answer is drawn by hypothesis (a good rollout now and then)."""

    def __init__(self, answers: list[Any]) -> None:
        self._answers = answers
        self.calls = 0
        self.valid: set[int] = set()

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]:
        self.calls += 1
        answer = self._answers[(self.calls - 1) % len(self._answers)]
        if answer == "good":
            answer = _good_raw(mode=context.mode)
        if not isinstance(validate_prediction(answer, context, self.calls), PredictorFailure):
            self.valid.add(self.calls)
        if answer == "raise":
            raise RuntimeError("fuzzed predictor crash")
        return answer  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def plant() -> SimPlant:
    env = ImageNavEnv()
    env.reset(seed=0, options={"episode": make_suite("id", 1, 0)[0]})
    assert env.world is not None
    return SimPlant(env.world, warmup=False)


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.one_of(RAW, st.just("good"), st.just("raise")), min_size=1, max_size=6))
def test_runtime_never_publishes_an_unsafe_command(plant: SimPlant, answers: list[Any]) -> None:
    predictor = _Garbage(answers)
    audit = MemoryAudit()
    runtime = Runtime(predictor=predictor, risk=HeuristicRiskEstimator(runner_risk_weights()),
                      selector=RiskBudgetK(0.5), goal_image=np.zeros((64, 64, 3), np.uint8),
                      task_state=initial_task_state(None), audit=audit)
    obs = plant.tick(None)
    for _ in range(40):
        cmd = runtime.tick(obs)
        assert all(math.isfinite(v) for v in cmd.drive)
        assert not cmd.expired(obs.t)
        if cmd.moving:
            assert DEFAULT_ROBOT.limits[plant.world.mode].admits(cmd.drive)
            assert cmd.prediction_id in predictor.valid
            assert not obs.proprio.transition_active
        obs = plant.tick(cmd)
    assert audit.records  # every refusal left a record
    assert {m.value for m in MODES} >= {r.obs.mode for r in audit.records}
