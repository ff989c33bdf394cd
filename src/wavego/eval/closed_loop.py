"""The closed-loop runner: one episode, one executor configuration, one result file.

    from wavego.eval import RunConfig, run_episode
    result = run_episode(make_suite("id", 1, 0)[0], RunConfig(selector="risk"), out_dir)

It builds the env for the episode, the predictor and the selector by name, the built-in
reasoner, a `JsonlAudit` and the `Runtime`, then runs controller ticks through `SimPlant`
until the task state reaches ``done`` (the runner then declares done to the env, which scores
it) or the episode's timeout. Success, SPL, collisions and path length come from
``env.metrics()`` — ground truth — never from the executor. Reaction latency is measured by
`ReactionMonitor` from the world's obstacle oracle (see `wavego.eval.reaction`).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wavego._atomic import write_json
from wavego.errors import ConfigError
from wavego.eval.reaction import CountingAudit, Invalidation, ReactionMonitor, p95
from wavego.executor import (
    EntropyK,
    FixedK,
    HeuristicRiskEstimator,
    HeuristicWeights,
    JsonlAudit,
    PrefixSelector,
    Runtime,
    RuntimeConfig,
    UncertaintyK,
)
from wavego.executor.protocols import Predictor, Reasoner, RiskEstimator
from wavego.executor.selectors import RiskBudgetK
from wavego.reasoner import BuiltinReasoner, BuiltinReasonerConfig, initial_task_state
from wavego.reasoner.vlm import VLMConfig, VLMReasoner
from wavego.sim.config import SimConfig
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.plant import SimPlant
from wavego.sim.reference_predictor import ReferencePredictor
from wavego.sim.world import World
from wavego.types import Command, CommandKind, Subgoal

PREDICTORS: tuple[str, ...] = ("reference", "learned", "action_only", "nwm_cem", "futurenav")
DEFAULT_CHECKPOINT = "checkpoints/predictor"
DEFAULT_GOAL_HEAD = "checkpoints/goal_head"
DEFAULT_RISK_ARTIFACT = "checkpoints/risk"
REASONERS: tuple[str, ...] = ("builtin", "vlm")
SELECTORS: tuple[str, ...] = ("fixed4", "fixed8", "fixed16", "entropy", "uncertainty", "risk")
RESULT_VERSION = 1
TRACE_EVERY = 10  # controller ticks between recorded poses of the driven trajectory


def runner_risk_weights() -> HeuristicWeights:
    """The untrained heuristic's weights as this runner uses them: its default LiDAR
    proximity term (0.4 per step from 0.6 m of gap, with the body as a 0.35 m disc) makes
    every door and wall-side pass K = 0 at any useful δ, and its per-step mode-change term
    (0.05 on every step of a proposal chunk) vetoes every transition; both are softened here.
    Hand-set,
    not calibrated; the calibrated risk model replaces all of this."""
    return HeuristicWeights(proximity=0.04, proximity_scale=0.3, mode_change=0.01)


@dataclass(frozen=True)
class RunConfig:
    """What one closed-loop run varies. Thresholds are hand-set defaults, not tuned values."""

    predictor: str = "reference"
    selector: str = "risk"
    interruption: bool = True
    # thresholds; None: the value chosen on `calib` in the risk artifact when it applies
    # (learned predictor, same checkpoint), else the hand-set `FALLBACK_THRESHOLDS`
    delta: float | None = None  # risk budget δ of RiskBudgetK
    entropy_threshold: float | None = None  # EntropyK θ (nats)
    uncertainty_threshold: float | None = None  # UncertaintyK θ
    seed: int = 0  # env reset seed (sensor noise)
    invalidation: Invalidation = Invalidation.FROZEN
    risk_weights: HeuristicWeights = field(default_factory=runner_risk_weights)
    reasoner: BuiltinReasonerConfig = field(default_factory=BuiltinReasonerConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    # "builtin" (default) or "vlm": a served vision-language model (`vlm` says where; its API
    # key is read from the environment variable that `VLMConfig.api_key_env` names)
    reasoner_backend: str = "builtin"
    vlm: VLMConfig | None = None
    # the learned predictor's checkpoint folder, and the terminal-event head that gives its
    # rollouts a goal cue (None: no cue, the reasoner falls back to image similarity)
    checkpoint: str = DEFAULT_CHECKPOINT
    goal_head: str | None = DEFAULT_GOAL_HEAD
    # the calibrated risk model (`wavego calibrate`); used by selector "risk" when it was
    # calibrated for this predictor checkpoint, else the untrained heuristic (None: always)
    risk_artifact: str | None = DEFAULT_RISK_ARTIFACT

    def __post_init__(self) -> None:
        if self.predictor not in PREDICTORS:
            raise ConfigError("predictor", self.predictor, f"must be one of {PREDICTORS}")
        if self.selector not in SELECTORS:
            raise ConfigError("selector", self.selector, f"must be one of {SELECTORS}")
        if self.reasoner_backend not in REASONERS:
            raise ConfigError("reasoner_backend", self.reasoner_backend,
                              f"must be one of {REASONERS}")
        if not isinstance(self.invalidation, Invalidation):
            object.__setattr__(self, "invalidation", Invalidation(self.invalidation))


FALLBACK_THRESHOLDS = {"delta": 0.2, "entropy_threshold": 1.0, "uncertainty_threshold": 0.15}


def risk_artifact_for(config: RunConfig) -> Any:
    """The calibrated risk artifact when it applies to this run's predictor, else None (no
    artifact, the reference predictor, or a learned checkpoint it was not calibrated for —
    then with a warning: re-run scripts/make_risk.sh)."""
    if config.risk_artifact is None or config.predictor != "learned":
        return None
    path = Path(config.risk_artifact)
    if not (path / "manifest.json").is_file():
        return None
    from wavego._atomic import sha256_file
    from wavego.risk.artifact import load_risk_artifact

    art = _cached(("risk", str(path)), lambda: load_risk_artifact(path))
    ckpt = Path(config.checkpoint) / "manifest.json"
    if not ckpt.is_file() or sha256_file(ckpt) != art.predictor_id:
        warnings.warn(f"risk artifact {path} was calibrated for another predictor checkpoint "
                      f"than {config.checkpoint}; using the untrained heuristic", stacklevel=2)
        return None
    return art


def resolved_threshold(config: RunConfig, name: str) -> float:
    """``config.<name>`` or, when None, the artifact's calibrated value or the fallback."""
    value = getattr(config, name)
    if value is not None:
        return float(value)
    art = risk_artifact_for(config)
    return float(art.thresholds[name]) if art is not None else FALLBACK_THRESHOLDS[name]


def make_risk_estimator(config: RunConfig) -> RiskEstimator:
    """The calibrated estimator of the risk artifact when it applies, else the heuristic (a
    fresh one per episode: the calibrated one keeps the previous scan)."""
    art = risk_artifact_for(config)
    if art is None:
        return HeuristicRiskEstimator(config.risk_weights)
    from wavego.risk.artifact import CalibratedRiskEstimator

    return CalibratedRiskEstimator(art)


def make_selector(config: RunConfig) -> PrefixSelector:
    """The prefix selector named by ``config.selector``."""
    name = config.selector
    if name.startswith("fixed"):
        return FixedK(int(name[len("fixed"):]))
    if name == "entropy":
        return EntropyK(resolved_threshold(config, "entropy_threshold"))
    if name == "uncertainty":
        return UncertaintyK(resolved_threshold(config, "uncertainty_threshold"))
    if name == "risk":
        return RiskBudgetK(resolved_threshold(config, "delta"))
    raise ConfigError("selector", name, f"must be one of {SELECTORS}")


def make_reasoner(config: RunConfig) -> Reasoner:
    """The task-state reasoner ``config`` names (a fresh one per episode)."""
    if config.reasoner_backend == "vlm":
        return VLMReasoner.from_env(config.vlm or VLMConfig())
    return BuiltinReasoner(config.reasoner)


def make_predictor(config: RunConfig, world: World, episode: EpisodeSpec) -> Predictor:
    """The predictor ``config.predictor`` names: the reference TEST DEVICE (privileged), or
    the learned world–action model from ``config.checkpoint`` (with the goal cue of
    ``config.goal_head`` when given). Learned models load lazily: torch only when asked."""
    if config.predictor == "reference":
        return ReferencePredictor(world, episode)
    if config.predictor == "learned":
        from wavego.predictor.cued import GoalCuedPredictor
        from wavego.predictor.inference import LearnedPredictor

        ckpt, goal_path = config.checkpoint, config.goal_head
        learned: LearnedPredictor = _cached(("learned", ckpt), lambda: LearnedPredictor(ckpt))
        if goal_path is None:
            return learned
        from wavego.predictor.goal_head import GoalRecognizer

        head = _cached(("goal", goal_path), lambda: GoalRecognizer(goal_path))
        return GoalCuedPredictor(learned, head)
    if config.predictor in ("action_only", "nwm_cem", "futurenav"):  # docs/baselines.md
        from wavego.baselines import (
            DEFAULT_CHECKPOINTS,
            MeasuredPredictor,
            baseline_predictor,
            load_baseline,
        )

        name = config.predictor
        path = DEFAULT_CHECKPOINTS[name] if config.checkpoint == DEFAULT_CHECKPOINT else (
            config.checkpoint)
        # the loaded model is shared; the predictor is fresh (the CEM planner's rng restarts)
        base: Predictor = baseline_predictor(_cached((name, path),
                                                     lambda: load_baseline(path, name)))
        if config.goal_head is not None:  # the same learned goal cue as "learned" gets
            from wavego.predictor.cued import GoalCuedPredictor
            from wavego.predictor.goal_head import GoalRecognizer

            gpath = config.goal_head
            base = GoalCuedPredictor(base, _cached(("goal", gpath), lambda: GoalRecognizer(gpath)))
        if name == "nwm_cem":  # its measured compute per call is its simulated latency
            return MeasuredPredictor(base, config.runtime.timing.predictor_latency)
        return base
    raise ConfigError("predictor", config.predictor, f"must be one of {PREDICTORS}")


_MODELS: dict[tuple[str, str], Any] = {}


def _cached(key: tuple[str, str], load: Callable[[], Any]) -> Any:
    """One loaded (and hash-checked) model per path per process, reused across episodes."""
    if key not in _MODELS:
        _MODELS[key] = load()
    return _MODELS[key]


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
    invalidation: str
    done_declared: bool
    ticks: int
    sim_s: float
    wall_s: float
    audit_records: int
    config: dict[str, Any]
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


def run_episode(episode: EpisodeSpec, config: RunConfig, out_dir: str | Path,
                sim_config: SimConfig | None = None) -> EpisodeResult:
    """Run one closed-loop episode; writes ``out_dir``/audit.jsonl, result.json and
    trajectory.json (the driven x, y every `TRACE_EVERY` ticks, for top-down plots)."""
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
    rcfg = RuntimeConfig(timing=config.runtime.timing, freshness=config.runtime.freshness,
                         clearance=config.runtime.clearance, residual=config.runtime.residual,
                         gate=config.runtime.gate, candidates=config.runtime.candidates,
                         interruption=config.interruption, terminal_mode=episode.terminal_mode)
    with JsonlAudit(audit_path) as jsonl:
        klog = CountingAudit(jsonl)
        runtime = Runtime(predictor=inner, risk=make_risk_estimator(config),
                          selector=make_selector(config), goal_image=first["goal_rgb"],
                          task_state=initial_task_state(episode.terminal_mode),
                          reasoner=make_reasoner(config), config=rcfg, audit=klog)
        monitor = ReactionMonitor(world, config.invalidation)
        trace: list[tuple[float, float]] = [world.pose()[:2]]
        done = _loop(env, world, plant, runtime, monitor, episode, trace)
    world.tally.transitions_rejected = runtime.counters.transitions_rejected  # agent-reported
    metrics = env.metrics()
    latencies = [e.latency for e in monitor.events if e.latency is not None]
    result = EpisodeResult(
        episode_id=episode.id, suite=episode.suite, predictor=config.predictor,
        selector=config.selector, interruption=config.interruption,
        metrics=metrics.as_dict(), runtime=runtime.counters.to_dict(),
        plant=plant.counters.to_dict(), predictor_calls=runtime.counters.predictor_calls,
        replans=runtime.counters.predictor_calls, path_replans=getattr(inner, "replans", 0),
        reactions=[e.to_dict() for e in monitor.events], reaction_p95=p95(latencies),
        reaction_checks=monitor.checks, invalidation=config.invalidation.value,
        done_declared=done, ticks=runtime.counters.ticks, sim_s=world.time,
        wall_s=time.perf_counter() - t_wall, audit_records=klog.dispatched + klog.rejected,
        config=_config_dict(config))
    trace.append(world.pose()[:2])
    write_json_atomic(out / "trajectory.json",
                      {"every_ticks": TRACE_EVERY,
                       "trace": [[round(x, 3), round(y, 3)] for x, y in trace]})
    write_json_atomic(out / "result.json", result.to_dict())
    return result


def _loop(env: ImageNavEnv, world: World, plant: SimPlant, runtime: Runtime,
          monitor: ReactionMonitor, episode: EpisodeSpec,
          trace: list[tuple[float, float]]) -> bool:
    """Controller ticks until done or timeout; returns whether done was declared. Appends the
    driven x, y to ``trace`` every `TRACE_EVERY` ticks."""
    cmd: Command | None = None
    end = episode.timeout_s - 1e-9
    while world.time < end:
        obs = plant.tick(cmd)
        monitor.observed(obs, cmd, runtime.pending())
        cmd = runtime.tick(obs)
        monitor.published(cmd)
        if runtime.counters.ticks % TRACE_EVERY == 0:
            trace.append(world.pose()[:2])
        if runtime.task_state.subgoal is Subgoal.DONE and cmd.kind is CommandKind.STOP:
            monitor.finish()
            env.step(done_action(world))
            return True
    monitor.finish()
    return False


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
            "runtime": _jsonable(asdict(config.runtime))}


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
