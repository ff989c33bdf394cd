"""Clearing moves: the executor moves away from the nearest returns when a gate refuses an
event for clearance, the robot is boxed in, or the risk budget keeps refusing a still robot
(wavego.executor.backoff)."""

from __future__ import annotations

import numpy as np
from pointbot import ConstPredictor, Disc, PointBot, ZeroRisk, goal_image

from wavego.executor import FixedK, RiskBudgetK, Runtime, RuntimeConfig, drive_plant
from wavego.executor.backoff import plan_clearing, plan_retry_move, ring_gaps
from wavego.executor.config import BackoffConfig
from wavego.reasoner import initial_task_state
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import CommandKind, VetoCode

HL, HW = DEFAULT_ROBOT.length / 2, DEFAULT_ROBOT.width / 2
CFG = BackoffConfig()


def _wall(x0: float, y0: float, x1: float, y1: float, n: int = 40) -> tuple[np.ndarray, ...]:
    t = np.linspace(0.0, 1.0, n)
    return x0 + t * (x1 - x0), y0 + t * (y1 - y0)


def test_ring_gap_is_distance_beyond_the_footprint_edge_along_the_bearing() -> None:
    gaps = ring_gaps(np.array([0.40, 0.0, -0.36]), np.array([0.0, 0.20, 0.0]), HL, HW)
    assert np.allclose(gaps, [0.05, 0.045, 0.01])


def test_a_wall_just_ahead_is_cleared_by_backing_off_the_shortest_way() -> None:
    px, py = _wall(0.37, -1.0, 0.37, 1.0)  # 2 cm beyond the front edge
    plan = plan_clearing(px, py, HL, HW, DEFAULT_ROBOT.limits[Mode.WHEEL], 0.07, CFG)
    assert plan is not None
    assert plan.drive[0] < 0 and plan.drive[1] == 0.0 and plan.drive[2] == 0.0
    moved = abs(plan.drive[0]) * plan.duration
    assert 0.05 - 1e-9 <= moved <= 0.06 + 1e-9 and plan.gap >= 0.07


def test_a_wheeled_robot_cannot_strafe_off_a_side_wall_but_a_walking_one_can() -> None:
    px, py = _wall(-1.0, 0.17, 1.0, 0.17)  # 1.5 cm beside the left flank
    assert plan_clearing(px, py, HL, HW, DEFAULT_ROBOT.limits[Mode.WHEEL], 0.07, CFG) is None
    plan = plan_clearing(px, py, HL, HW, DEFAULT_ROBOT.limits[Mode.WALK], 0.07, CFG)
    assert plan is not None and plan.drive[1] < 0 and plan.drive[0] == 0.0


def test_nothing_to_clear_when_the_ring_is_already_free() -> None:
    px, py = _wall(1.0, -1.0, 1.0, 1.0)
    assert plan_clearing(px, py, HL, HW, DEFAULT_ROBOT.limits[Mode.WALK], 0.07, CFG) is None


def test_a_gate_refused_for_clearance_gets_a_clearing_move_then_the_event_passes() -> None:
    # a posture change proposed 2 cm from an obstacle ahead: g^clear refuses it; the executor
    # backs off a few cm (audited as its own drive), replans, and the event is dispatched
    bot = PointBot(obstacles=[Disc(0.5 + HL + 0.02, 0.0, 0.5)])
    pred = ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_height=0.31)
    rt = Runtime(predictor=pred, risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                 task_state=initial_task_state(None), config=RuntimeConfig())
    drive_plant(rt, bot, 120)
    recs = rt.audit.records  # type: ignore[attr-defined]
    refused = [r for r in recs if r.rejected and r.veto is VetoCode.GATE_CLEAR]
    moves = [r for r in recs if r.note.startswith("clearing move (")]
    assert refused and moves and rt.counters.clearing_moves >= 1
    assert moves[0].seq > refused[0].seq and moves[0].prediction_id == -1
    assert moves[0].a_exec[0] < 0 and moves[0].kind is CommandKind.DRIVE
    assert rt.counters.postures_dispatched >= 1 and abs(bot.height - 0.31) < 1e-9
    assert bot.x < -0.03  # it really moved away


def test_clearing_moves_can_be_switched_off() -> None:
    bot = PointBot(obstacles=[Disc(0.5 + HL + 0.02, 0.0, 0.5)])
    pred = ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_height=0.31)
    cfg = RuntimeConfig(backoff=BackoffConfig(enabled=False))
    rt = Runtime(predictor=pred, risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                 task_state=initial_task_state(None), config=cfg)
    drive_plant(rt, bot, 120)
    assert rt.counters.clearing_moves == 0 and rt.counters.postures_dispatched == 0


def test_no_clearing_move_runs_on_stale_sensing() -> None:
    # the LiDAR freezes before the gate refuses the event: the planned clearing move must stop
    # with stale_sensing instead of driving on the old scan
    bot = PointBot(obstacles=[Disc(0.5 + HL + 0.02, 0.0, 0.5)], freeze_lidar_after=0.3)
    pred = ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_height=0.31)
    rt = Runtime(predictor=pred, risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                 task_state=initial_task_state(None), config=RuntimeConfig())
    drive_plant(rt, bot, 120)
    recs = rt.audit.records  # type: ignore[attr-defined]
    max_age = RuntimeConfig().freshness.max_lidar_age
    for r in recs:
        if r.note.startswith("clearing move ("):
            assert r.obs.t - r.obs.lidar_stamp <= max_age + 1e-9
    assert all(abs(v) < 1e-9 for _, v3 in bot.applied if _ > 0.5 for v in v3)


def test_a_refused_retry_drives_on_far_enough_then_the_change_is_retried() -> None:
    """A mode change that failed (the controller never confirms it) is refused until the robot
    has moved `retry_distance`; a predictor that only proposes it again would stand for ever.
    The executor drives straight on (forward: clear) just that far, audited as its own
    drive, and then dispatches the change again."""
    bot = PointBot(mode=Mode.WALK, mode_fails=True)
    pred = ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_mode=Mode.WHEEL)
    rt = Runtime(predictor=pred, risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                 task_state=initial_task_state(None), config=RuntimeConfig())
    drive_plant(rt, bot, 600)
    recs = rt.audit.records  # type: ignore[attr-defined]
    moves = [r for r in recs if r.note == "clearing move (gate_valid)"]
    assert moves and moves[0].a_exec[0] > 0 and moves[0].prediction_id == -1
    assert rt.counters.transitions_dispatched >= 2  # retried after the move
    assert bot.x >= RuntimeConfig().gate.retry_distance - 0.02  # it really moved on
    off = RuntimeConfig(backoff=BackoffConfig(enabled=False))
    bot2 = PointBot(mode=Mode.WALK, mode_fails=True)
    rt2 = Runtime(predictor=ConstPredictor((0.0, 0.0, 0.0), event_at=0, event_mode=Mode.WHEEL),
                  risk=ZeroRisk(), selector=FixedK(16), goal_image=goal_image(),
                  task_state=initial_task_state(None), config=off)
    drive_plant(rt2, bot2, 600)
    assert rt2.counters.transitions_dispatched == 1 and abs(bot2.x) < 1e-6


def test_a_retry_move_backs_off_when_ahead_is_blocked() -> None:
    cfg = BackoffConfig()
    behind_only = lambda drive, s: drive[0] < 0  # noqa: E731 (a swept check: only back is clear)
    plan = plan_retry_move(0.3, behind_only, DEFAULT_ROBOT.limits[Mode.CROUCH], cfg)
    assert plan is not None and plan.drive[0] < 0
    assert abs(abs(plan.drive[0]) * plan.duration - 0.3) < 1e-9
    assert plan_retry_move(0.3, lambda drive, s: False, DEFAULT_ROBOT.limits[Mode.CROUCH],
                           cfg) is None


class _NearRisk:
    """A stand-in risk model: every step risky (0.2) while a LiDAR return lies within
    ``near`` m of the body centre, else safe (0.0)."""

    def __init__(self, near: float) -> None:
        self.near = near

    def step_risk(self, observation, prediction) -> np.ndarray:  # type: ignore[no-untyped-def]
        close = bool((np.asarray(observation.lidar) < self.near).any())
        return np.full(prediction.horizon, 0.2 if close else 0.0)


def _risk_runtime(backoff: BackoffConfig = CFG, near: float = HL + 0.06) -> Runtime:
    return Runtime(predictor=ConstPredictor((0.0, 0.0, 0.5)), risk=_NearRisk(near),
                   selector=RiskBudgetK(0.05), goal_image=goal_image(),
                   task_state=initial_task_state(None), config=RuntimeConfig(backoff=backoff))


def test_a_still_robot_the_risk_budget_keeps_refusing_next_to_a_wall_is_moved_away() -> None:
    """K = 0 means stop and re-sense; a robot standing 2 cm from a wall re-senses the same
    scene and is refused for ever. After `risk_refusals` refusals in a row the executor backs
    it off (audited as its own drive), and the next rollout is accepted."""
    bot = PointBot(obstacles=[Disc(0.5 + HL + 0.02, 0.0, 0.5)])
    rt = _risk_runtime()
    drive_plant(rt, bot, 200)
    recs = rt.audit.records  # type: ignore[attr-defined]
    refusals = [r for r in recs if r.rejected and r.veto is VetoCode.RISK_BUDGET]
    moves = [r for r in recs if r.note == "clearing move (risk_budget)"]
    assert len(refusals) == CFG.risk_refusals and len(moves) == 1
    assert moves[0].seq > refusals[-1].seq and moves[0].a_exec[0] < 0
    assert bot.x < -0.05 and rt.counters.predictions_used >= 1  # moved away, then drove


def test_a_refused_robot_in_the_open_keeps_waiting() -> None:
    # risky everywhere (a mover passing, say) with nothing within risk_gap: no move is made
    bot = PointBot(obstacles=[Disc(2.0, 0.0, 0.3)])
    rt = _risk_runtime(near=10.0)  # always risky
    drive_plant(rt, bot, 200)
    assert rt.counters.clearing_moves == 0 and rt.counters.k_selected[0] > CFG.risk_refusals
    assert abs(bot.x) < 1e-9


def test_risk_refusal_moves_follow_the_backoff_switch_and_count() -> None:
    bot = PointBot(obstacles=[Disc(0.5 + HL + 0.02, 0.0, 0.5)])
    rt = _risk_runtime(BackoffConfig(enabled=False))
    drive_plant(rt, bot, 200)
    assert rt.counters.clearing_moves == 0 and abs(bot.x) < 1e-9
    bot2 = PointBot(obstacles=[Disc(0.5 + HL + 0.02, 0.0, 0.5)])
    rt2 = _risk_runtime(BackoffConfig(risk_refusals=12))
    drive_plant(rt2, bot2, 300)
    recs = rt2.audit.records  # type: ignore[attr-defined]
    assert sum(r.rejected and r.veto is VetoCode.RISK_BUDGET for r in recs) == 12


def _jamb() -> tuple[np.ndarray, np.ndarray]:
    """A doorway's jamb just beyond the front edge, on the left half: the way on is right."""
    return _wall(HL + 0.02, 0.0, HL + 0.02, 0.6)


def test_a_boxed_in_robot_moves_toward_the_next_node_instead_of_straight_back() -> None:
    px, py = _jamb()
    limits = DEFAULT_ROBOT.limits[Mode.CROUCH]  # crouch strafes
    shortest = plan_clearing(px, py, HL, HW, limits, 0.07, CFG)
    node = (0.6, -0.25)  # the route's next node: ahead, to the right of the jamb
    toward = plan_clearing(px, py, HL, HW, limits, 0.07, CFG, toward=node)
    assert shortest is not None and toward is not None
    assert shortest.drive[0] < 0  # backing off: the same place again after the next proposal

    def end(plan: object) -> np.ndarray:
        return np.array(plan.drive[:2]) * plan.duration  # type: ignore[attr-defined]

    assert toward.drive[1] < 0 and toward.gap >= 0.07  # to the right, and the gap is widened
    assert np.hypot(*(np.array(node) - end(toward))) < np.hypot(*(np.array(node) - end(shortest)))
    assert np.hypot(*(np.array(node) - end(toward))) < np.hypot(*node)  # nearer than now


def test_a_move_toward_the_node_that_the_checks_would_stop_is_not_made() -> None:
    px, py = _jamb()
    limits = DEFAULT_ROBOT.limits[Mode.CROUCH]
    shortest = plan_clearing(px, py, HL, HW, limits, 0.07, CFG)
    seen: list[tuple[float, float, float]] = []

    def never(drive: tuple[float, float, float], seconds: float) -> bool:
        seen.append(drive)
        return False

    fallback = plan_clearing(px, py, HL, HW, limits, 0.07, CFG, toward=(0.6, -0.25),
                             usable=never)
    assert seen and fallback == shortest  # every candidate asked, none usable: as before


def test_a_boxed_in_runtime_clears_toward_the_task_states_next_node() -> None:
    """Wiring: three clearance / e-stop cancels in a row, no step completed; the clearing move
    ends nearer c_t's next node (a jamb ahead-left, the node ahead-right); switched off
    (`BackoffConfig.boxed_toward_node`), the robot backs off the shortest way as before."""
    from wavego.types import NodeRef

    node = NodeRef(index=3, dx=0.8, dy=-0.35, dyaw=0.0, mode=Mode.WALK, last=False)
    moves = {}
    for on in (True, False):
        bot = PointBot(obstacles=[Disc(HL + 0.2, 0.35, 0.2)])  # ahead-left, just beyond reach
        rt = Runtime(predictor=ConstPredictor((0.3, 0.0, 0.0)), risk=ZeroRisk(),
                     selector=FixedK(4), goal_image=goal_image(),
                     task_state=initial_task_state(None, node),
                     config=RuntimeConfig(backoff=BackoffConfig(boxed_toward_node=on)))
        drive_plant(rt, bot, 150)
        recs = rt.audit.records  # type: ignore[attr-defined]
        moves[on] = [r.a_exec for r in recs if r.note in ("clearing move (clearance)",
                                                          "clearing move (estop)")]
    assert moves[True] and moves[False]
    assert moves[True][0][0] >= 0 and moves[True][0][1] < 0  # on and toward the node's side
    assert moves[False][0][0] < 0  # the shortest way off: backwards
