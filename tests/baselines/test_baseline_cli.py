"""`wavego train --method`: a config of another method, or fine-tuning a baseline, is refused
before any data is read."""

from __future__ import annotations

from pathlib import Path

import pytest
from baseline_helpers import ROOT

from wavego.cli.train import main
from wavego.errors import ConfigError


def test_config_of_another_method_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="action_only"):
        main(["--method", "nwm_cem", "--config", str(ROOT / "configs" / "action_only.json"),
              "--data", str(tmp_path / "none"), "--out", str(tmp_path / "o")])


def test_init_is_for_the_joint_predictor_only(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="init"):
        main(["--method", "futurenav", "--config", str(ROOT / "configs" / "futurenav.json"),
              "--data", str(tmp_path / "none"), "--out", str(tmp_path / "o"),
              "--init", str(tmp_path)])


def test_unknown_method_is_a_usage_error(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        main(["--method", "dreamer", "--config", "x", "--data", "y", "--out", "z"])
