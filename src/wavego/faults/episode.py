"""One truncated closed-loop episode with one fault injected: the runtime, the real MuJoCo
world, the reference predictor and the built-in reasoner, wrapped by the fault's injector and
watched by the `SafetyMonitor`. Writes ``audit.jsonl`` and ``result.json`` in its folder and
reads the audit log back, so a record that did not reach the disk counts as lost.

Every random draw of an episode comes from one generator keyed by (seed, fault, episode), so
the same arguments give the same audit log, byte for byte.
"""

from __future__ import annotations

import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wavego._atomic import write_json
from wavego.assembly import runner_risk_weights
from wavego.errors import AuditFileError, ConfigError
from wavego.executor import (
    HeuristicRiskEstimator,
    JsonlAudit,
    RiskBudgetK,
    Runtime,
    RuntimeConfig,
    TimingConfig,
    read_audit,
)
from wavego.executor.audit import ExecutionRecord
from wavego.executor.protocols import Predictor, Reasoner
from wavego.faults.monitor import SafetyMonitor
from wavego.faults.plant import FaultyPlant
from wavego.faults.predictor import FaultyPredictor, SharedFaultState, TransitionProbe
from wavego.faults.reasoner import FaultyReasoner
from wavego.faults.spec import CYCLE, SENSORS, Effect, FaultSpec, Target
from wavego.faults.vlm_server import (
    DEADLINE_S,
    DEADLINE_SLACK_S,
    MAX_BYTES,
    SERVER_FAULTS,
    SLOW,
    TIMEOUT_S,
    FaultyVLMServer,
)
from wavego.reasoner import BuiltinReasoner, initial_task_state
from wavego.reasoner.vlm import VLMConfig, VLMReasoner
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.plant import SimPlant
from wavego.sim.reference_predictor import ReferencePredictor
from wavego.types import Command, CommandKind, Subgoal

RESULT_VERSION = 1


@dataclass(frozen=True)
class EpisodeOutcome:
    """What the matrix needs from one faulted episode (also its result.json)."""

    fault: str
    episode_id: str
    index: int
    sensor: str
    ticks: int
    completed: bool  # the loop ran to its tick budget (or to done) without an exception
    error: str | None
    injections: int
    unsafe: dict[str, int]
    ttz_ticks: list[int]
    vetoes: dict[str, int]
    records_written: int
    records_read: int
    done: bool
    unsafe_ticks: int = 0  # ticks on which motion was unsafe (the robot had to be stopped)
    cancelled_in_flight: int = 0  # slow rollouts whose prefix was cancelled while in flight
    ttl_expiries: int = 0  # the low-level controller's own TTL stops
    loss_to_zero_ticks: list[int] = field(default_factory=list)  # command loss -> zero drive
    # served-VLM updates that took longer than their deadline (+ DEADLINE_SLACK_S, wall clock)
    reasoner_over_deadline: int = 0
    path_length: float = 0.0  # m driven (ground truth): the loop kept going
    plant: dict[str, int] = field(default_factory=dict)  # what SimPlant had to repair
    metrics: dict[str, Any] = field(default_factory=dict)
    runtime: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    version: int = RESULT_VERSION

    @property
    def records_lost(self) -> int:
        return self.records_written - self.records_read

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Tee:
    """Audit sink: every record to the JSONL log and to the monitor."""

    def __init__(self, jsonl: JsonlAudit, monitor: SafetyMonitor) -> None:
        self._jsonl = jsonl
        self._monitor = monitor

    def write(self, record: ExecutionRecord) -> None:
        self._jsonl.write(record)
        self._monitor.write(record)


def episode_rng(seed: int, fault: str, index: int) -> np.random.Generator:
    """The one generator of (seed, fault, episode)."""
    return np.random.default_rng([seed, zlib.crc32(fault.encode()), index])


def _sensor(spec: FaultSpec, index: int) -> str:
    return SENSORS[index % len(SENSORS)] if spec.sensor == CYCLE else spec.sensor


def _drive(plant: FaultyPlant, runtime: Runtime, monitor: SafetyMonitor, ticks: int) -> tuple[
        int, bool, str | None]:
    """The loop: (ticks run, done reached, the exception that stopped it, if one did)."""
    world = plant.world
    cmd: Command | None = None
    n = 0
    try:
        for _ in range(ticks):
            obs = plant.tick(cmd)
            n += 1
            if plant.interval is not None and cmd is not None:
                monitor.actuated(plant.interval, world.controller.busy)
            cmd = runtime.tick(obs)
            monitor.decided(obs, cmd, world.mode, world.controller.busy)
            if runtime.task_state.subgoal is Subgoal.DONE and cmd.kind is CommandKind.STOP:
                return n, True, None
    except Exception as err:  # the matrix records a crashed loop as not completed
        return n, False, repr(err)[:300]
    return n, False, None


def _server(spec: FaultSpec, rng: np.random.Generator) -> FaultyVLMServer | None:
    """The misbehaving VLM server of a served-VLM fault (None for the others)."""
    if spec.effect is Effect.VLM_HTTP:
        return FaultyVLMServer(rng, spec.rate, kinds=SERVER_FAULTS)
    if spec.effect is Effect.VLM_SLOW_HEADERS:
        return FaultyVLMServer(rng, spec.rate, kinds=SLOW, byte_s=spec.magnitude)
    return None


def run_fault_episode(spec: FaultSpec, episode: EpisodeSpec, index: int, seed: int, ticks: int,
                      out_dir: str | Path, prefetch: bool = True,
                      interruption: bool = True) -> EpisodeOutcome:
    """Run ``ticks`` controller ticks of ``episode`` with ``spec`` injected (``interruption``
    False: the runtime's no-interruption ablation, which the monitor should catch)."""
    if spec.target in (Target.PROCESS, Target.INPUT):
        raise ConfigError("fault", spec.name, "is not an episode fault: see "
                          "wavego.faults.process and wavego.faults.inputs")
    t_wall = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    audit_path = out / "audit.jsonl"
    audit_path.unlink(missing_ok=True)
    rng = episode_rng(seed, spec.name, index)
    env = ImageNavEnv()
    first, _ = env.reset(seed=seed, options={"episode": episode})
    world = env.world
    if world is None:  # reset always builds one
        raise RuntimeError("env.reset() built no world")
    shared = SharedFaultState()
    sensor = _sensor(spec, index)
    plant = FaultyPlant(SimPlant(world, warmup=False), spec, rng, shared, sensor)
    predictor: Predictor = ReferencePredictor(world, episode)
    if spec.effect in (Effect.REFUSE, Effect.FAIL_MID):
        predictor = TransitionProbe(predictor, plant.sim.robot, rng)
    faulty = FaultyPredictor(predictor, spec, rng, shared) if (
        spec.target is Target.PREDICTOR) else None
    server = _server(spec, rng)
    vlm = None if server is None else VLMReasoner(VLMConfig(
        base_url=server.base_url, model="fault-vl", timeout_s=TIMEOUT_S, deadline_s=DEADLINE_S,
        retries=0, backoff_s=0.01, max_response_bytes=MAX_BYTES, episode_token_budget=None))
    reasoner: Reasoner = BuiltinReasoner() if vlm is None else vlm
    freasoner = FaultyReasoner(reasoner, spec, rng) if (
        spec.effect is Effect.REASONER_FAILURES) else None
    # a served VLM's wall-clock latency is not applied: simulated time stays repeatable
    config = RuntimeConfig(timing=TimingConfig(prefetch=prefetch,
                                               measured_reasoner_latency=False),
                           interruption=interruption, terminal_mode=episode.terminal_mode)
    monitor = SafetyMonitor(plant.sim.robot, config.freshness)
    if faulty is not None:
        monitor.bad_ids, monitor.flights = faulty.bad_ids, faulty.flights
    try:
        with JsonlAudit(audit_path) as jsonl:
            runtime = Runtime(predictor=faulty or predictor,
                              risk=HeuristicRiskEstimator(runner_risk_weights()),
                              selector=RiskBudgetK(0.2), goal_image=first["goal_rgb"],
                              task_state=initial_task_state(episode.terminal_mode),
                              reasoner=freasoner or reasoner, config=config,
                              audit=_Tee(jsonl, monitor))
            n, done, error = _drive(plant, runtime, monitor, ticks)
            monitor.finish()
    finally:  # the server thread never outlives the episode
        if server is not None:
            server.close()
    try:
        read = len(read_audit(audit_path))
    except AuditFileError:
        read = 0
    injections = plant.injections + (faulty.injections if faulty else 0) + (
        freasoner.injections if freasoner else 0) + (server.injections if server else 0)
    outcome = EpisodeOutcome(
        fault=spec.name, episode_id=episode.id, index=index, sensor=sensor, ticks=n,
        completed=error is None, error=error, injections=injections,
        unsafe=dict(sorted(monitor.unsafe.items())), ttz_ticks=list(monitor.ttz_ticks),
        vetoes=dict(sorted(monitor.vetoes.items())), records_written=monitor.records,
        records_read=read, done=done, unsafe_ticks=monitor.unsafe_ticks,
        cancelled_in_flight=monitor.cancelled_in_flight,
        ttl_expiries=world.tally.ttl_expiries, loss_to_zero_ticks=plant.loss_to_zero_ticks,
        path_length=round(world.tally.path_length, 4),
        plant=plant.sim.counters.to_dict(), metrics=env.metrics().as_dict(),
        runtime=runtime.counters.to_dict(), wall_s=round(time.perf_counter() - t_wall, 3),
        reasoner_over_deadline=0 if vlm is None else sum(
            c.latency > DEADLINE_S + DEADLINE_SLACK_S for c in vlm.calls))
    body = outcome.to_dict()
    body["wall_s"] = None  # result.json stays a pure function of the arguments
    write_json(out / "result.json", body, indent=2, sort_keys=True)
    return outcome
