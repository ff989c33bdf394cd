"""Config → objects: the predictor, selector, risk estimator and reasoner of one run.

    predictor = make_predictor(config, world, episode)
    runtime = Runtime(predictor=predictor, risk=make_risk_estimator(config),
                      selector=make_selector(config), reasoner=make_reasoner(config), ...)

The one place a name becomes a configured object, below every user of it: the closed-loop
runner (`wavego.eval.closed_loop`), the long episode, the risk collection and threshold sweep
(`wavego.calibrate`) and the fault matrix. Learned models load lazily (torch only when a run
asks for one) and once per process (`wavego.assembly.cache`).
"""

from __future__ import annotations

import warnings

from wavego import paths
from wavego._atomic import sha256_file
from wavego.assembly.cache import cached
from wavego.assembly.config import FALLBACK_THRESHOLDS, PREDICTORS, SELECTORS, RunConfig, Setting
from wavego.baselines.registry import baseline_names, get_baseline
from wavego.errors import ConfigError
from wavego.executor import EntropyK, FixedK, HeuristicRiskEstimator, PrefixSelector, UncertaintyK
from wavego.executor.protocols import Predictor, Reasoner, RiskEstimator
from wavego.executor.selectors import RiskBudgetK
from wavego.reasoner import BuiltinReasoner
from wavego.reasoner.vlm import VLMConfig, VLMReasoner
from wavego.risk.artifact import CalibratedRiskEstimator, RiskArtifact, load_risk_artifact
from wavego.route.tracker import LiveRoute, RouteTracker
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.reference_predictor import ReferencePredictor
from wavego.sim.world import World
from wavego.teach.cache import RouteCache


def risk_artifact_for(config: RunConfig) -> RiskArtifact | None:
    """The calibrated risk artifact when it applies to this run's predictor, else None (no
    artifact, the reference predictor, or a learned checkpoint it was not calibrated for —
    then with a warning: re-run scripts/make_risk.sh)."""
    if config.risk_artifact is None or config.predictor != "learned":
        return None
    path = paths.locate(config.risk_artifact)
    if not (path / "manifest.json").is_file():
        return None
    art: RiskArtifact = cached(("risk", str(path)), lambda: load_risk_artifact(path))
    ckpt = paths.locate(config.checkpoint) / "manifest.json"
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


def make_reasoner(config: RunConfig, route: LiveRoute | None = None) -> Reasoner:
    """The task-state reasoner ``config`` names (a fresh one per episode); in the route
    setting it localises on ``route`` and carries the next node in c_t."""
    if config.reasoner_backend == "vlm":
        return VLMReasoner.from_env(config.vlm or VLMConfig(), route=route)
    return BuiltinReasoner(config.reasoner, route=route)


def make_route(config: RunConfig, episode: EpisodeSpec, world: World) -> LiveRoute | None:
    """The episode's route memory, localised on from ``world``'s drifting odometry (route
    setting; recorded once by a teach run and cached under ``config.route_cache``), or None
    in the image setting."""
    if config.setting is Setting.IMAGE:
        return None
    route = RouteCache(config.route_cache).get(episode)
    return LiveRoute(RouteTracker(route), world.odometry)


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
        learned: LearnedPredictor = cached(("learned", ckpt), lambda: LearnedPredictor(ckpt))
        if goal_path is None:
            return learned
        from wavego.predictor.goal_head import GoalRecognizer

        head = cached(("goal", goal_path), lambda: GoalRecognizer(goal_path))
        return GoalCuedPredictor(learned, head)
    if config.predictor in baseline_names():  # docs/baselines.md
        return _baseline_predictor(config, episode)
    raise ConfigError("predictor", config.predictor, f"must be one of {PREDICTORS}")


def _baseline_predictor(config: RunConfig, episode: EpisodeSpec) -> Predictor:
    """A baseline's predictor from its checkpoint folder (``checkpoints/<name>`` unless the
    config names another than the learned predictor's default), planning toward the next
    route node's image in the route setting where its spec says so, with the same learned
    goal cue as "learned" gets, and its measured compute as latency where its spec says so."""
    from wavego.baselines.checkpoint import load_baseline
    from wavego.baselines.factory import baseline_predictor
    from wavego.baselines.latency import (
        LATENCY_FILE,
        ChargedPredictor,
        MeasuredPredictor,
        load_charge,
    )

    name = config.predictor
    path = paths.method_checkpoint(name) if config.checkpoint == paths.PREDICTOR else (
        config.checkpoint)
    # the loaded model is shared; the predictor is fresh (the CEM planner's rng restarts)
    base: Predictor = baseline_predictor(cached((name, path),
                                                lambda: load_baseline(path, name)))
    if get_baseline(name).route_subgoal and config.setting is Setting.ROUTE:
        from wavego.baselines.subgoal import RouteSubgoalPredictor

        base = RouteSubgoalPredictor(base, RouteCache(config.route_cache).get(episode).rgb)
    if config.goal_head is not None:
        from wavego.predictor.cued import GoalCuedPredictor
        from wavego.predictor.goal_head import GoalRecognizer

        gpath = config.goal_head
        base = GoalCuedPredictor(base, cached(("goal", gpath), lambda: GoalRecognizer(gpath)))
    if get_baseline(name).measured_latency:
        floor = config.runtime.timing.predictor_latency
        charge = load_charge(path)
        if charge is not None:  # the benchmarked compute time: the same in every run
            return ChargedPredictor(base, charge, floor)
        warnings.warn(f"{path} has no {LATENCY_FILE} (python benchmarks/bench_baselines.py "
                      f"--methods {name} --write): {name} is charged its wall time per call, "
                      "which depends on the machine's load", stacklevel=2)
        return MeasuredPredictor(base, floor)
    return base
