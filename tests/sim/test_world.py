"""Physical behaviour of the world: collisions, mode constraints, transitions, stopping, TTL."""

from __future__ import annotations

import numpy as np
import pytest

from wavego.robot_spec import DEFAULT_ROBOT, Mode, RobotSpec
from wavego.sim.config import SimConfig
from wavego.sim.controller import ControllerConfig
from wavego.sim.scene import BARRIER_BOTTOM, BARRIER_TOP, STEP_HEIGHT, Element, Kind, Room, Scene
from wavego.sim.world import World


def _scene(*elements: Element) -> Scene:
    return Scene("T", 0, (-1.0, -2.0, 6.0, 2.0), (Room(-1.0, -2.0, 6.0, 2.0),), (), elements,
                 (0.5, 0.5, 0.5))


def _world(*elements: Element, start: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> World:
    return World(_scene(*elements), start, [], SimConfig(), np.random.default_rng(0))


WALL = Element(Kind.WALL, 4.0, 0.0, 0.05, 2.0, 0.0, 1.0, (0.8, 0.8, 0.8, 1.0))
STEP = Element(Kind.STEP, 2.0, 0.0, 0.3, 2.0, 0.0, STEP_HEIGHT, (0.9, 0.8, 0.1, 1.0))
BAR = Element(Kind.BARRIER, 2.0, 0.0, 0.04, 2.0, BARRIER_BOTTOM, BARRIER_TOP, (0.9, 0.1, 0.1, 1.0))


def _switch(w: World, mode: Mode) -> None:
    w.tick((0.0, 0.0, 0.0), None, mode)
    for _ in range(80):
        w.tick((0.0, 0.0, 0.0))
    assert w.mode is mode and not w.controller.busy


def _drive(w: World, drive: tuple[float, float, float], ticks: int) -> None:
    for _ in range(ticks):
        w.tick(drive)


def test_driving_into_a_wall_counts_exactly_one_collision() -> None:
    w = _world(WALL)
    _drive(w, (1.0, 0.0, 0.0), 400)  # 8 s: reaches the wall and keeps pushing against it
    assert w.tally.collisions == 1
    assert w.tally.contact_events[0].kind == Kind.WALL
    front = w.pose()[0] + 0.35
    assert 3.85 < front < 4.0  # stopped at the wall face (x = 3.95), not through it


def test_separation_then_new_contact_counts_twice() -> None:
    w = _world(WALL)
    _drive(w, (1.0, 0.0, 0.0), 350)
    _drive(w, (-0.5, 0.0, 0.0), 100)  # back off: separation
    _drive(w, (1.0, 0.0, 0.0), 200)
    assert w.tally.collisions == 2


def test_wheel_mode_is_stopped_by_a_step_zone_and_walk_crosses_it() -> None:
    wheel = _world(STEP)
    _drive(wheel, (0.6, 0.0, 0.0), 400)
    assert wheel.pose()[0] < 2.0 - 0.3  # front face of the slab at x = 1.7
    assert wheel.tally.collisions == 1
    walk = _world(STEP)
    _switch(walk, Mode.WALK)
    _drive(walk, (0.6, 0.0, 0.0), 400)
    assert walk.pose()[0] > 2.0 + 0.3 + 0.35  # fully across the slab
    assert walk.tally.collisions == 0


def test_only_crouch_passes_under_a_low_barrier() -> None:
    for mode, passes in ((Mode.WHEEL, False), (Mode.WALK, False), (Mode.CROUCH, True)):
        w = _world(BAR)
        if mode is not Mode.WHEEL:
            _switch(w, mode)
        _drive(w, (0.4, 0.0, 0.0), 400)
        assert (w.pose()[0] > 2.5) is passes, mode
        assert (w.tally.collisions == 0) is passes, mode


def test_standing_up_under_a_barrier_is_a_head_strike() -> None:
    w = _world(BAR)
    _switch(w, Mode.CROUCH)
    while w.pose()[0] < 2.0:
        w.tick((0.3, 0.0, 0.0))
    _drive(w, (0.0, 0.0, 0.0), 60)
    w.tick((0.0, 0.0, 0.0), None, Mode.WALK)
    _drive(w, (0.0, 0.0, 0.0), 100)
    assert w.tally.head_strikes == 1
    assert w.tally.transitions_failed == 1
    assert w.mode is Mode.CROUCH  # the transition was undone
    assert w.proprio().body_height < 0.25


def test_setting_wheels_down_over_a_slab_fails_and_is_undone() -> None:
    """Legs standing on a slab's edge cannot put the wheels down there: the transition
    fails (like a head strike) instead of wedging the feet inside the slab."""
    w = _world(STEP)
    _switch(w, Mode.WALK)
    while w.pose()[0] < 2.0 - 0.3:  # front face of the slab at x = 1.7: feet over the edge
        w.tick((0.3, 0.0, 0.0))
    _drive(w, (0.0, 0.0, 0.0), 60)
    w.tick((0.0, 0.0, 0.0), None, Mode.WHEEL)
    _drive(w, (0.0, 0.0, 0.0), 100)
    assert w.tally.transitions_failed == 1
    assert w.mode is Mode.WALK  # the transition was undone
    _drive(w, (0.6, 0.0, 0.0), 300)  # still walking: crosses the slab
    assert w.pose()[0] > 2.0 + 0.3 + 0.35
    assert w.tally.collisions == 0


def test_wheels_go_down_clear_of_a_slab() -> None:
    w = _world(STEP)
    _switch(w, Mode.WALK)
    _drive(w, (0.0, 0.0, 0.0), 20)
    _switch(w, Mode.WHEEL)
    assert w.tally.transitions_failed == 0


def test_transition_while_moving_is_an_instability_event() -> None:
    w = _world()
    _drive(w, (0.8, 0.0, 0.0), 50)
    w.tick((0.8, 0.0, 0.0), None, Mode.WALK)
    assert w.tally.transitions_dispatched == 1
    assert w.tally.transitions_failed == 1
    assert w.mode is Mode.WHEEL
    _drive(w, (0.8, 0.0, 0.0), 50)  # stumble recovery: drive held at zero, robot brakes
    assert w.speed() < 0.1


def test_transition_not_in_graph_is_refused_without_effect() -> None:
    robot = RobotSpec(transitions=tuple(t for t in DEFAULT_ROBOT.transitions
                                        if (t.src, t.dst) != (Mode.WHEEL, Mode.CROUCH)))
    cfg = SimConfig(controller=ControllerConfig(robot=robot))
    w = World(_scene(), (0.0, 0.0, 0.0), [], cfg, np.random.default_rng(0))
    w.tick((0.0, 0.0, 0.0), None, Mode.CROUCH)
    _drive(w, (0.0, 0.0, 0.0), 60)
    assert w.tally.transitions_refused == 1
    assert w.tally.transitions_dispatched == 0
    assert w.mode is Mode.WHEEL


def test_stopping_has_inertia_and_settling_time() -> None:
    w = _world(start=(-0.5, 0.0, 0.0))
    _drive(w, (1.5, 0.0, 0.0), 100)
    v0 = w.speed()
    assert v0 > 1.3
    t0 = w.time
    while w.speed() > 0.02:
        w.tick((0.0, 0.0, 0.0))
    settle = w.time - t0
    assert 0.8 < settle < 3.0  # decelerates at the mode's limit, then settles


def test_ttl_expiry_stops_a_silent_producer() -> None:
    w = _world(start=(-0.5, 0.0, 0.0))
    _drive(w, (1.0, 0.0, 0.0), 100)
    t0 = w.time
    while w.controller.setpoint[0] == pytest.approx(1.0):
        w.tick(None)  # nothing sent: the last command ages
    assert w.time - t0 <= w.cfg.controller.robot.command_ttl + w.cfg.tick_s + 1e-9
    assert w.tally.ttl_expiries == 1


def test_sensor_stamps_and_latencies_are_honoured() -> None:
    w = _world(WALL)
    sc = w.cfg.sensors
    for _ in range(3):  # until the first camera frame (captured at 0) arrives at 0.05 s
        w.tick((0.5, 0.0, 0.0))
    for _ in range(22):  # to t = 0.5 s, a command-step boundary
        w.tick((0.5, 0.0, 0.0))
        snap = w.snapshot()
        for reading, latency, rate in ((snap.rgbd, sc.camera_latency_s, sc.camera_rate_hz),
                                       (snap.lidar, sc.lidar_latency_s, sc.lidar_rate_hz)):
            assert reading is not None
            age = snap.t - reading.stamp
            assert latency - 1e-9 <= age <= latency + 1.0 / rate + 1e-9
    # at a command-step boundary the 10 Hz camera with 50 ms latency is 0.1 s old
    assert snap.rgbd is not None
    assert snap.t - snap.rgbd.stamp == pytest.approx(0.1)


def test_true_obstacle_query_finds_the_first_colliding_command() -> None:
    wall = Element(Kind.WALL, 4.02, 0.0, 0.05, 2.0, 0.0, 1.0, (0.8, 0.8, 0.8, 1.0))
    w = _world(wall)
    # 0.1 m per command: the footprint front (x + 0.35) meets the face (3.97) in command 36
    hit = w.queued_commands_hit([(1.0, 0.0, 0.0)] * 40)
    assert hit == 36
    assert w.queued_commands_hit([(0.0, 0.0, 1.0)] * 10) is None


def test_a_yielding_mover_stops_for_a_robot_standing_on_its_path() -> None:
    from wavego.sim.schedule import MovingObstacle
    from wavego.sim.yielding import YieldConfig, YieldingMover

    mover = MovingObstacle(radius=0.2, height=1.0, rgba=(1.0, 0.0, 0.0, 1.0),
                           waypoints=((5.0, 0.0), (-0.5, 0.0)), speed=0.8)
    hits = {}
    for enabled in (False, True):
        cfg = SimConfig(movers=YieldConfig(enabled=enabled))
        w = World(_scene(), (0.0, 0.0, 0.0), [mover], cfg, np.random.default_rng(0))
        assert isinstance(w.movers[0], YieldingMover) is enabled
        _drive(w, (0.0, 0.0, 0.0), 300)  # 6 s standing on its path
        hits[enabled] = w.tally.collisions
    assert hits[False] >= 1  # the scheduled mover walks into the robot ...
    assert hits[True] == 0  # ... the yielding one does not
