"""Weights that load but cannot be right are refused at load, naming the tensor: NaN/inf
values (the hash updated, so only the values betray it) and a config whose shapes differ from
the weights' (torch's raw ``RuntimeError: size mismatch`` before)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from predictor_helpers import tiny_config
from safetensors.torch import load_file, save_file

from wavego.predictor.checkpoint import (
    CONFIG,
    MANIFEST,
    WEIGHTS,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)
from wavego.predictor.goal_head import WEIGHTS as GH_WEIGHTS
from wavego.predictor.goal_head import GoalHead, GoalHeadConfig, GoalHeadError, save
from wavego.predictor.goal_head import load as load_goal_head
from wavego.predictor.model import build_model

GH_TINY = GoalHeadConfig(side=16, width=8, fuse_width=16)


def rehash(folder: Path, name: str) -> None:
    """Make the manifest vouch for the edited ``name`` (an edit a hash check cannot see)."""
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["files"][name] = hashlib.sha256((folder / name).read_bytes()).hexdigest()
    (folder / MANIFEST).write_text(json.dumps(manifest))


def poison(folder: Path, weights: str, value: float) -> str:
    """Set one value of the first float tensor to ``value``; returns the tensor's name."""
    state = load_file(str(folder / weights))
    name = next(k for k, v in state.items() if v.is_floating_point() and v.numel() > 1)
    state[name] = state[name].clone()
    state[name].view(-1)[1] = value
    save_file(state, str(folder / weights))
    rehash(folder, weights)
    return name


def edit_config(folder: Path, change: Callable[[dict[str, object]], None]) -> None:
    raw = json.loads((folder / CONFIG).read_text())
    change(raw)
    (folder / CONFIG).write_text(json.dumps(raw))
    rehash(folder, CONFIG)


@pytest.fixture()
def ckpt(tmp_path: Path) -> Path:
    cfg = tiny_config()
    return save_checkpoint(tmp_path / "ck", build_model(cfg.model, 3), cfg, {"seed": 3})


@pytest.fixture()
def head(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    return save(GoalHead(GH_TINY), tmp_path / "gh")


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_predictor_weights_are_refused_naming_the_tensor(ckpt: Path,
                                                                     value: float) -> None:
    name = poison(ckpt, WEIGHTS, value)
    with pytest.raises(CheckpointError, match=rf"tensor '{name}' holds 1 non-finite") as info:
        load_checkpoint(ckpt)
    assert info.value.path == str(ckpt / WEIGHTS)


def test_a_config_that_does_not_fit_the_weights_is_a_checkpoint_error(ckpt: Path) -> None:
    def wider(raw: dict[str, object]) -> None:
        model = raw["model"]
        assert isinstance(model, dict)
        model["head_hidden"] = 48  # the weights were made with 64

    edit_config(ckpt, wider)
    with pytest.raises(CheckpointError, match=r"tensor '[\w.]+' has shape .* wants "):
        load_checkpoint(ckpt)


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_goal_head_weights_are_refused_naming_the_tensor(head: Path,
                                                                     value: float) -> None:
    name = poison(head, GH_WEIGHTS, value)
    with pytest.raises(GoalHeadError, match=rf"tensor '{name}' holds 1 non-finite"):
        load_goal_head(head)


def test_a_goal_head_config_that_does_not_fit_names_the_tensor(head: Path) -> None:
    edit_config(head, lambda raw: raw.update(fuse_width=24))
    with pytest.raises(GoalHeadError, match=r"tensor '[\w.]+' has shape .* wants "):
        load_goal_head(head)


def test_the_shipped_checkpoints_still_load() -> None:
    root = Path(__file__).resolve().parents[2] / "checkpoints"
    load_checkpoint(root / "predictor")
    load_goal_head(root / "goal_head")
