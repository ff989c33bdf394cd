"""Default checkpoint names open under the project home wherever the command runs
(`wavego.paths.locate`); explicit paths stay as given; recorded names stay the default strings."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from wavego import paths
from wavego.assembly import method_config
from wavego.baselines.registry import baseline_names
from wavego.eval.runs import checkpoint_hashes
from wavego.predictor.checkpoint import CheckpointError, load_checkpoint
from wavego.predictor.goal_head import load as load_goal_head

ROOT = Path(__file__).resolve().parents[1]  # the folder holding pyproject.toml


@pytest.fixture
def elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.delenv(paths.HOME_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_default_checkpoints_load_from_another_directory(elsewhere: Path) -> None:
    assert not (elsewhere / paths.PREDICTOR).exists()
    ckpt = load_checkpoint(paths.PREDICTOR)
    assert ckpt.manifest["format"] == "wavego-predictor"
    model, manifest = load_goal_head(paths.GOAL_HEAD)
    assert manifest["format"] == "wavego-goal-head" and not model.training


def test_home_is_the_project_root_and_the_env_var_overrides(
        elsewhere: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert paths.project_home() == ROOT
    assert paths.locate(paths.PREDICTOR) == ROOT / paths.PREDICTOR
    monkeypatch.setenv(paths.HOME_ENV, str(elsewhere / "home"))
    assert paths.locate(paths.GOAL_HEAD) == elsewhere / "home" / paths.GOAL_HEAD
    with pytest.raises(CheckpointError, match=re.escape(str(elsewhere / "home"))):
        load_checkpoint(paths.PREDICTOR)


def test_explicit_paths_stay_as_given(elsewhere: Path) -> None:
    for given in ("./checkpoints/predictor", "checkpoints/predictor/", "mine/predictor",
                  "checkpoints/mine"):
        assert paths.locate(given) == Path(given)
        assert not paths.locate(given).is_absolute()
    absolute = elsewhere / "x"
    assert paths.locate(absolute) == absolute
    with pytest.raises(CheckpointError, match=r"^checkpoints/predictor: no manifest"):
        load_checkpoint("./checkpoints/predictor")  # relative to this (empty) directory


def test_every_baseline_checkpoint_is_a_default() -> None:
    assert set(paths.BASELINES) == set(baseline_names())
    assert {paths.method_checkpoint(n) for n in baseline_names()} <= paths.DEFAULTS


def test_recorded_names_stay_the_default_strings(elsewhere: Path) -> None:
    config = method_config("wavego")  # found although the cwd has no checkpoints/
    assert (config.checkpoint, config.goal_head, config.risk_artifact) == (
        paths.PREDICTOR, paths.GOAL_HEAD, paths.RISK)
    hashes = checkpoint_hashes(config.checkpoint, config.goal_head)
    assert set(hashes) == {paths.PREDICTOR, paths.GOAL_HEAD}
    assert "manifest.json" in hashes[paths.PREDICTOR]
