"""The method registry: names to RunConfig, and a clear error for a missing checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wavego.assembly import ABLATIONS, MAIN_METHODS, METHODS, availability, method_config
from wavego.baselines import baseline_names
from wavego.errors import ConfigError


def _ckpt(root: Path, name: str) -> None:
    (root / "checkpoints" / name).mkdir(parents=True)
    (root / "checkpoints" / name / "manifest.json").write_text(json.dumps({}))


def test_wavego_navwam_and_the_ablations_map_to_the_paper_rows(tmp_path: Path) -> None:
    _ckpt(tmp_path, "predictor")
    w = method_config("wavego", tmp_path)
    assert (w.predictor, w.selector, w.interruption) == ("learned", "risk", True)
    n = method_config("navwam", tmp_path)
    assert (n.predictor, n.selector, n.interruption) == ("learned", "fixed8", True)
    assert w.goal_head is None  # no goal head in this root: no cue, not a crash
    rules = {label: method_config(m, tmp_path) for label, m in ABLATIONS}
    assert len(rules) == 7 and {c.predictor for c in rules.values()} == {"learned"}
    assert rules["Calibrated risk"].interruption is False
    assert [c.selector for c in rules.values()] == ["fixed4", "fixed8", "fixed16", "entropy",
                                                    "uncertainty", "risk", "risk"]
    assert (*baseline_names(), "navwam", "wavego") == MAIN_METHODS


def test_missing_checkpoint_names_the_training_command(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="checkpoint missing, train it with `wavego train"):
        method_config("wavego", tmp_path)
    why = availability(tmp_path)
    assert why["oracle"] is None and why["wavego"] is not None
    for name in ("action_only", "nwm_cem", "futurenav"):
        assert why[name] is not None  # predictor not built yet, or checkpoint missing
        assert f"--method {name}" in str(why[name])


def test_unknown_method_is_refused() -> None:
    with pytest.raises(ConfigError, match="method"):
        method_config("nope")
    assert set(MAIN_METHODS) <= set(METHODS)
