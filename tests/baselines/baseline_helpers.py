"""Shared pieces of the baseline tests: tiny configs per method and tiny trained checkpoints."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from wavego.baselines import BaselineConfig
from wavego.predictor.synthetic import SyntheticDataset

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "configs" / "predictor_tiny.json"
ZERO = {k: 0.0 for k in ("future", "inverse", "action", "mode", "consistency", "aux",
                         "variance")}
LOSSES: dict[str, dict[str, float]] = {
    "action_only": {**ZERO, "action": 1.0, "mode": 1.0},
    "futurenav": {**ZERO, "action": 1.0, "mode": 1.0, "future": 1.0, "variance": 1.0},
    "nwm_cem": {**ZERO, "future": 1.0, "variance": 1.0},
}
CEM_TINY = {"population": 16, "iterations": 4, "elites": 4, "knots": 3}
DATA = SyntheticDataset(24, seed=0)
VAL = SyntheticDataset(8, seed=1, episode_offset=100)


def tiny(method: str, **train: Any) -> BaselineConfig:
    """The predictor's tiny config as a ``method`` baseline (4 steps unless overridden)."""
    raw = json.loads(TINY.read_text())
    raw.update({"steps": 4, "val_every": 2, "log_every": 2, "ckpt_every": 2, **train})
    return BaselineConfig.from_dict({**raw, "method": method, "loss": LOSSES[method],
                                     "cem": CEM_TINY})
