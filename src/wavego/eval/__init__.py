"""Closed-loop evaluation: run an executor configuration on simulator episodes and score it
from ground truth (paper §Evaluation). The configs it runs — `RunConfig`, the methods by
name, the factories — come from `wavego.assembly`, the package below it."""

from wavego.eval.closed_loop import EpisodeResult, run_episode, write_json_atomic
from wavego.eval.harness import evaluate
from wavego.eval.metrics import aggregate, command_variation, episode_row
from wavego.eval.reaction import ReactionEvent, ReactionMonitor
from wavego.eval.runs import RunFolder
from wavego.eval.stats import bootstrap_ci, mcnemar_exact, paired_bootstrap

__all__ = [
    "EpisodeResult",
    "ReactionEvent",
    "ReactionMonitor",
    "RunFolder",
    "aggregate",
    "bootstrap_ci",
    "command_variation",
    "episode_row",
    "evaluate",
    "mcnemar_exact",
    "paired_bootstrap",
    "run_episode",
    "write_json_atomic",
]
