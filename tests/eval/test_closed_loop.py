"""Closed loop through SimPlant: interruption on a scripted obstacle, audit completeness, CLI."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from wavego.cli.main import main as cli_main
from wavego.eval.reaction import CountingAudit, ReactionMonitor
from wavego.executor import (
    ClearanceConfig,
    FixedK,
    MemoryAudit,
    PredictionContext,
    Runtime,
    RuntimeConfig,
    read_audit,
)
from wavego.reasoner import initial_task_state
from wavego.sim.config import SimConfig
from wavego.sim.plant import SimPlant
from wavego.sim.scene import Room, Scene
from wavego.sim.schedule import MovingObstacle
from wavego.sim.world import World
from wavego.types import CommandKind, VetoCode

SPEED = 0.8
APPEAR = 1.2  # the mover leaves its hiding place at this time


class Forward:
    """Drives straight ahead at SPEED (ramped like the controller) in the current mode."""

    def predict(self, context: PredictionContext) -> dict[str, Any]:
        h = 16
        v0 = max(context.observation.proprio.vx, 0.0)
        vx = np.minimum(v0 + 0.12 * np.arange(1, h + 1), SPEED)
        return {"latent": np.zeros((h, 2), np.float32),
                "action": np.stack([vx, np.zeros(h), np.zeros(h)], axis=1),
                "posture": np.full(h, context.observation.proprio.body_height),
                "mode": (context.mode,) * h, "action_entropy": np.full(h, 0.1),
                "disagreement": np.zeros(h)}


class NoRisk:
    def step_risk(self, observation: object, prediction: object) -> np.ndarray:
        return np.full(16, 1e-3)


def _scripted(interruption: bool, mover: MovingObstacle | None = None,
              ticks: int = 250) -> tuple[Runtime, ReactionMonitor, World, SimPlant]:
    # a mover waits beside the corridor, then crosses it 1.6 m ahead of the robot
    mover = mover or MovingObstacle(radius=0.2, height=1.0, rgba=(0.9, 0.2, 0.2, 1.0),
                                    waypoints=((2.6, 1.7), (2.6, -1.7)), speed=2.5,
                                    start_time=APPEAR)
    scene = Scene("T", 0, (-1.0, -2.0, 9.0, 2.0), (Room(-1.0, -2.0, 9.0, 2.0),), (), (),
                  (0.5, 0.5, 0.5))
    world = World(scene, (0.0, 0.0, 0.0), [mover], SimConfig(), np.random.default_rng(0))
    plant = SimPlant(world)
    klog = CountingAudit(MemoryAudit())
    # the swept check covers the whole pending prefix, as the evaluator's judgement does;
    # a small estop distance keeps the emergency stop out of the comparison
    clearance = ClearanceConfig(estop_distance=0.02, depth=None)
    runtime = Runtime(predictor=Forward(), risk=NoRisk(), selector=FixedK(16),
                      goal_image=np.zeros((8, 8, 3), np.uint8),
                      task_state=initial_task_state(None),
                      config=RuntimeConfig(interruption=interruption, clearance=clearance),
                      audit=klog)
    monitor = ReactionMonitor(world)
    cmd = None
    for _ in range(ticks):
        obs = plant.tick(cmd)
        monitor.observed(obs, cmd, runtime.pending())
        cmd = runtime.tick(obs)
        monitor.published(cmd)
    monitor.finish()
    return runtime, monitor, world, plant


def _records(runtime: Runtime) -> list[Any]:
    return runtime.audit.inner.records  # type: ignore[attr-defined, no-any-return]


def test_obstacle_with_interruption_stops_within_one_tick_of_delivery() -> None:
    runtime, monitor, world, _ = _scripted(True)
    stops = [r for r in _records(runtime) if r.veto is VetoCode.CLEARANCE]
    assert stops and stops[0].t > APPEAR
    # the stop is published within one tick of the delivery of the scan that showed the mover
    delivered = stops[0].obs.lidar_stamp + world.cfg.sensors.lidar_latency_s
    assert -1e-9 <= stops[0].t - delivered <= 0.02 + 1e-9
    assert stops[0].a_exec == (0.0, 0.0, 0.0) and stops[0].kind is CommandKind.STOP
    # the evaluator's own judgement: any invalidation it saw was answered within a tick
    for ev in monitor.events:
        assert ev.latency is not None and ev.latency <= 0.02 + 1e-9, ev
    # no contact on the first crossing (later the ping-ponging mover may walk into the
    # stopped robot, which no executor can prevent)
    assert not [c for c in world.tally.contact_events if c.t < 3.0]


def test_obstacle_without_interruption_runs_to_prefix_end() -> None:
    runtime, monitor, _, _ = _scripted(False)
    recs = _records(runtime)
    assert not any(r.veto is VetoCode.CLEARANCE for r in recs)
    assert monitor.events
    ev = monitor.events[0]
    assert ev.latency is not None and ev.latency > 0.1
    # the invalidated rollout kept dispatching until its prefix ended (or the estop fired)
    offsets = [r.offset for r in recs if r.prediction_id == ev.prediction_id
               and r.kind is CommandKind.DRIVE and not r.rejected]
    estop = any(r.veto is VetoCode.ESTOP and r.prediction_id == ev.prediction_id for r in recs)
    assert estop or max(offsets) == 15


def test_event_on_a_new_reading_is_not_a_contact() -> None:
    _, monitor, _, _ = _scripted(False)
    assert monitor.events and not monitor.events[0].at_contact
    assert monitor.events[0].hit_step > 0  # met further down the prefix


@pytest.mark.parametrize(("post_x", "contact"), [(0.3, True), (1.2, False)])
def test_event_opened_with_the_footprint_on_an_obstacle_is_marked_a_contact(
        post_x: float, contact: bool) -> None:
    # a post on the robot's nose (or 1.2 m ahead) and a pending drive straight at it
    post = MovingObstacle(radius=0.2, height=1.0, rgba=(0.9, 0.2, 0.2, 1.0),
                          waypoints=((post_x, 0.0), (post_x, 0.01)), speed=0.001,
                          start_time=0.0)
    scene = Scene("T", 0, (-1.0, -2.0, 9.0, 2.0), (Room(-1.0, -2.0, 9.0, 2.0),), (), (),
                  (0.5, 0.5, 0.5))
    world = World(scene, (0.0, 0.0, 0.0), [post], SimConfig(), np.random.default_rng(0))
    obs = SimPlant(world).tick(None)
    monitor = ReactionMonitor(world)
    driving = SimpleNamespace(moving=True, prediction_id=1, command_id=1)
    monitor.observed(obs, driving, (((0.5, 0.0, 0.0), 0.1),) * 16)  # type: ignore[arg-type]
    monitor.finish()
    ev, = monitor.events
    assert ev.at_contact is contact and ev.to_dict()["at_contact"] is contact
    assert (ev.hit_step == 0) if contact else (ev.hit_step > 0)


def _post_world(x: float, y: float) -> World:
    post = MovingObstacle(radius=0.2, height=1.0, rgba=(0.9, 0.2, 0.2, 1.0),
                          waypoints=((x, y), (x, y + 0.001)), speed=0.001, start_time=0.0)
    scene = Scene("T", 0, (-1.0, -2.0, 9.0, 2.0), (Room(-1.0, -2.0, 9.0, 2.0),), (), (),
                  (0.5, 0.5, 0.5))
    return World(scene, (0.0, 0.0, 0.0), [post], SimConfig(), np.random.default_rng(0))


@pytest.mark.parametrize(("x", "y", "spec_hit"), [
    (0.8, 0.155 + 0.2 + 0.03, 15),  # 3 cm beside the swept side: inside the 5 cm margin
    (1.15 + 0.2 + 0.1, 0.0, 15),  # 10 cm beyond the sweep's end: inside the braking tail
    (0.0, 0.155 + 0.2 + 0.03, None),  # beside the robot already: judged by the footprint
    (0.8, 0.155 + 0.2 + 0.10, None),  # 10 cm beside: clear of the margin
])
def test_invalidation_is_judged_against_the_clearance_specification(
        x: float, y: float, spec_hit: int | None) -> None:
    # 16 steps of 0.5 m/s: the 0.70 x 0.31 m footprint's nose sweeps from 0.35 to 1.15 m
    pending = (((0.5, 0.0, 0.0), 0.1),) * 16
    driving = SimpleNamespace(moving=True, prediction_id=1, command_id=1)
    found = []
    for spec in (None, ClearanceConfig()):
        world = _post_world(x, y)
        monitor = ReactionMonitor(world, spec=spec)
        monitor.observed(SimPlant(world).tick(None), driving, pending)  # type: ignore[arg-type]
        monitor.finish()
        found.append(monitor.events[0].hit_step if monitor.events else None)
    exact, specified = found
    assert exact is None  # the exact footprint along the commands alone touches nothing
    if spec_hit is None:
        assert specified is None
    else:
        assert specified is not None and specified <= spec_hit


def _crossing_world(waypoints: tuple[tuple[float, float], ...]) -> World:
    mover = MovingObstacle(radius=0.2, height=1.0, rgba=(0.9, 0.2, 0.2, 1.0),
                           waypoints=waypoints, speed=2.0, start_time=0.3)
    scene = Scene("T", 0, (-1.0, -2.0, 9.0, 2.0), (Room(-1.0, -2.0, 9.0, 2.0),), (), (),
                  (0.5, 0.5, 0.5))
    return World(scene, (0.0, 0.0, 0.0), [mover], SimConfig(), np.random.default_rng(0))


def _cancel_after(world: World, published: Any) -> ReactionMonitor:
    """One tick: 1.6 s of 0.8 m/s pending, then the runtime publishes ``published``."""
    obs = SimPlant(world).tick(None)
    monitor = ReactionMonitor(world)
    driving = SimpleNamespace(moving=True, prediction_id=1, command_id=1)
    monitor.observed(obs, driving, (((0.8, 0.0, 0.0), 0.1),) * 16)  # type: ignore[arg-type]
    monitor.published(published)
    monitor.finish()
    return monitor


def _stop(t: float) -> Any:
    return SimpleNamespace(kind=CommandKind.STOP, moving=False, prediction_id=1, stamp=t)


def test_a_cancellation_before_any_reading_shows_the_crossing_is_preempted() -> None:
    # the mover waits beside the path and crosses it 1 m ahead at t ~ 1.05 s: no reading at
    # t = 0 shows it on the path (no event opens), but the dropped commands meet it
    world = _crossing_world(((1.0, 1.5), (1.0, -1.5)))
    monitor = _cancel_after(world, _stop(world.time))
    ev, = monitor.events
    assert ev.preempted and ev.latency == 0.0 and ev.response == "stop"
    assert ev.sensor == "cancel" and ev.hit_step > 0 and not ev.at_contact
    assert not monitor.needless and monitor.checks == 1


def test_a_cancellation_of_commands_that_run_clear_is_needless_not_an_event() -> None:
    world = _crossing_world(((6.0, 1.5), (6.0, -1.5)))  # crosses far beyond the 1.3 m driven
    monitor = _cancel_after(world, _stop(world.time))
    assert monitor.events == [] and monitor.needless == {"none": 1}


def test_the_prefix_going_on_or_ending_by_itself_is_no_cancellation() -> None:
    world = _crossing_world(((1.0, 1.5), (1.0, -1.5)))
    same = SimpleNamespace(kind=CommandKind.DRIVE, moving=True, prediction_id=1, stamp=0.0)
    assert _cancel_after(world, same).events == []
    obs = SimPlant(world).tick(None)
    monitor = ReactionMonitor(world)
    driving = SimpleNamespace(moving=True, prediction_id=1, command_id=1)
    monitor.observed(obs, driving, (((0.8, 0.0, 0.0), 0.0),))  # type: ignore[arg-type]
    monitor.published(_stop(obs.t))  # the last step's hold ran out: nothing dropped
    assert monitor.events == [] and not monitor.needless


def test_a_needless_cancellation_is_counted_under_the_runtime_s_veto() -> None:
    world = _crossing_world(((6.0, 1.5), (6.0, -1.5)))
    obs = SimPlant(world).tick(None)
    monitor = ReactionMonitor(world)
    driving = SimpleNamespace(moving=True, prediction_id=1, command_id=1)
    monitor.observed(obs, driving, (((0.8, 0.0, 0.0), 0.1),) * 16)  # type: ignore[arg-type]
    monitor.published(_stop(obs.t), "task_changed")
    assert monitor.needless == {"task_changed": 1}


def test_the_loop_names_the_veto_of_each_tick_s_cancellation() -> None:
    from collections import Counter

    from wavego.eval.closed_loop import _new_cancel

    counts: Counter[VetoCode] = Counter()
    last: dict[VetoCode, int] = {}
    assert _new_cancel(counts, last) is None
    counts[VetoCode.CLEARANCE] += 1
    assert _new_cancel(counts, last) == "clearance"
    assert _new_cancel(counts, last) is None  # nothing new in the next tick
    counts[VetoCode.TASK_CHANGED] += 1
    assert _new_cancel(counts, last) == "task_changed"


def test_cli_run_writes_result_and_complete_audit(tmp_path: Path) -> None:
    out = tmp_path / "run"
    rc = cli_main(["run", "--suite", "id", "--episode", "0", "--predictor", "reference",
                   "--selector", "risk", "--out", str(out)])
    assert rc == 0
    result = json.loads((out / "result.json").read_text())
    records = read_audit(out / "audit.jsonl")
    dispatched = [r for r in records if not r.rejected]
    counters = result["runtime"]
    assert len(dispatched) == counters["dispatches"]
    assert len(records) - len(dispatched) == counters["rejections"]
    ids = [r.command_id for r in dispatched]
    assert len(ids) == len(set(ids)), "every dispatched command has exactly one record"
    assert [r.seq for r in records] == list(range(1, len(records) + 1))
    assert result["predictor_calls"] == counters["predictor_calls"] > 0
    assert result["episode_id"] == "id-0000"
    assert set(result["metrics"]) >= {"success", "spl", "collisions", "path_length"}
    assert result["plant"]["nonfinite_replaced"] == 0
    trace = json.loads((out / "trajectory.json").read_text())["trace"]
    assert len(trace) == result["ticks"] // 10 + 2  # start, every 10 ticks, end
    steps = np.linalg.norm(np.diff(np.asarray(trace), axis=0), axis=1)
    assert steps.max() < 0.3  # 10 ticks at <= 1.5 m/s: a continuous path
    assert steps.sum() <= result["metrics"]["path_length"] + 1e-3


def _drive_at_step(depth: bool) -> World:
    """Wheel mode straight at a 0.10 m step slab, which the LiDAR plane (0.4 m) passes over."""
    from wavego.sim.scene import STEP_HEIGHT, Element, Kind

    slab = Element(Kind.STEP, 2.5, 0.0, 0.3, 2.0, 0.0, STEP_HEIGHT, (0.9, 0.8, 0.1, 1.0))
    scene = Scene("T", 0, (-1.0, -2.0, 9.0, 2.0), (Room(-1.0, -2.0, 9.0, 2.0),), (), (slab,),
                  (0.5, 0.5, 0.5))
    world = World(scene, (0.0, 0.0, 0.0), [], SimConfig(), np.random.default_rng(0))
    plant = SimPlant(world)
    clearance = ClearanceConfig() if depth else ClearanceConfig(depth=None)
    runtime = Runtime(predictor=Forward(), risk=NoRisk(), selector=FixedK(8),
                      goal_image=np.zeros((8, 8, 3), np.uint8),
                      task_state=initial_task_state(None),
                      config=RuntimeConfig(clearance=clearance), audit=MemoryAudit())
    cmd = None
    for _ in range(300):
        cmd = runtime.tick(plant.tick(cmd))
    return world


def test_depth_sees_a_step_the_lidar_misses() -> None:
    assert _drive_at_step(depth=False).tally.collisions == 1  # LiDAR only: drives into it
    world = _drive_at_step(depth=True)
    assert world.tally.collisions == 0
    assert 0.8 < world.pose()[0] + 0.35 < 2.2  # stopped short of the slab's face at x = 2.2


def test_learned_predictor_runs_closed_loop_with_its_goal_cue(tmp_path: Path) -> None:
    """The shipped checkpoints through the whole loop: every rollout validated, every
    dispatched command recorded once, nothing non-finite reaches the world."""
    from wavego.assembly import RunConfig
    from wavego.eval.closed_loop import run_episode
    from wavego.sim.episodes import make_suite

    episode = make_suite("id", 1, 0)[0]
    r = run_episode(episode, RunConfig(predictor="learned", selector="fixed8"), tmp_path)
    assert r.predictor_calls > 0 and r.runtime["predictor_failures"] == {}
    records = read_audit(tmp_path / "audit.jsonl")
    dispatched = [x for x in records if not x.rejected]
    assert len(dispatched) == r.runtime["dispatches"]
    assert r.plant["nonfinite_replaced"] == 0
    assert r.config["goal_head"] is not None
