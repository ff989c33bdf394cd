"""The built-in reasoner in the route setting: p is route progress, c_t carries the next node,
the goal evidence counts only at the last node; without a route nothing changes."""

from __future__ import annotations

import dataclasses

import numpy as np

from wavego.executor import ReasonerContext
from wavego.reasoner import BuiltinReasoner, initial_task_state
from wavego.robot_spec import Mode
from wavego.route.tracker import RouteFix
from wavego.types import NodeRef, Observation, Proprio, Subgoal, TaskState

GOAL = np.full((8, 8, 3), 200, np.uint8)


def view(value: int, *, speed: float = 0.0, mode: Mode = Mode.WHEEL) -> Observation:
    p = Proprio(vx=speed, vy=0.0, wz=0.0, body_height=0.34, roll=0.0, pitch=0.0, mode=mode,
                stamp=0.0)
    return Observation(t=0.0, rgb=np.full((8, 8, 3), value, np.uint8),
                       depth=np.ones((8, 8), np.float32), rgbd_stamp=0.0,
                       lidar=np.full(8, 5.0, np.float32), lidar_stamp=0.0, lidar_max_range=8.0,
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
