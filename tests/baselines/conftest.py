"""Tiny trained checkpoints of every baseline, made once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest
from baseline_helpers import DATA, VAL, tiny

from wavego.baselines import baseline_names
from wavego.baselines.trainer import train_baseline


@pytest.fixture(scope="session")
def tiny_ckpts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("baselines")
    out = {}
    for m in baseline_names():
        res = train_baseline(tiny(m), DATA, VAL, root / m, progress=False,
                             record={"command": f"test {m}"})
        assert res.completed
        out[m] = res.out
    return out
