"""A valid results-ledger row for the run-folder tests (no episode run)."""

from __future__ import annotations

from typing import Any


def row(i: int = 0, **change: Any) -> dict[str, Any]:
    """A valid row, in the field order of `episode_row`."""
    base: dict[str, Any] = {
        "version": 2, "episode_id": f"id-{i:04d}", "suite": "id", "method": "oracle",
        "predictor": "reference", "selector": "risk", "interruption": True, "success": True,
        "spl": 0.8, "path_length": 6.25, "l_star": 5.0, "collisions": 0,
        "completion_time": 14.2, "timed_out": False, "deadlock": False, "head_strikes": 0,
        "final_goal_distance": 0.3, "transitions_dispatched": 2, "transitions_failed": 0,
        "transitions_rejected": 1, "replans": 12, "selection_rounds": 11,
        "k_selected": {"16": 9, "8": 2}, "cmd_variation": 0.04, "cmd_samples": 140,
        "latencies": [0.12, 0.3], "reaction_events": 3, "reaction_unanswered": 1,
        "reaction_preempted": 1, "reaction_contact": 0, "sim_s": 14.2, "wall_s": 3.5}
    return {**base, **change}
