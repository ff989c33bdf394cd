"""The wall-clock runtime: workers, deadlines, a tick that never waits, counted overruns.

The plant is the point-robot TEST DEVICE ticked once per wall-clock period (its clock moves
one tick per `send`), so deadlines in observation time are deadlines in ticks."""

from __future__ import annotations

import time
from typing import Any

from pointbot import ConstPredictor, PointBot, ZeroRisk, goal_image

from wavego.executor import FixedK, MemoryAudit, RuntimeConfig
from wavego.executor.protocols import PredictionContext
from wavego.executor.realtime import WallClockConfig, WallClockRuntime, run_ticks
from wavego.reasoner import initial_task_state
from wavego.types import Command, CommandKind, Observation, VetoCode


class _Paced:
    """PointBot as a wall-clock plant: one bot tick per published command."""

    def __init__(self, bot: PointBot, slow_at: int | None = None, slow_s: float = 0.0) -> None:
        self.bot = bot
        self.obs = bot.tick(None)
        self.n = 0
        self.slow_at = slow_at
        self.slow_s = slow_s

    def observe(self) -> Observation:
        self.n += 1
        if self.n == self.slow_at:
            time.sleep(self.slow_s)
        return self.obs

    def send(self, command: Command) -> None:
        self.obs = self.bot.tick(command)


class _Slow(ConstPredictor):
    def __init__(self, sleep_s: float, **kw: Any) -> None:
        super().__init__(**kw)
        self.sleep_s = sleep_s

    def predict(self, context: PredictionContext) -> Any:
        time.sleep(self.sleep_s)
        return super().predict(context)


def _runtime(predictor: object, wall: WallClockConfig | None = None) -> WallClockRuntime:
    return WallClockRuntime(predictor=predictor, risk=ZeroRisk(), selector=FixedK(8),  # type: ignore[arg-type]
                            goal_image=goal_image(), task_state=initial_task_state(None),
                            config=RuntimeConfig(), audit=MemoryAudit(), wall=wall)


def _never(obs: Observation, cmd: Command) -> bool:
    return False


def test_tick_never_waits_on_a_slow_predictor() -> None:
    plant = _Paced(PointBot())
    cmds: list[tuple[float, Command]] = []
    with _runtime(_Slow(0.3)) as rt:
        stats = run_ticks(rt, plant, period=0.02, stop=_never, max_ticks=40,
                          on_tick=lambda o, c: cmds.append((time.monotonic(), c)))
    # a tick took far less than the 0.3 s call: the call ran on the worker
    assert max(stats.durations) < 0.15
    t0 = cmds[0][0]
    first_move = next(t for t, c in cmds if c.moving)
    assert first_move - t0 >= 0.25  # K = 0 (hold) until the rollout arrived
    assert all(c.kind is CommandKind.STOP for t, c in cmds if t < first_move)
    assert rt.predictor_worker.latencies and min(rt.predictor_worker.latencies) >= 0.3


class _StampRisk(ZeroRisk):
    """Records (observation time, rollout stamp) each time a rollout is assessed."""

    def __init__(self) -> None:
        self.seen: list[tuple[float, float]] = []

    def step_risk(self, observation: Any, prediction: Any) -> Any:
        self.seen.append((observation.t, prediction.stamp))
        return super().step_risk(observation, prediction)


def test_rollout_is_stamped_with_the_observation_it_used() -> None:
    plant = _Paced(PointBot())
    first = plant.obs.t
    risk = _StampRisk()
    rt = WallClockRuntime(predictor=_Slow(0.1), risk=risk, selector=FixedK(8),
                          goal_image=goal_image(), task_state=initial_task_state(None),
                          audit=MemoryAudit())
    with rt:
        run_ticks(rt, plant, period=0.02, stop=_never, max_ticks=25)
    assessed_at, stamp = risk.seen[0]
    assert stamp == first  # the observation the request was made on
    assert assessed_at >= first + 0.08  # judged on a newer one, after the call returned


def test_late_prediction_fails_closed_and_the_loop_goes_on() -> None:
    plant = _Paced(PointBot())
    with _runtime(_Slow(1.0), WallClockConfig(predictor_deadline=0.2)) as rt:
        stats = run_ticks(rt, plant, period=0.02, stop=_never, max_ticks=30)
    assert stats.ticks == 30
    assert rt.late_predictions >= 1
    late = [r for r in rt.audit.records if r.veto is VetoCode.PREDICTOR_FAILED]  # type: ignore[attr-defined]
    assert late and "late" in late[0].note
    assert not any(c is not None and c.moving for _, c in plant.bot.published)


def test_crashed_predictor_in_a_worker_fails_closed() -> None:
    plant = _Paced(PointBot())
    with _runtime(ConstPredictor(raises=True)) as rt:
        run_ticks(rt, plant, period=0.02, stop=_never, max_ticks=20)
    assert rt.counters.predictor_failures[VetoCode.PREDICTOR_FAILED] >= 1
    assert not any(c is not None and c.moving for _, c in plant.bot.published)


def test_overrun_is_counted_audited_and_missed_periods_skipped() -> None:
    plant = _Paced(PointBot(), slow_at=5, slow_s=0.07)
    seen = []
    with _runtime(ConstPredictor()) as rt:
        stats = run_ticks(rt, plant, period=0.02, stop=_never, max_ticks=15,
                          on_overrun=seen.append)
    assert len(stats.overruns) >= 1 and seen[0] is stats.overruns[0]
    assert seen[0].tick == 4 and seen[0].skipped >= 2  # 70 ms late: 3 periods missed whole
    periods = [b - a for a, b in zip(stats.starts, stats.starts[1:], strict=False)]
    assert sum(p < 0.005 for p in periods) <= 1  # no burst of catch-up ticks


def test_loop_reports_the_policy_it_ran_under() -> None:
    with _runtime(ConstPredictor()) as rt:
        plain = run_ticks(rt, _Paced(PointBot()), period=0.02, stop=_never, max_ticks=3)
    assert plain.ticks == 3 and plain.realtime.requested is None
    assert not plain.realtime.granted
    with _runtime(ConstPredictor()) as rt:
        fifo = run_ticks(rt, _Paced(PointBot()), period=0.02, stop=_never, max_ticks=3,
                         rt_priority=50)
    # granted where the OS allows it (root, CAP_SYS_NICE); otherwise the loop ran anyway
    assert fifo.ticks == 3 and fifo.realtime.requested == 50
    assert fifo.realtime.granted or fifo.realtime.reason
