"""The closed-loop runner: one episode, one executor configuration, one result file.

    from wavego.assembly import RunConfig
    from wavego.eval import run_episode
    result = run_episode(make_suite("id", 1, 0)[0], RunConfig(selector="risk"), out_dir)

It builds the env for the episode, has `wavego.assembly` build the predictor, selector, risk
estimator and reasoner the config names, opens a `JsonlAudit` and the `Runtime`, then runs
controller ticks through `SimPlant` until the task state reaches ``done`` (the runner then
declares done to the env, which scores it) or the episode's timeout. Success, SPL,
collisions and path length come from ``env.metrics()`` — ground truth — never from the
executor. Reaction latency is measured by `ReactionMonitor` from the world's obstacle oracle
(see `wavego.eval.reaction`).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from wavego._atomic import write_json
from wavego.assembly import (
    FALLBACK_THRESHOLDS,
    RunConfig,
    make_predictor,
    make_reasoner,
    make_risk_estimator,
    make_route,
    make_selector,
    resolved_threshold,
    risk_artifact_for,
)
from wavego.eval.reaction import CountingAudit, ReactionMonitor, p95, reaction_latencies
from wavego.executor import JsonlAudit, Runtime, RuntimeConfig
from wavego.reasoner import initial_task_state
from wavego.sim.config import SimConfig
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.plant import SimPlant
from wavego.sim.world import World
from wavego.types import Command, CommandKind, Observation, Subgoal, VetoCode

RESULT_VERSION = 3  # 2: reaction_needless, pre-empted events; 3: needless by veto code
TRACE_EVERY = 10  # controller ticks between recorded poses of the driven trajectory


@dataclass(frozen=True)
class EpisodeResult:
    """Everything an evaluator needs from one run; `to_dict` is the result JSON."""

    episode_id: str
    suite: str
    predictor: str
    selector: str
    interruption: bool
    metrics: dict[str, Any]
    runtime: dict[str, Any]
    plant: dict[str, int]
    predictor_calls: int
    replans: int  # every predictor call (discarded ones too): paper's replanning count
    path_replans: int  # the reference predictor's own re-plans on the true map
    reactions: list[dict[str, Any]]
    reaction_p95: float | None
    reaction_checks: int
    # cancellations whose dropped commands would have run clear, by the runtime's veto code
    # ("none": the rollout ended without a counted cancel; `wavego.eval.reaction`)
    reaction_needless: dict[str, int]
    invalidation: str
    done_declared: bool
    ticks: int
    sim_s: float
    wall_s: float
    audit_records: int
    config: dict[str, Any]
    # new collisions by what was hit (mover, wall, clutter, step, ...) and how the movers
    # behaved (`wavego.sim.yielding`): what a dynamic-OOD collision figure is made of
    contacts: dict[str, int] = field(default_factory=dict)
    movers: dict[str, Any] = field(default_factory=dict)
    version: int = RESULT_VERSION

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def done_action(world: World) -> dict[str, Any]:
    """The env action that declares the episode done: zero drive, the current height."""
    lim = world.cfg.controller.robot.limits
    lo = min(v.height[0] for v in lim.values())
    hi = max(v.height[1] for v in lim.values())
    height = min(max(world.proprio().body_height, lo), hi)
    return {"drive": np.zeros(3, np.float32), "posture": np.array([height], np.float32),
            "mode_event": 0, "done": 1}


def runtime_config(config: RunConfig, episode: EpisodeSpec) -> RuntimeConfig:
    """``config.runtime`` with the two fields the run owns: the run's interruption switch and
    the episode's terminal mode. Every other field is the caller's, copied by
    `dataclasses.replace` so a field added to `RuntimeConfig` can never be dropped here."""
    return replace(config.runtime, interruption=config.interruption,
                   terminal_mode=episode.terminal_mode)


TickObserver = Callable[[World, Observation, Runtime], None]


def run_episode(episode: EpisodeSpec, config: RunConfig, out_dir: str | Path,
                sim_config: SimConfig | None = None,
                observer: TickObserver | None = None) -> EpisodeResult:
    """Run one closed-loop episode; writes ``out_dir``/audit.jsonl, result.json and
    trajectory.json (the driven x, y every `TRACE_EVERY` ticks, for top-down plots).
    ``observer(world, obs, runtime)`` is called after every controller tick (read only: the
    episode video and rerun recorder, `wavego.ecosystem.episode_media`)."""
    t_wall = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    audit_path = out / "audit.jsonl"
    audit_path.unlink(missing_ok=True)
    env = ImageNavEnv(config=sim_config)
    first, _ = env.reset(seed=config.seed, options={"episode": episode})
    world = env.world
    if world is None:  # reset always builds one; keeps the type checker honest
        raise RuntimeError("env.reset() built no world")
    plant = SimPlant(world, warmup=False)
    inner = make_predictor(config, world, episode)
    rcfg = runtime_config(config, episode)
    route = make_route(config, episode, world)
    start = initial_task_state(episode.terminal_mode,
                               route.start_node() if route is not None else None)
    with JsonlAudit(audit_path) as jsonl:
        klog = CountingAudit(jsonl)
        runtime = Runtime(predictor=inner, risk=make_risk_estimator(config),
                          selector=make_selector(config), goal_image=first["goal_rgb"],
                          task_state=start, reasoner=make_reasoner(config, route),
                          config=rcfg, audit=klog)
        monitor = ReactionMonitor(world, config.invalidation, rcfg.clearance)
        trace: list[tuple[float, float]] = [world.pose()[:2]]
        done = _loop(env, world, plant, runtime, monitor, episode, trace, observer)
    world.tally.transitions_rejected = runtime.counters.transitions_rejected  # agent-reported
    metrics = env.metrics()
    reactions = [e.to_dict() for e in monitor.events]
    result = EpisodeResult(
        episode_id=episode.id, suite=episode.suite, predictor=config.predictor,
        selector=config.selector, interruption=config.interruption,
        metrics=metrics.as_dict(), runtime=runtime.counters.to_dict(),
        plant=plant.counters.to_dict(), predictor_calls=runtime.counters.predictor_calls,
        replans=runtime.counters.predictor_calls, path_replans=getattr(inner, "replans", 0),
        reactions=reactions, reaction_p95=p95(reaction_latencies(reactions)),
        reaction_checks=monitor.checks, reaction_needless=dict(sorted(monitor.needless.items())),
        invalidation=config.invalidation.value,
        done_declared=done, ticks=runtime.counters.ticks, sim_s=world.time,
        wall_s=time.perf_counter() - t_wall, audit_records=klog.dispatched + klog.rejected,
        config=_config_dict(config), contacts=_contacts(world), movers=_movers(world))
    trace.append(world.pose()[:2])
    write_json_atomic(out / "trajectory.json",
                      {"every_ticks": TRACE_EVERY,
                       "trace": [[round(x, 3), round(y, 3)] for x, y in trace]})
    write_json_atomic(out / "result.json", result.to_dict())
    return result


def _loop(env: ImageNavEnv, world: World, plant: SimPlant, runtime: Runtime,
          monitor: ReactionMonitor, episode: EpisodeSpec,
          trace: list[tuple[float, float]], observer: TickObserver | None = None) -> bool:
    """Controller ticks until done or timeout; returns whether done was declared. Appends the
    driven x, y to ``trace`` every `TRACE_EVERY` ticks."""
    cmd: Command | None = None
    end = episode.timeout_s - 1e-9
    cancels: dict[VetoCode, int] = {}
    while world.time < end:
        obs = plant.tick(cmd)
        monitor.observed(obs, cmd, runtime.pending())
        cmd = runtime.tick(obs)
        monitor.published(cmd, _new_cancel(runtime.counters.cancels, cancels))
        if observer is not None:
            observer(world, obs, runtime)
        if runtime.counters.ticks % TRACE_EVERY == 0:
            trace.append(world.pose()[:2])
        if runtime.task_state.subgoal is Subgoal.DONE and cmd.kind is CommandKind.STOP:
            monitor.finish()
            env.step(done_action(world))
            return True
    monitor.finish()
    return False


def _new_cancel(counts: Mapping[VetoCode, int], last: dict[VetoCode, int]) -> str | None:
    """The veto code whose cancel count rose since ``last`` (then updated to ``counts``):
    the cancellation the runtime made in the tick just run; None when it made none."""
    if sum(counts.values()) == sum(last.values()):
        return None
    veto = next(k for k, n in counts.items() if n != last.get(k, 0))
    last.clear()
    last.update(counts)
    return str(veto.value)


def _contacts(world: World) -> dict[str, int]:
    return dict(sorted(Counter(str(e.kind) for e in world.tally.contact_events).items()))


def _movers(world: World) -> dict[str, Any]:
    out: dict[str, Any] = {"yielding": world.cfg.movers.enabled, "n": len(world.movers)}
    for key in ("yields", "turns", "insists"):
        out[key] = sum(int(getattr(mv, key, 0)) for mv in world.movers)
    return out


def _config_dict(config: RunConfig) -> dict[str, Any]:
    return {"predictor": config.predictor, "selector": config.selector,
            "interruption": config.interruption,
            # the thresholds in force (given, calibrated by the risk artifact, or fallback)
            **{k: resolved_threshold(config, k) for k in FALLBACK_THRESHOLDS},
            "risk_artifact": config.risk_artifact,
            "risk_calibrated": risk_artifact_for(config) is not None, "seed": config.seed,
            "invalidation": config.invalidation.value,
            "risk_weights": asdict(config.risk_weights),
            "reasoner": asdict(config.reasoner), "reasoner_backend": config.reasoner_backend,
            "checkpoint": config.checkpoint, "goal_head": config.goal_head,
            "vlm": None if config.vlm is None else _jsonable(asdict(config.vlm)),
            "runtime": _jsonable(asdict(config.runtime)), "setting": config.setting.value}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


def write_json_atomic(path: str | Path, body: dict[str, Any]) -> None:
    """Write ``body`` as JSON to ``path`` via a temp file in the same folder and a rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    write_json(target, _jsonable(body), indent=2, allow_nan=False)
