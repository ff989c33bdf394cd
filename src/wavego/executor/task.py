"""Task-state tracking: when to ask the reasoner, and what to do with its answer.

The reasoner runs on task-evidence change (a new RGB-D frame, a mode change, the robot
coming to rest or starting, a transition starting or ending), not every tick, and its answer
arrives after a simulated latency: `TimingConfig.reasoner_latency`, or, for a reasoner that
measures its own wall-clock latency (`MeasuredLatency`, e.g. a served VLM), that measured
latency when `TimingConfig.measured_reasoner_latency` is set. A malformed answer is never
adopted: the last valid state is kept and task progression is suspended until a valid one
arrives. A reasoner that raises a `MalformedTaskState` has its field and reason recorded as
given; any other exception is recorded as "reasoner raised".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from wavego.errors import MalformedTaskState
from wavego.executor.config import RuntimeConfig
from wavego.executor.counters import Counters
from wavego.executor.protocols import Reasoner, ReasonerContext
from wavego.types import U8, Observation, TaskState, parse_task_state

_EPS = 1e-9
NOT_DUE = object()  # a pending reasoner call whose answer is not available yet


@runtime_checkable
class MeasuredLatency(Protocol):
    """A reasoner that reports the wall-clock latency (s) of its last call, None if unknown."""

    @property
    def last_latency(self) -> float | None: ...


@dataclass
class _Pending:
    raw: object
    ready_at: float


def call_reasoner(reasoner: Reasoner | None, ctx: ReasonerContext) -> object:
    """``reasoner.update(ctx)``, or the `MalformedTaskState` that stands for its failure."""
    if reasoner is None:
        return MalformedTaskState("reasoner", None, "no reasoner")
    try:
        return reasoner.update(ctx)
    except MalformedTaskState as err:  # a reasoner that says why it has no state
        return err
    except Exception as err:  # a broken reasoner must not stop the controller
        return MalformedTaskState("reasoner", repr(err)[:200], "reasoner raised")


class TaskTracker:
    """Holds the last valid c_t and schedules the reasoner."""

    def __init__(self, reasoner: Reasoner | None, initial: TaskState, goal_image: U8,
                 language: str | None, config: RuntimeConfig, counters: Counters) -> None:
        self._reasoner = reasoner
        self.state = initial
        self.suspended = False
        self._goal = goal_image
        self._language = language
        self._config = config
        self._counters = counters
        self._pending: _Pending | None = None
        self._key: tuple[object, ...] | None = None
        self.goal_cue: float | None = None  # the latest valid rollout's goal cue, if any

    def update(self, obs: Observation) -> MalformedTaskState | None:
        """Adopt a due answer and ask again on new evidence; returns a refusal to record."""
        if self._reasoner is None:
            return None
        refused = None
        pend = self._pending
        if pend is not None:
            raw = self._take(pend, obs)
            if raw is not NOT_DUE:
                self._pending = None
                refused = self._adopt(raw)
        still = obs.proprio.planar_speed <= self._config.gate.max_speed
        key = (obs.rgbd_stamp, obs.mode, obs.proprio.transition_active, still)
        if self._pending is None and key != self._key:
            self._key = key
            ctx = ReasonerContext(obs, self._goal, self._language, self.state,
                                  self._config.terminal_mode, self.goal_cue)
            self._counters.reasoner_calls += 1
            self._pending = self._start(ctx, obs)
        return refused

    def _start(self, ctx: ReasonerContext, obs: Observation) -> _Pending:
        """Simulated time: ask the reasoner now; its answer is due one latency later (the
        wall-clock tracker, `wavego.executor.realtime`, hands the call to a worker)."""
        return _Pending(call_reasoner(self._reasoner, ctx), obs.t + self._latency())

    def _take(self, pend: _Pending, obs: Observation) -> object:
        """The pending answer if it is due at ``obs``, else `NOT_DUE`."""
        return pend.raw if obs.t + _EPS >= pend.ready_at else NOT_DUE

    def _latency(self) -> float:
        """Simulated time until the answer is available."""
        timing = self._config.timing
        if timing.measured_reasoner_latency and isinstance(self._reasoner, MeasuredLatency):
            measured = self._reasoner.last_latency
            if isinstance(measured, float | int) and math.isfinite(measured) and measured >= 0:
                return float(measured)
        return timing.reasoner_latency

    def _adopt(self, raw: object) -> MalformedTaskState | None:
        parsed = raw if isinstance(raw, MalformedTaskState) else parse_task_state(raw)
        if isinstance(parsed, MalformedTaskState):
            self._counters.taskstate_malformed += 1
            self.suspended = True
            return parsed
        self.state = parsed
        self.suspended = False
        return None
