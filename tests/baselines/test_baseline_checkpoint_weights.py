"""A baseline checkpoint with NaN/inf weights (hash updated) or a config its weights do not
fit is refused at load with `CheckpointError` naming the tensor."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from baseline_helpers import tiny
from safetensors.torch import load_file, save_file

from wavego.baselines.checkpoint import CONFIG, MANIFEST, WEIGHTS, load_baseline, save_baseline
from wavego.baselines.registry import baseline_model
from wavego.predictor.checkpoint import CheckpointError


def _rehash(folder: Path, name: str) -> None:
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["files"][name] = hashlib.sha256((folder / name).read_bytes()).hexdigest()
    (folder / MANIFEST).write_text(json.dumps(manifest))


@pytest.fixture()
def ckpt(tmp_path: Path) -> Path:
    config = tiny("action_only")
    return save_baseline(tmp_path / "b", baseline_model("action_only").build(config, 0), config)


def test_nan_baseline_weights_are_refused_naming_the_tensor(ckpt: Path) -> None:
    state = load_file(str(ckpt / WEIGHTS))
    name = next(k for k, v in state.items() if v.is_floating_point())
    state[name] = state[name].clone()
    state[name].view(-1)[0] = float("nan")
    save_file(state, str(ckpt / WEIGHTS))
    _rehash(ckpt, WEIGHTS)
    with pytest.raises(CheckpointError, match=rf"tensor '{name}' holds 1 non-finite"):
        load_baseline(ckpt, "action_only")


def test_a_baseline_config_that_does_not_fit_is_a_checkpoint_error(ckpt: Path) -> None:
    raw = json.loads((ckpt / CONFIG).read_text())
    raw["model"]["head_hidden"] = 48  # the weights were made with 64
    (ckpt / CONFIG).write_text(json.dumps(raw))
    _rehash(ckpt, CONFIG)
    with pytest.raises(CheckpointError, match=r"tensor '[\w.]+' has shape .* wants "):
        load_baseline(ckpt, "action_only")
