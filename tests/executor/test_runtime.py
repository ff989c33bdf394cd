"""Closed-loop behaviour of the runtime on the point-robot test device."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pointbot import ConstPredictor, Disc, PointBot, ZeroRisk, goal_image

from wavego.executor import (
    ClearanceConfig,
    FixedK,
    HeuristicRiskEstimator,
    JsonlAudit,
    MemoryAudit,
    RiskBudgetK,
    Runtime,
    RuntimeConfig,
    drive_plant,
    read_audit,
)
from wavego.reasoner import initial_task_state
from wavego.robot_spec import Mode
from wavego.types import CommandKind, Subgoal, TaskState, VetoCode


def make(predictor: object, *, k: int = 16, interruption: bool = True, audit: object = None,
         reasoner: object = None, risk: object = None, **cfg: object) -> Runtime:
    config = RuntimeConfig(interruption=interruption, **cfg)  # type: ignore[arg-type]
    return Runtime(predictor=predictor, risk=risk or ZeroRisk(), selector=FixedK(k),  # type: ignore[arg-type]
                   goal_image=goal_image(), task_state=initial_task_state(None),
                   reasoner=reasoner, config=config, audit=audit)  # type: ignore[arg-type]


def first_moving(bot: PointBot) -> float:
    return next(t for t, c in bot.published if c is not None and c.moving)


def test_drives_forward_and_holds_each_step_for_five_ticks() -> None:
    bot = PointBot()
    rt = make(ConstPredictor((0.4, 0.0, 0.0)))
    drive_plant(rt, bot, 60)
    drives = [c for _, c in bot.published if c is not None and c.kind is CommandKind.DRIVE]
    ids = [c.command_id for c in drives]
    assert drives and all(ids.count(i) == 5 for i in set(ids[:-5]))
    assert bot.x > 0.1
    # the drive was zero while waiting for the first rollout (latency 0.12 s)
    assert first_moving(bot) >= rt.config.timing.predictor_latency - 1e-9


APPEAR = 0.3  # the obstacle appears at this time; its first scan is delivered 20 ms later


def _obstacle_run(interruption: bool) -> tuple[PointBot, Runtime]:
    bot = PointBot(obstacles=[Disc(0.70, 0.0, 0.05, appear=APPEAR)])
    # a small estop distance keeps the independent emergency stop out of this comparison
    clearance = ClearanceConfig(estop_distance=0.02)
    rt = make(ConstPredictor((0.8, 0.0, 0.0)), k=4, interruption=interruption,
              clearance=clearance)
    drive_plant(rt, bot, 40)
    return bot, rt


def test_obstacle_with_interruption_stops_within_one_tick_of_delivery() -> None:
    bot, rt = _obstacle_run(True)
    delivered = APPEAR + 0.02
    stops = [r for r in rt.audit.records  # type: ignore[attr-defined]
             if r.kind is CommandKind.STOP and r.veto is VetoCode.CLEARANCE]
    assert stops, "the clearance check must cancel the prefix"
    first = stops[0]
    assert first.obs.lidar_stamp >= APPEAR - 1e-9
    assert first.t - delivered <= 0.02 + 1e-9
    assert rt.counters.cancels[VetoCode.CLEARANCE] >= 1
    published = dict(bot.published)
    stop = published[first.t]
    assert stop is not None and stop.kind is CommandKind.STOP
    # nothing moving was published between the delivery and the stop
    assert not any(c is not None and c.moving for t, c in bot.published
                   if delivered - 1e-9 <= t < first.t)


def test_obstacle_without_interruption_runs_to_prefix_end() -> None:
    bot, rt = _obstacle_run(False)
    recs = rt.audit.records  # type: ignore[attr-defined]
    assert not any(r.veto is VetoCode.CLEARANCE for r in recs)
    first_pid = next(r.prediction_id for r in recs if r.kind is CommandKind.DRIVE)
    offsets = [r.offset for r in recs if r.prediction_id == first_pid and not r.rejected
               and r.kind is CommandKind.DRIVE]
    assert offsets == [0, 1, 2, 3]
    moving_after = [t for t, c in bot.published if c is not None and c.moving
                    and t > APPEAR + 0.02]
    assert moving_after and max(moving_after) > APPEAR + 0.15


def test_emergency_stop_stays_on_without_interruption() -> None:
    bot = PointBot(obstacles=[Disc(0.75, 0.0, 0.05, appear=0.3)])
    rt = make(ConstPredictor((0.5, 0.0, 0.0)), interruption=False)
    drive_plant(rt, bot, 60)
    assert rt.counters.cancels[VetoCode.ESTOP] >= 1
    assert bot.x < 0.75 - 0.05 - 0.35


def test_audit_completeness_jsonl(tmp_path: object) -> None:
    import pathlib

    path = pathlib.Path(str(tmp_path)) / "audit.jsonl"
    bot = PointBot(obstacles=[Disc(1.6, 0.05, 0.1, appear=1.0)])
    with JsonlAudit(path) as audit:
        rt = make(ConstPredictor((0.3, 0.0, 0.05)), k=8, audit=audit)
        drive_plant(rt, bot, 150)
    records = read_audit(path)
    dispatched = [r for r in records if not r.rejected]
    assert len(dispatched) == rt.counters.dispatches
    assert len(records) - len(dispatched) == rt.counters.rejections
    ids = [r.command_id for r in dispatched]
    assert len(ids) == len(set(ids))
    published = {c.command_id for _, c in bot.published if c is not None}
    assert published == set(ids)
    assert [r.seq for r in records] == list(range(1, len(records) + 1))


def test_predictor_raising_fails_closed_and_keeps_running() -> None:
    bot = PointBot()
    rt = make(ConstPredictor(raises=True))
    drive_plant(rt, bot, 50)
    assert rt.counters.predictor_failures[VetoCode.PREDICTOR_FAILED] >= 2
    assert all(c is None or not c.moving for _, c in bot.published)
    assert rt.counters.predictor_calls >= 2


def test_predictor_nan_fails_closed_with_code() -> None:
    good = ConstPredictor()
    bot = PointBot()
    from wavego.executor import PredictionContext

    ctx = PredictionContext(bot.observe(), goal_image(), None, initial_task_state(None), Mode.WALK)
    out = good.predict(ctx)
    assert isinstance(out, dict)
    out["action"] = out["action"].copy()
    out["action"][3, 0] = np.nan
    rt = make(ConstPredictor(raw=out))
    drive_plant(rt, bot, 30)
    assert rt.counters.predictor_failures[VetoCode.PREDICTOR_NONFINITE] >= 1
    assert all(c is None or not c.moving for _, c in bot.published)


def test_risk_budget_selection_end_to_end() -> None:
    bot = PointBot()
    rt = Runtime(predictor=ConstPredictor(), risk=HeuristicRiskEstimator(),
                 selector=RiskBudgetK(0.1), goal_image=goal_image(),
                 task_state=initial_task_state(None), audit=MemoryAudit())
    drive_plant(rt, bot, 60)
    assert rt.counters.k_selected[16] >= 1
    rec = next(r for r in rt.audit.records if r.kind is CommandKind.DRIVE)  # type: ignore[attr-defined]
    assert rec.r_hat is not None and rec.prefix_risk is not None and rec.k_selected == 16


def test_stale_sensing_cancels() -> None:
    bot = PointBot(freeze_lidar_after=0.5)
    rt = make(ConstPredictor((0.3, 0.0, 0.0)))
    drive_plant(rt, bot, 60)
    assert rt.counters.cancels[VetoCode.STALE_SENSING] >= 1


def test_residual_cancels_when_robot_does_not_move() -> None:
    bot = PointBot(accel=0.0)  # the robot is stuck: measured velocity stays zero
    rt = make(ConstPredictor((0.6, 0.0, 0.0)))
    drive_plant(rt, bot, 40)
    assert rt.counters.cancels[VetoCode.RESIDUAL] >= 1


def test_a_robot_still_accelerating_from_rest_is_not_a_residual() -> None:
    """From standstill a robot needs time to reach a fast command (here 1 m/s² towards
    0.6 m/s); lagging within that is not a residual, on any step of the prefix."""
    bot = PointBot(accel=1.0)
    rt = make(ConstPredictor((0.6, 0.0, 0.0)))
    drive_plant(rt, bot, 60)
    assert rt.counters.cancels[VetoCode.RESIDUAL] == 0
    assert bot.x > 0.3


def test_a_robot_blocked_from_rest_is_still_a_residual_within_0_4_s() -> None:
    bot = PointBot(accel=0.0)
    rt = make(ConstPredictor((0.6, 0.0, 0.0)), audit=MemoryAudit())
    drive_plant(rt, bot, 40)
    recs = rt.audit.records  # type: ignore[attr-defined]
    first = next(r.t for r in recs if r.kind is CommandKind.DRIVE)
    cancel = next(r.t for r in recs if r.veto is VetoCode.RESIDUAL)
    assert cancel - first <= 0.4  # 1.2 m/s² reach 0.35 m/s in 0.3 s, then the grace


class ScriptedReasoner:
    def __init__(self, outputs: Sequence[object]) -> None:
        self.outputs = outputs
        self.i = 0

    def update(self, context: object) -> object:
        out = self.outputs[min(self.i, len(self.outputs) - 1)]
        self.i += 1
        return out


def test_task_change_cancels_prefix() -> None:
    chain = initial_task_state(None).dependencies
    approach = TaskState(0.3, 1.0, Subgoal.APPROACH, 0.7, chain)
    reasoner = ScriptedReasoner([initial_task_state(None)] * 4 + [approach])
    bot = PointBot()
    rt = make(ConstPredictor((0.3, 0.0, 0.0)), reasoner=reasoner)
    drive_plant(rt, bot, 100)
    assert rt.counters.cancels[VetoCode.TASK_CHANGED] >= 1
    assert rt.task_state.subgoal is Subgoal.APPROACH


def test_malformed_task_state_keeps_last_valid_and_suspends() -> None:
    valid = initial_task_state(None)
    reasoner = ScriptedReasoner([valid, {"progress": 2.0, "evidence": 0.0, "subgoal": "x"}])
    bot = PointBot()
    rt = make(ConstPredictor((0.2, 0.0, 0.0)), reasoner=reasoner)
    drive_plant(rt, bot, 60)
    assert rt.counters.taskstate_malformed >= 1
    assert rt.suspended
    assert rt.task_state == valid
    recs = [r for r in rt.audit.records if r.veto is VetoCode.TASKSTATE_MALFORMED]  # type: ignore[attr-defined]
    assert recs and all(r.rejected for r in recs)


class _Recorder(ConstPredictor):
    """Keeps every context it was asked to predict from."""

    def __init__(self) -> None:
        super().__init__((0.4, 0.0, 0.0))
        self.contexts: list[object] = []

    def predict(self, context):  # type: ignore[no-untyped-def]
        self.contexts.append(context)
        return super().predict(context)


def test_predictor_gets_a_history_of_command_step_observations_and_actions() -> None:
    rec = _Recorder()
    rt = make(rec, k=4)
    drive_plant(rt, PointBot(), 150)
    first, last = rec.contexts[0], rec.contexts[-1]
    assert first.history == (first.observation,) and first.past_actions == ()
    hist = last.history
    assert len(hist) == rt.config.history and hist[-1] is last.observation
    gaps = np.diff([o.t for o in hist])
    np.testing.assert_allclose(gaps[:-1], rt.config.timing.command_step)  # one per step
    assert 0.0 < gaps[-1] <= rt.config.timing.command_step + 1e-9
    assert len(last.past_actions) == len(hist) - 1
    assert all(len(a) == 4 for a in last.past_actions)
    assert any(a[0] > 0.0 for a in last.past_actions)  # the forward drive that was published
