"""`deploy_episode`: one episode through `WallClockRuntime` on a wall-clock plant.

    from wavego.deploy.run import deploy_episode
    result = deploy_episode(episode, RunConfig(), "ros2", Path("runs/deploy"))

The plant is ``ros2`` (a robot or ``wavego sim serve`` over Zenoh, `Ros2Plant`),
``unitree`` (a Go2-W or ``wavego sim serve --plant unitree`` on the Unitree SDK2 wire over
CycloneDDS, `UnitreePlant`) or ``sim`` (the MuJoCo world in this process, ticked once per
wall-clock period). The episode is also
built here: the goal image, the route memory and, for the reference predictor, the map.
Writes ``audit.jsonl`` (every dispatch and rejection), ``timing.jsonl`` (every overrun),
``deploy.mcap`` (commands, sensors and executor decisions, `recording.McapRecorder`; off
with ``record=False``) and ``deploy.json`` (counters, loop timing, plug-in latencies, the
plant's repairs, the recorded message counts, the tick thread's scheduling policy). The tick
thread asks for ``SCHED_FIFO`` (`wavego.executor.scheduling`): without it the 50 Hz tick
waits behind the predictor, the middleware and the served simulator for a core.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from wavego.assembly import (
    RunConfig,
    Setting,
    make_predictor,
    make_reasoner,
    make_risk_estimator,
    make_selector,
)
from wavego.deploy.recording import McapRecorder, TeeAudit
from wavego.deploy.ros2_node import Ros2Topics
from wavego.deploy.ros2_plant import Ros2Plant
from wavego.deploy.serve import episode_world
from wavego.deploy.truth import GroundTruthWorld
from wavego.deploy.zenoh_link import PlantUnavailable, ZenohLink
from wavego.errors import ConfigError
from wavego.eval.closed_loop import runtime_config, write_json_atomic
from wavego.executor import JsonlAudit
from wavego.executor.protocols import Predictor
from wavego.executor.realtime import LoopStats, Overrun, WallClockConfig, WallClockRuntime
from wavego.executor.realtime import run_ticks as _run_ticks
from wavego.executor.scheduling import check_priority
from wavego.reasoner import initial_task_state
from wavego.route.tracker import LiveRoute, RouteTracker
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.plant import SimPlant
from wavego.sim.reference_predictor import ReferencePredictor
from wavego.sim.world import World
from wavego.teach.cache import RouteCache
from wavego.types import Command, CommandKind, Observation, Subgoal

if TYPE_CHECKING:
    from wavego.deploy.dds_link import DdsLink
    from wavego.deploy.unitree_serve import UnitreeTopics

PLANTS = ("ros2", "unitree", "sim")
DEFAULT_RT_PRIORITY = 50  # SCHED_FIFO priority of the tick thread (ros2_control's default)


class _WirePlant(Protocol):
    """What the deploy reads of a plant on a wire (`Ros2Plant`, `UnitreePlant`)."""

    origin: float
    bad_messages: int
    last_bad: str | None
    ground_truth: dict[str, Any] | None

    @property
    def ground_truth_topic(self) -> str: ...
    @property
    def odometry(self) -> tuple[float, float, float]: ...
    def now(self) -> float: ...
    def wait_ready(self, timeout: float) -> None: ...
    def observe(self) -> Observation: ...
    def send(self, command: Command) -> None: ...
    def declare_done(self) -> None: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class DeployResult:
    """The deploy side's summary; `to_dict` is deploy.json."""

    episode_id: str
    plant: str
    predictor: str
    done_declared: bool
    ticks: int
    overruns: int
    skipped_ticks: int
    period_p50_ms: float
    period_p99_ms: float
    jitter_p99_ms: float  # |period - nominal| p99
    tick_p99_ms: float
    late_predictions: int
    late_task_states: int
    predictor_latency_p50_ms: float | None
    # ros2: from the capture stamp of the newest reading in a tick's observation to the
    # publication of that tick's command (transport + executor); None on the sim plant
    obs_to_command_p95_ms: float | None
    runtime: dict[str, Any]
    plant_counters: dict[str, Any]
    recorded: dict[str, int]  # deploy.mcap: messages per channel ({} when not recording)
    # the tick thread's scheduling: SCHED_FIFO asked for / given, and why not
    realtime: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class SimWirePlant:
    """The in-process world as a wall-clock plant: one world tick per `send`."""

    def __init__(self, world: World) -> None:
        self.plant = SimPlant(world, warmup=False)
        self._obs = self.plant.observe()

    def observe(self) -> Observation:
        return self._obs

    def send(self, command: Command) -> None:
        self._obs = self.plant.tick(command)


def timing_figures(stats: LoopStats) -> dict[str, float]:
    """Period p50/p99, |period - nominal| p99 and tick duration p99, in ms."""
    if stats.ticks < 2:
        return {"period_p50_ms": float("nan"), "period_p99_ms": float("nan"),
                "jitter_p99_ms": float("nan"), "tick_p99_ms": float("nan")}
    periods = np.diff(np.asarray(stats.starts)) * 1e3
    return {"period_p50_ms": float(np.percentile(periods, 50)),
            "period_p99_ms": float(np.percentile(periods, 99)),
            "jitter_p99_ms": float(np.percentile(np.abs(periods - stats.period * 1e3), 99)),
            "tick_p99_ms": float(np.percentile(np.asarray(stats.durations) * 1e3, 99))}


def deploy_episode(episode: EpisodeSpec, config: RunConfig, plant_name: str, out: Path, *,
                   link: ZenohLink | None = None, topics: Ros2Topics | None = None,
                   wait_s: float = 5.0, max_s: float | None = None,
                   wall: WallClockConfig | None = None, dds: DdsLink | None = None,
                   unitree_topics: UnitreeTopics | None = None,
                   record: bool = True,
                   rt_priority: int | None = DEFAULT_RT_PRIORITY) -> DeployResult:
    """Run ``episode`` on the plant ``plant_name`` in wall-clock time; see the module doc.
    The tick thread runs under ``SCHED_FIFO`` at ``rt_priority`` where the OS allows it
    (None: the normal policy); ``deploy.json``'s ``realtime`` says what it got."""
    if plant_name not in PLANTS:
        raise ConfigError("plant", plant_name, f"must be one of {PLANTS}")
    if rt_priority is not None:
        check_priority(rt_priority)  # before the robot is waited for, not at the first tick
    out.mkdir(parents=True, exist_ok=True)
    for name in ("audit.jsonl", "timing.jsonl", "deploy.mcap"):
        (out / name).unlink(missing_ok=True)
    _, shadow, first = episode_world(episode, config.seed)
    ros: _WirePlant | None = None
    plant: _WirePlant | SimWirePlant
    truth = config.predictor == "reference"
    if plant_name == "ros2":
        ros = Ros2Plant(link or ZenohLink(), topics, ground_truth=truth)
        plant = ros
    elif plant_name == "unitree":
        from wavego.deploy.dds_link import DdsLink
        from wavego.deploy.unitree_plant import UnitreePlant

        ros = UnitreePlant(dds or DdsLink(), unitree_topics, ground_truth=truth)
        plant = ros
    else:
        plant = SimWirePlant(shadow)
    recorder: McapRecorder | None = None
    try:
        if ros is not None:
            ros.wait_ready(wait_s)
        if record:
            wired = ros
            recorder = McapRecorder(out / "deploy.mcap",
                                    wired.origin if wired is not None else time.time(),
                                    (lambda: wired.odometry) if wired is not None
                                    else shadow.odometry)
        predictor = _predictor(config, episode, shadow, ros, wait_s)
        route = _route(config, episode, shadow, ros)
        start = initial_task_state(episode.terminal_mode,
                                   route.start_node() if route is not None else None)
        with JsonlAudit(out / "audit.jsonl") as audit, (out / "timing.jsonl").open(
                "w", encoding="utf-8") as timing, WallClockRuntime(
                predictor=predictor, risk=make_risk_estimator(config),
                selector=make_selector(config), goal_image=first["goal_rgb"],
                task_state=start, reasoner=make_reasoner(config, route),
                config=runtime_config(config, episode),
                audit=audit if recorder is None else TeeAudit(audit, recorder),
                wall=wall) as rt:
            last_t = [0.0]

            def overrun(o: Overrun) -> None:
                timing.write(json.dumps(asdict(o)) + "\n")
                timing.flush()
                if recorder is not None:
                    recorder.overrun(o, last_t[0])

            ages: list[float] = []

            def published(obs: Observation, cmd: Command) -> None:
                last_t[0] = cmd.stamp
                if recorder is not None:
                    recorder.tick(obs, cmd, cmd.stamp)
                if ros is not None:
                    newest = max(obs.rgbd_stamp, obs.lidar_stamp, obs.proprio.stamp)
                    ages.append(ros.now() - newest)

            def finished(obs: Observation, cmd: Command) -> bool:
                return rt.task_state.subgoal is Subgoal.DONE and cmd.kind is CommandKind.STOP

            tick = rt.config.timing.tick
            limit = episode.timeout_s if max_s is None else min(max_s, episode.timeout_s)
            stats = _run_ticks(rt, plant, period=tick, stop=finished,
                               max_ticks=int(limit / tick), on_tick=published,
                               on_overrun=overrun, rt_priority=rt_priority)
            done = rt.task_state.subgoal is Subgoal.DONE
            if done and ros is not None:
                for _ in range(3):  # one sample may be lost while the link settles
                    ros.declare_done()
                    time.sleep(0.05)
            lat = rt.predictor_worker.latencies
            result = DeployResult(
                episode_id=episode.id, plant=plant_name, predictor=config.predictor,
                done_declared=done, ticks=stats.ticks, overruns=len(stats.overruns),
                skipped_ticks=stats.skipped, **timing_figures(stats),
                late_predictions=rt.late_predictions, late_task_states=rt.late_task_states,
                predictor_latency_p50_ms=float(np.median(lat) * 1e3) if lat else None,
                obs_to_command_p95_ms=float(np.percentile(ages, 95) * 1e3) if ages else None,
                runtime=rt.counters.to_dict(),
                plant_counters=_counters(ros) if ros is not None
                else cast(SimWirePlant, plant).plant.counters.to_dict(),
                recorded=dict(recorder.counts) if recorder is not None else {},
                realtime=asdict(stats.realtime))
    finally:
        if recorder is not None:
            recorder.close()
        if ros is not None:
            ros.close()
    write_json_atomic(out / "deploy.json", result.to_dict())
    return result


def _counters(ros: _WirePlant) -> dict[str, Any]:
    out: dict[str, Any] = {"bad_messages": ros.bad_messages, "last_bad": ros.last_bad}
    for name in ("rejected", "last_rejected"):  # the Unitree plant's sport-service answers
        if hasattr(ros, name):
            out[name] = getattr(ros, name)
    return out


def _predictor(config: RunConfig, episode: EpisodeSpec, shadow: World,
               ros: _WirePlant | None, wait_s: float) -> Predictor:
    """The predictor; over the wire the reference one reads the served ground truth."""
    if config.predictor != "reference" or ros is None:
        return make_predictor(config, shadow, episode)
    end = time.monotonic() + wait_s
    while ros.ground_truth is None and time.monotonic() < end:
        time.sleep(0.02)
    if ros.ground_truth is None:
        raise PlantUnavailable(f"the reference predictor needs {ros.ground_truth_topic} "
                               "(wavego sim serve publishes it); nothing arrived")
    view = GroundTruthWorld(shadow, lambda: ros.ground_truth, ros.origin)
    # duck-typed: the predictor reads cfg, scene, grid, pose(), mode, time, movers only
    return ReferencePredictor(cast(World, view), episode)


def _route(config: RunConfig, episode: EpisodeSpec, shadow: World, ros: _WirePlant | None
           ) -> LiveRoute | None:
    """The route memory, localised on from the plant's odometry (route setting)."""
    if config.setting is Setting.IMAGE:
        return None
    route = RouteCache(config.route_cache).get(episode)
    odometry = (lambda: ros.odometry) if ros is not None else shadow.odometry
    return LiveRoute(RouteTracker(route), odometry)
