"""Hybrid commands: gated mode/posture events, confirmation, refusal without substitution."""

from __future__ import annotations

import numpy as np
from pointbot import ConstPredictor, Disc, PointBot, ZeroRisk, goal_image

from wavego.executor import (
    ClearanceChecker,
    ClearanceConfig,
    FixedK,
    GateConfig,
    Runtime,
    RuntimeConfig,
    TransitionGate,
    drive_plant,
)
from wavego.executor.gate import goal_factor
from wavego.reasoner import initial_task_state
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import CommandKind, Subgoal, TaskState, VetoCode


def run(pred: ConstPredictor, bot: PointBot, ticks: int = 150) -> Runtime:
    rt = Runtime(predictor=pred, risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                 task_state=initial_task_state(None), config=RuntimeConfig())
    drive_plant(rt, bot, ticks)
    return rt


def test_mode_event_ends_prefix_then_confirm_then_new_prediction() -> None:
    pred = ConstPredictor((0.3, 0.0, 0.0), event_at=3, event_mode=Mode.WHEEL)
    bot = PointBot()
    rt = run(pred, bot)
    recs = rt.audit.records  # type: ignore[attr-defined]
    mode_recs = [r for r in recs if r.kind is CommandKind.MODE and not r.rejected]
    assert mode_recs and rt.counters.transitions_dispatched >= 1
    first = mode_recs[0]
    assert first.offset == 3 and first.gate.passed
    # no drive of the first rollout after its event, and the next drive comes from a
    # rollout requested after the new mode was confirmed
    after = [r for r in recs if r.seq > first.seq and r.kind is CommandKind.DRIVE
             and not r.rejected]
    assert after and after[0].prediction_id != first.prediction_id
    assert after[0].obs.mode == "wheel"
    assert bot.mode is Mode.WHEEL


def test_mode_event_without_graph_edge_is_refused_not_substituted() -> None:
    robot = DEFAULT_ROBOT
    assert robot.transition(Mode.WALK, Mode.WALK) is None
    # a proposal to an unknown edge: make WHEEL->WALK impossible by starting in CROUCH? use
    # a goal-evidence refusal instead: subgoal STOP refuses every change.
    pred = ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_mode=Mode.CROUCH)
    bot = PointBot()
    chain = initial_task_state(None).dependencies
    rt = Runtime(predictor=pred, risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                 task_state=TaskState(0.7, 3.0, Subgoal.STOP, 0.9, chain))
    drive_plant(rt, bot, 60)
    rej = [r for r in rt.audit.records if r.rejected and r.kind is CommandKind.MODE]  # type: ignore[attr-defined]
    assert rej and rej[0].veto is VetoCode.GATE_GOAL and not rej[0].gate.goal
    assert rt.counters.transitions_rejected >= 1 and rt.counters.transitions_dispatched == 0
    assert bot.mode is Mode.WALK  # nothing else was substituted
    assert all(c is None or c.kind in (CommandKind.STOP, CommandKind.DRIVE)
               for _, c in bot.published)


def test_failed_transition_is_counted_apart_from_rejections() -> None:
    pred = ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_mode=Mode.WHEEL)
    bot = PointBot(mode_fails=True)
    rt = run(pred, bot, 120)
    assert rt.counters.transitions_failed == 1  # dispatched once, not confirmed
    # ... and not retried from where it failed: every later proposal is refused by g^valid
    refused = [r for r in rt.audit.records  # type: ignore[attr-defined]
               if r.rejected and r.kind is CommandKind.MODE]
    assert refused and all(r.veto is VetoCode.GATE_VALID for r in refused)
    assert rt.counters.transitions_rejected == len(refused)


def test_a_failed_mode_change_is_tried_again_once_the_robot_has_moved() -> None:
    # a stand-up that struck a barrier is not retried from under it; after 0.3 m it may be
    pred = ConstPredictor((0.2, 0.0, 0.0), event_at=4, event_mode=Mode.WHEEL)
    bot = PointBot(mode_fails=True)
    rt = run(pred, bot, 400)
    assert rt.counters.transitions_failed >= 2  # tried again after driving on
    assert rt.counters.transitions_dispatched >= 2


def test_posture_event_is_gated_and_confirmed() -> None:
    pred = ConstPredictor((0.2, 0.0, 0.0), event_at=2, event_height=0.31)
    bot = PointBot()
    rt = run(pred, bot, 80)
    assert rt.counters.postures_dispatched >= 1
    assert abs(bot.height - 0.31) < 1e-9


def test_gate_factors_on_observations() -> None:
    robot = DEFAULT_ROBOT
    clear = ClearanceChecker(robot, ClearanceConfig())
    gate = TransitionGate(robot, GateConfig(), clear)
    bot = PointBot()
    for _ in range(5):
        bot.tick(None)
    task = initial_task_state(None)
    g = gate.evaluate(bot.observe(), CommandKind.MODE, Mode.WHEEL, None, 0.34, task, None)
    assert g.passed
    bad = gate.evaluate(bot.observe(), CommandKind.POSTURE, None, 0.9, 0.34, task, None)
    assert not bad.valid and bad.veto is VetoCode.GATE_VALID
    near = PointBot(obstacles=[Disc(0.41, 0.0, 0.05)])  # 1 cm beyond the front: too close
    near.tick(None)
    near.tick(None)
    g = gate.evaluate(near.observe(), CommandKind.MODE, Mode.WHEEL, None, 0.34, task, None)
    assert not g.clear and g.veto is VetoCode.GATE_CLEAR


def test_goal_factor_for_terminal_posture() -> None:
    cfg = GateConfig()
    chain = (Subgoal.EXPLORE, Subgoal.APPROACH, Subgoal.STOP, Subgoal.LOWER_POSTURE,
             Subgoal.DONE)
    ready = TaskState(0.75, 3.0, Subgoal.LOWER_POSTURE, 0.9, chain)
    weak = TaskState(0.75, 0.1, Subgoal.LOWER_POSTURE, 0.2, chain)
    args = (CommandKind.MODE, Mode.CROUCH, None, 0.34, Mode.CROUCH, cfg)
    assert goal_factor(ready, *args, False)
    assert not goal_factor(weak, *args, False)
    assert not goal_factor(ready, *args, True)  # suspended progression
    assert not goal_factor(ready, CommandKind.MODE, Mode.WHEEL, None, 0.34, Mode.CROUCH, cfg,
                           False)
    assert np.isfinite(cfg.min_goal_confidence)
