"""The built-in reasoner in the route setting: p is route progress, c_t carries the next node,
the goal evidence counts only at the last node; without a route nothing changes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.executor import ReasonerContext
from wavego.reasoner import BuiltinReasoner, initial_task_state
from wavego.reasoner.builtin import BuiltinReasonerConfig
from wavego.robot_spec import Mode
from wavego.route.tracker import RouteFix
from wavego.types import NodeRef, Observation, Proprio, Subgoal, TaskState

GOAL = np.full((8, 8, 3), 200, np.uint8)


def view(value: int, *, speed: float = 0.0, mode: Mode = Mode.WHEEL, t: float = 0.0
         ) -> Observation:
    p = Proprio(vx=speed, vy=0.0, wz=0.0, body_height=0.34, roll=0.0, pitch=0.0, mode=mode,
                stamp=t)
    return Observation(t=t, rgb=np.full((8, 8, 3), value, np.uint8),
                       depth=np.ones((8, 8), np.float32), rgbd_stamp=t,
                       lidar=np.full(8, 5.0, np.float32), lidar_stamp=t, lidar_max_range=8.0,
                       proprio=p)


class FakeRoute:
    """A route source that answers a scripted fix."""

    def __init__(self) -> None:
        self.fix = RouteFix(index=1, dx=0.5, dy=0.0, dyaw=0.0, mode=Mode.WHEEL, last=False,
                            progress=0.1, distance=0.5)
        self.calls = 0

    def locate(self, observation: Observation | None = None) -> RouteFix:
        self.calls += 1
        return self.fix


def _step(r: BuiltinReasoner, obs: Observation, prev: TaskState, terminal: Mode | None,
          cue: float | None = None) -> TaskState:
    return r.update(ReasonerContext(obs, GOAL, None, prev, terminal, cue))


def test_on_the_way_the_goal_view_does_not_count_and_the_node_is_carried() -> None:
    route = FakeRoute()
    r = BuiltinReasoner(route=route)
    ts = initial_task_state(None, route.fix.node_ref())
    for _ in range(6):  # the view matches the goal image exactly, the cue says "goal"
        ts = _step(r, view(200, speed=0.5), ts, None, cue=1.0)
    assert route.calls == 6
    assert ts.subgoal is Subgoal.EXPLORE and ts.evidence == 0.0
    assert ts.progress == 0.1 and ts.next_node == route.fix.node_ref()


def test_at_the_last_node_approach_then_the_goal_cue_stops_and_finishes() -> None:
    route = FakeRoute()
    r = BuiltinReasoner(route=route)
    ts = initial_task_state(Mode.CROUCH, route.fix.node_ref())
    route.fix = RouteFix(index=7, dx=0.4, dy=0.1, dyaw=0.2, mode=Mode.CROUCH, last=True,
                         progress=0.93, distance=0.41)
    ts = _step(r, view(20, speed=0.5), ts, Mode.CROUCH, cue=0.0)
    assert ts.subgoal is Subgoal.APPROACH and ts.next_node is not None and ts.next_node.last
    for _ in range(3):  # no goal evidence: it keeps approaching (no fall-back to explore)
        ts = _step(r, view(20, speed=0.5), ts, Mode.CROUCH, cue=0.0)
    assert ts.subgoal is Subgoal.APPROACH and ts.progress == 0.93
    seen = []
    for _ in range(4):
        ts = _step(r, view(20, speed=0.3), ts, Mode.CROUCH, cue=0.95)
        seen.append(ts.subgoal)
    assert ts.subgoal is Subgoal.STOP
    ts = _step(r, view(20, speed=0.0), ts, Mode.CROUCH, cue=0.95)
    assert ts.subgoal is Subgoal.LOWER_POSTURE
    ts = _step(r, view(20, mode=Mode.CROUCH), ts, Mode.CROUCH, cue=0.95)
    assert ts.subgoal is Subgoal.DONE and ts.progress == 1.0


def test_moving_on_along_the_route_is_not_a_task_change() -> None:
    route = FakeRoute()
    r = BuiltinReasoner(route=route)
    first = initial_task_state(None, route.fix.node_ref())
    route.fix = RouteFix(index=2, dx=0.45, dy=0.05, dyaw=0.1, mode=Mode.WHEEL, last=False,
                         progress=0.2, distance=0.45)
    ts = _step(r, view(20, speed=0.5), first, None)
    assert ts.next_node == NodeRef(2, 0.45, 0.05, 0.1, Mode.WHEEL, False)
    assert ts.same_task(first)


def test_without_a_route_the_state_has_no_node_and_matches_the_image_goal_reasoner() -> None:
    plain, explicit = BuiltinReasoner(), BuiltinReasoner(route=None)
    a = b = initial_task_state(Mode.CROUCH)
    for value, speed in ((20, 0.3), (200, 0.3), (200, 0.3), (200, 0.3), (200, 0.0)):
        a = _step(plain, view(value, speed=speed), a, Mode.CROUCH)
        b = _step(explicit, view(value, speed=speed), b, Mode.CROUCH)
        assert a == b and a.next_node is None
    assert "next_node" not in a.to_dict()


def test_goal_evidence_counts_within_the_window_even_one_node_short() -> None:
    # measured: with both odometries drifting, the reference predictor stood 2-4 cm from the
    # goal while the tracker still said "one node before the last": the cue was ignored
    route = FakeRoute()
    r = BuiltinReasoner(route=route)
    ts = initial_task_state(None, route.fix.node_ref())
    route.fix = RouteFix(index=6, dx=0.6, dy=0.0, dyaw=0.0, mode=Mode.WHEEL, last=False,
                         progress=0.9, distance=0.6, remaining=1.1)
    for _ in range(4):
        ts = _step(r, view(20, speed=0.2), ts, None, cue=0.95)
    assert ts.subgoal is Subgoal.STOP
    far = BuiltinReasoner(route=route)
    route.fix = dataclasses.replace(route.fix, remaining=4.0)  # a look-alike far from the goal
    ts = initial_task_state(None, route.fix.node_ref())
    for _ in range(4):
        ts = _step(far, view(20, speed=0.2), ts, None, cue=0.95)
    assert ts.subgoal is Subgoal.EXPLORE


def _at_goal_unregistered(goal_distance: float) -> RouteFix:
    return RouteFix(index=7, dx=goal_distance, dy=0.0, dyaw=0.0, mode=Mode.WHEEL, last=True,
                    progress=1.0, distance=goal_distance, remaining=0.0, registered=False,
                    goal_distance=goal_distance)


def _dwell(r: BuiltinReasoner, route: FakeRoute, distances: list[float], dt: float = 0.3
           ) -> list[tuple[float, Subgoal]]:
    ts, out = initial_task_state(None, route.fix.node_ref()), []
    for i, d in enumerate(distances):
        route.fix = _at_goal_unregistered(d)
        t = round(i * dt, 6)
        ts = _step(r, view(20, speed=0.0 if ts.subgoal is Subgoal.STOP else 0.02, t=t), ts,
                   None, cue=0.1)
        out.append((t, ts.subgoal))
    return out


def test_an_unregistered_goal_distance_that_stays_at_the_goal_counts_after_the_dwell() -> None:
    """calib-0072: the goal's view never registered, the cue stayed low, the odometry said
    0.00-0.07 m from the goal (0.02 m true) for 22 s until the timeout. Within
    `unmeasured_radius` for `unmeasured_dwell_s`, the odometry's distance counts as evidence:
    approach, then stop once the evidence is in, then done. Leaving the radius restarts the
    clock; ``unmeasured_radius=None`` has no such rule; a registered goal is judged as before."""
    cfg = BuiltinReasonerConfig(unmeasured_radius=0.3, unmeasured_dwell_s=5.0)
    route = FakeRoute()
    seen = _dwell(BuiltinReasoner(cfg, route=route), route, [0.1] * 30)
    first_stop = next(t for t, u in seen if u is Subgoal.STOP)
    assert all(u is Subgoal.APPROACH for t, u in seen if t < 5.0)
    assert 5.0 <= first_stop <= 6.0 and seen[-1][1] is Subgoal.DONE
    # out of the radius at 3 s: the clock starts again at 3.3 s
    route = FakeRoute()
    seen = _dwell(BuiltinReasoner(cfg, route=route), route, [0.1] * 10 + [0.5] + [0.1] * 30)
    assert next(t for t, u in seen if u is Subgoal.STOP) >= 3.3 + 5.0
    route = FakeRoute()  # the rule off: approach to the end
    off = _dwell(BuiltinReasoner(dataclasses.replace(cfg, unmeasured_radius=None),
                                 route=route), route, [0.1] * 60)
    assert all(u is Subgoal.APPROACH for _, u in off)
    route = FakeRoute()  # 0.35 m: outside the radius, never counts
    far = _dwell(BuiltinReasoner(cfg, route=route), route, [0.35] * 60)
    assert all(u is Subgoal.APPROACH for _, u in far)


def test_unmeasured_dwell_config_errors_name_the_field() -> None:
    for field, value in (("unmeasured_radius", 0.0), ("unmeasured_dwell_s", -1.0),
                         ("unmeasured_radius", True), ("unmeasured_dwell_s", None)):
        with pytest.raises(ConfigError, match=field):
            BuiltinReasonerConfig(**{field: value})  # type: ignore[arg-type]
