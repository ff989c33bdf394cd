"""Closed-loop evaluation: run an executor configuration on simulator episodes and score it
from ground truth (paper §Evaluation)."""

from wavego.eval.closed_loop import (
    PREDICTORS,
    SELECTORS,
    EpisodeResult,
    RunConfig,
    make_predictor,
    make_selector,
    run_episode,
    write_json_atomic,
)
from wavego.eval.harness import evaluate
from wavego.eval.methods import METHODS, Method, method_config
from wavego.eval.metrics import aggregate, command_variation, episode_row
from wavego.eval.reaction import Invalidation, ReactionEvent, ReactionMonitor
from wavego.eval.runs import RunFolder
from wavego.eval.stats import bootstrap_ci, mcnemar_exact, paired_bootstrap

__all__ = [
    "METHODS",
    "PREDICTORS",
    "SELECTORS",
    "EpisodeResult",
    "Invalidation",
    "Method",
    "ReactionEvent",
    "ReactionMonitor",
    "RunConfig",
    "RunFolder",
    "aggregate",
    "bootstrap_ci",
    "command_variation",
    "episode_row",
    "evaluate",
    "make_predictor",
    "make_selector",
    "mcnemar_exact",
    "method_config",
    "paired_bootstrap",
    "run_episode",
    "write_json_atomic",
]
