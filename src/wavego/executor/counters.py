"""Runtime counters: every predictor call (discarded ones too), dispatch, refusal, cancel."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from wavego.types import VetoCode


@dataclass
class Counters:
    """Mutable tallies kept by the runtime; `to_dict` gives a JSON-ready copy."""

    ticks: int = 0
    predictor_calls: int = 0  # every call, including ones later discarded or failed
    predictions_used: int = 0  # rollouts that started a prefix
    predictions_discarded: Counter[VetoCode] = field(default_factory=Counter)
    predictor_failures: Counter[VetoCode] = field(default_factory=Counter)
    reasoner_calls: int = 0
    taskstate_malformed: int = 0
    dispatches: int = 0  # records with rejected=False
    rejections: int = 0  # records with rejected=True
    cancels: Counter[VetoCode] = field(default_factory=Counter)
    k_selected: Counter[int] = field(default_factory=Counter)
    transitions_dispatched: int = 0
    transitions_rejected: int = 0  # refused by the gate before dispatch
    transitions_failed: int = 0  # dispatched, then not confirmed
    postures_dispatched: int = 0
    postures_rejected: int = 0
    clearing_moves: int = 0  # executor-made moves away from the nearest returns (backoff.py)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name, value in vars(self).items():
            is_counter = isinstance(value, Counter)
            out[name] = {str(k): v for k, v in value.items()} if is_counter else value
        return out
