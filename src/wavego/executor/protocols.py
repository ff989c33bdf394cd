"""The plug-in protocols: predictor, risk estimator, reasoner, and the plant being driven.

Anything implementing them plugs in (our model, a baseline, a user's model, the simulator
adapter, a test device). The executor never imports an implementation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from wavego.robot_spec import Mode
from wavego.types import F64, U8, Command, Observation, Prediction, TaskState

Action4 = tuple[float, float, float, float]  # vx, vy, wz, body-height target


@dataclass(frozen=True, eq=False)
class PredictionContext:
    """C_t of eq:world-action as the executor can supply it.

    ``history`` holds the last observations sampled once per command step, oldest first,
    ending with ``observation`` (up to `RuntimeConfig.history` of them; fewer at the start of
    an episode); ``past_actions[i]`` is the command published over the interval from
    ``history[i]`` to ``history[i + 1]`` (eq:motion-token: h + 1 observations, h actions)."""

    observation: Observation
    goal_image: U8  # (H, W, 3)
    language: str | None
    task_state: TaskState
    mode: Mode
    history: tuple[Observation, ...] = ()
    past_actions: tuple[Action4, ...] = ()


@dataclass(frozen=True, eq=False)
class ReasonerContext:
    """Evidence for the semantic reasoner: observation, goal, previous state, capabilities."""

    observation: Observation
    goal_image: U8
    language: str | None
    previous: TaskState
    terminal_mode: Mode | None
    # the latest rollout's own estimate that the goal region is reached now (its cue
    # ``extra["goal"][0]``, in [0, 1]), when the predictor provides one: the paper's
    # terminal-event annotation, learned; None when no predictor offers it
    goal_cue: float | None = None


class Predictor(Protocol):
    """W_θ: context → H steps. May return a `Prediction` or a raw mapping of arrays with keys
    latent, action, posture, mode, action_entropy, disagreement and optional extra (a
    mapping of (H,) cues); the runtime validates either and fails closed on bad output. The
    simulated latency is `TimingConfig.predictor_latency`."""

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]: ...


@runtime_checkable
class SimulatedLatency(Protocol):
    """A predictor that says how long its last call took in simulated time (s), None if it
    does not know: a simulated slow model, a fault injector. The runtime then makes the
    rollout available after that latency instead of `TimingConfig.predictor_latency`."""

    @property
    def simulated_latency(self) -> float | None: ...


def call_latency(plugin: object, default: float) -> float:
    """The simulated latency of the call just made to ``plugin``: its own finite, non-negative
    `SimulatedLatency` when it offers one, else ``default``."""
    if isinstance(plugin, SimulatedLatency):
        value = plugin.simulated_latency
        if isinstance(value, float | int) and not isinstance(value, bool) and (
                math.isfinite(value) and value >= 0):
            return float(value)
    return default


class RiskEstimator(Protocol):
    """r̂_{t+j} for j = 1..H (eq:step-risk): shape (H,), values in [0, 1]."""

    def step_risk(self, observation: Observation, prediction: Prediction) -> F64: ...


@runtime_checkable
class TaskAwareRisk(Protocol):
    """A `RiskEstimator` that also reads c_t (eq:step-risk's cues known at t include the task
    state): the runtime calls ``step_risk_for`` with the task state it holds instead of
    ``step_risk`` (`wavego.executor.risk.call_step_risk`) — so a subclass of such an
    estimator that overrides only ``step_risk`` is not what the runtime calls."""

    def step_risk_for(self, observation: Observation, prediction: Prediction,
                      task_state: TaskState) -> F64: ...


class Reasoner(Protocol):
    """c_t from evidence (eq:semantic-state). May return a `TaskState` or an untrusted
    mapping; the runtime parses it and keeps the last valid state when it is malformed."""

    def update(self, context: ReasonerContext) -> TaskState | Mapping[str, object]: ...


class Plant(Protocol):
    """What the runtime drives: the simulator adapter, a real robot bridge, a test device.

    ``tick`` applies ``command`` (None: nothing published this tick; the plant's TTL guard
    decides), advances exactly one controller tick in simulated time and returns the
    observation assembled from the sensor data delivered by then.
    """

    @property
    def now(self) -> float: ...

    def tick(self, command: Command | None) -> Observation: ...
