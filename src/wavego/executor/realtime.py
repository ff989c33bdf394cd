"""The multi-rate runtime on a wall clock: the same executor, other scheduling.

`WallClockRuntime` is `Runtime` (the same selectors, checks, gate, TTL and audit records)
with two things changed, and only these:

- the predictor and the reasoner run in worker threads (`Worker`, one per plug-in): a call
  is handed over and the tick goes on; its answer is adopted by the first tick that finds it
  done. A rollout is stamped with the observation it was made from (`validate_prediction`),
  so the reuse checks (`max_prediction_age`, mode, task) and every per-tick check judge it
  against the newest observation before any of it is dispatched; until one is adopted the
  drive is zero (K = 0: hold);
- a call not answered within its deadline (`WallClockConfig`) is late: a late rollout is a
  predictor failure (veto ``predictor_failed``, note ``late``), a late task state a refused
  update (veto ``taskstate_malformed``); the loop goes on and the late answer is dropped.

`run_ticks` is the controller loop: deadline-scheduled on a monotonic clock at the tick
rate, one `Runtime.tick` per period on the plant's latest observation. A tick that ends past
the next deadline is an overrun: counted, handed to ``on_overrun`` (the deploy command
writes each one to its timing log) and the missed periods are skipped, never run in a burst.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

from wavego.errors import ConfigError, MalformedTaskState
from wavego.executor._kernels import warm_up
from wavego.executor.audit import AuditSink
from wavego.executor.config import RuntimeConfig
from wavego.executor.counters import Counters
from wavego.executor.protocols import (
    PredictionContext,
    Predictor,
    Reasoner,
    ReasonerContext,
    RiskEstimator,
)
from wavego.executor.runtime import Runtime, _Pending, _Raised
from wavego.executor.scheduling import NOT_REQUESTED, Grant, normal_policy, realtime
from wavego.executor.selectors import PrefixSelector
from wavego.executor.task import NOT_DUE, TaskTracker, call_reasoner
from wavego.executor.task import _Pending as _TaskPending
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.types import U8, Command, Observation, TaskState


@dataclass(frozen=True)
class WallClockConfig:
    """Deadlines of the asynchronous plug-in calls (seconds of wall-clock time)."""

    predictor_deadline: float = 1.0
    reasoner_deadline: float = 2.0

    def __post_init__(self) -> None:
        for name in ("predictor_deadline", "reasoner_deadline"):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0):
                raise ConfigError(name, value, "must be a positive number of seconds")


class Worker:
    """One daemon thread that runs calls in the order they were handed over."""

    def __init__(self, name: str) -> None:
        # under the normal policy even when started by a real-time tick thread
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=name,
                                        initializer=normal_policy)
        self.latencies: list[float] = []  # wall-clock seconds of each finished call
        self._lock = threading.Lock()

    def submit(self, fn: Callable[[Any], object], arg: Any) -> Future[object]:
        def timed() -> object:
            t0 = time.perf_counter()
            try:
                return fn(arg)
            finally:
                with self._lock:
                    self.latencies.append(time.perf_counter() - t0)
        return self._pool.submit(timed)

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


def _predict(predictor: Predictor) -> Callable[[PredictionContext], object]:
    def call(ctx: PredictionContext) -> object:
        try:
            return predictor.predict(ctx)
        except Exception as err:  # a predictor bug fails closed, as in simulated time
            return _Raised(repr(err)[:200])
    return call


_LATE = object()  # a worker's call past its deadline (cancelled)


def _answer(fut: object, now: float, deadline: float) -> object:
    """A worker call's answer if it is in; `_LATE` (cancelled) once ``now`` reaches
    ``deadline`` without one; `NOT_DUE` before that."""
    if not isinstance(fut, Future):  # pragma: no cover - only futures are stored here
        return fut
    if fut.done():
        return fut.result()
    if now >= deadline:
        fut.cancel()
        return _LATE
    return NOT_DUE


class _AsyncTasks(TaskTracker):
    """`TaskTracker` whose reasoner runs on a worker; a late answer is a refused update."""

    def __init__(self, reasoner: Reasoner | None, initial: TaskState, goal_image: U8,
                 language: str | None, config: RuntimeConfig, counters: Counters,
                 worker: Worker, deadline: float) -> None:
        super().__init__(reasoner, initial, goal_image, language, config, counters)
        self._worker = worker
        self._deadline = deadline
        self.late = 0

    def _start(self, ctx: ReasonerContext, obs: Observation) -> _TaskPending:
        fut = self._worker.submit(lambda c: call_reasoner(self._reasoner, c), ctx)
        return _TaskPending(fut, obs.t + self._deadline)

    def _take(self, pend: _TaskPending, obs: Observation) -> object:
        raw = _answer(pend.raw, obs.t, pend.ready_at)
        if raw is _LATE:
            self.late += 1
            return MalformedTaskState("reasoner", f"{self._deadline} s",
                                      "late: no answer within the deadline")
        return raw


class WallClockRuntime(Runtime):
    """`Runtime` with the predictor and the reasoner on workers and wall-clock deadlines.

    Takes `Runtime`'s arguments plus ``wall`` (`WallClockConfig`); call `close` (or use it
    as a context manager) to stop the workers."""

    def __init__(self, *, predictor: Predictor, risk: RiskEstimator, selector: PrefixSelector,
                 goal_image: U8, task_state: TaskState, reasoner: Reasoner | None = None,
                 language: str | None = None, robot: RobotSpec = DEFAULT_ROBOT,
                 config: RuntimeConfig | None = None, audit: AuditSink | None = None,
                 wall: WallClockConfig | None = None) -> None:
        super().__init__(predictor=predictor, risk=risk, selector=selector,
                         goal_image=goal_image, task_state=task_state, reasoner=reasoner,
                         language=language, robot=robot, config=config, audit=audit)
        self.wall = wall or WallClockConfig()
        warm_up()  # the clearance kernels compile here, not inside the first tick
        self.predictor_worker = Worker("wavego-predictor")
        self.reasoner_worker = Worker("wavego-reasoner")
        self._call = _predict(predictor)
        self._tasks = _AsyncTasks(reasoner, task_state, goal_image, language, self.config,
                                  self.counters, self.reasoner_worker,
                                  self.wall.reasoner_deadline)
        self.late_predictions = 0

    @property
    def late_task_states(self) -> int:
        tasks = self._tasks
        return tasks.late if isinstance(tasks, _AsyncTasks) else 0

    def _start_prediction(self, ctx: PredictionContext, pid: int, obs: Observation) -> _Pending:
        fut = self.predictor_worker.submit(self._call, ctx)
        return _Pending(ctx, pid, fut, obs.t + self.wall.predictor_deadline)

    def _take_prediction(self, pend: _Pending, obs: Observation) -> object:
        raw = _answer(pend.raw, obs.t, pend.ready_at)
        if raw is _LATE:
            self.late_predictions += 1
            return _Raised(f"late: no rollout within {self.wall.predictor_deadline} s")
        return raw

    def close(self) -> None:
        self.predictor_worker.close()
        self.reasoner_worker.close()

    def __enter__(self) -> WallClockRuntime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------- the controller loop


class WirePlant(Protocol):
    """A plant that runs on its own (a robot, a served simulator): the loop reads its latest
    observation and hands it each command; it never advances time itself."""

    def observe(self) -> Observation: ...

    def send(self, command: Command) -> None: ...


@dataclass(frozen=True)
class Overrun:
    """A tick that ended past the next deadline."""

    tick: int
    scheduled: float  # monotonic s the tick was due
    ended: float  # monotonic s it ended
    skipped: int  # periods skipped after it


@dataclass
class LoopStats:
    """What the loop measured: tick start times, tick durations, overruns, and the
    scheduling policy it ran under."""

    period: float
    realtime: Grant = NOT_REQUESTED
    starts: list[float] = field(default_factory=list)
    durations: list[float] = field(default_factory=list)
    overruns: list[Overrun] = field(default_factory=list)

    @property
    def ticks(self) -> int:
        return len(self.starts)

    @property
    def skipped(self) -> int:
        return sum(o.skipped for o in self.overruns)


def run_ticks(runtime: Runtime, plant: WirePlant, *, period: float,
              stop: Callable[[Observation, Command], bool], max_ticks: int,
              on_tick: Callable[[Observation, Command], None] | None = None,
              on_overrun: Callable[[Overrun], None] | None = None,
              clock: Callable[[], float] = time.monotonic,
              rt_priority: int | None = None) -> LoopStats:
    """Tick ``runtime`` on ``plant`` every ``period`` s until ``stop`` says so or
    ``max_ticks`` ticks ran; returns the loop's measurements. With ``rt_priority`` the
    calling thread runs the loop under ``SCHED_FIFO`` at that priority where the OS allows
    it (`wavego.executor.scheduling`; ``stats.realtime`` says whether it did)."""
    if not (math.isfinite(period) and period > 0):
        raise ConfigError("period", period, "must be a positive number of seconds")
    with realtime(rt_priority) as grant:
        return _loop(runtime, plant, LoopStats(period, grant), stop, max_ticks, on_tick,
                     on_overrun, clock)


def _loop(runtime: Runtime, plant: WirePlant, stats: LoopStats,
          stop: Callable[[Observation, Command], bool], max_ticks: int,
          on_tick: Callable[[Observation, Command], None] | None,
          on_overrun: Callable[[Overrun], None] | None,
          clock: Callable[[], float]) -> LoopStats:
    period = stats.period
    due = clock()
    for k in range(max_ticks):
        now = clock()
        if now < due:
            time.sleep(due - now)
        start = clock()
        obs = plant.observe()
        cmd = runtime.tick(obs)
        plant.send(cmd)
        if on_tick is not None:
            on_tick(obs, cmd)
        end = clock()
        stats.starts.append(start)
        stats.durations.append(end - start)
        due += period
        if end > due:  # ended past the next deadline: the next tick starts late
            skipped = int((end - due) // period)  # periods missed whole: not run in a burst
            over = Overrun(k, due - period, end, skipped)
            stats.overruns.append(over)
            if on_overrun is not None:
                on_overrun(over)
            due += skipped * period
        if stop(obs, cmd):
            break
    return stats
