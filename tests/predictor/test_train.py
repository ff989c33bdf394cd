"""The trainer: an interrupted and resumed run equals an uninterrupted one, bit for bit;
validation, curves and the manifest's training record."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from predictor_helpers import tiny_config

from wavego.errors import ConfigError
from wavego.predictor.checkpoint import MANIFEST, load_checkpoint
from wavego.predictor.synthetic import SyntheticDataset
from wavego.predictor.train import CURVES, STATE_DIR, train
from wavego.predictor.train_state import BestWeights, Selected

DATA = SyntheticDataset(24, seed=0)
VAL = SyntheticDataset(8, seed=1, episode_offset=100)


def test_resume_matches_uninterrupted_run(tmp_path: Path) -> None:
    cfg = tiny_config()
    full = train(cfg, DATA, VAL, tmp_path / "full", progress=False)
    assert full.completed and full.step == cfg.steps
    cut = train(cfg, DATA, VAL, tmp_path / "cut", progress=False, stop_after=10)
    assert not cut.completed and (tmp_path / "cut" / STATE_DIR / "state.json").is_file()
    assert not (tmp_path / "cut" / MANIFEST).exists()
    resumed = train(cfg, DATA, VAL, tmp_path / "cut", progress=False, resume=True)
    assert resumed.completed and resumed.step == cfg.steps
    a = load_checkpoint(tmp_path / "full").model.state_dict()
    b = load_checkpoint(tmp_path / "cut").model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert resumed.final == full.final and resumed.val == full.val
    assert not (tmp_path / "full" / STATE_DIR).exists()  # removed on completion


def test_outputs_and_record(tmp_path: Path) -> None:
    cfg = tiny_config()
    res = train(cfg, DATA, VAL, tmp_path / "ck", progress=False, record={"command": "x"},
                keep_state=True)
    assert (tmp_path / "ck" / CURVES).stat().st_size > 0
    assert (tmp_path / "ck" / STATE_DIR / "state.json").is_file()
    rec = json.loads((tmp_path / "ck" / MANIFEST).read_text())["training"]
    assert rec["command"] == "x" and rec["seed"] == cfg.seed and rec["steps"] == cfg.steps
    assert set(rec["final_train"]) >= {"future", "inverse", "action", "mode", "consistency"}
    assert rec["final_val"]["loss"] == res.val["loss"]
    assert rec["samples_per_s"] > 0


def test_resume_with_another_config_is_refused(tmp_path: Path) -> None:
    cfg = tiny_config()
    train(cfg, DATA, VAL, tmp_path / "ck", progress=False, stop_after=5)
    other = type(cfg).from_dict({**cfg.to_dict(), "lr": 0.001})
    with pytest.raises(ConfigError, match="config"):
        train(other, DATA, VAL, tmp_path / "ck", progress=False, resume=True)


def test_the_shipped_weights_are_those_of_the_best_validation(tmp_path: Path) -> None:
    cfg = tiny_config()
    cfg = type(cfg).from_dict({**cfg.to_dict(), "val_every": 4})
    train(cfg, DATA, VAL, tmp_path / "ck", progress=False, keep_state=True)
    state = json.loads((tmp_path / "ck" / STATE_DIR / "state.json").read_text())
    rows = state["val_history"]
    assert len(rows) >= 3
    best = min(rows, key=lambda r: r["action"])
    sel = json.loads((tmp_path / "ck" / MANIFEST).read_text())["training"]["selected"]
    assert sel["key"] == "action" and sel["step"] == int(best["step"])
    assert sel["value"] == pytest.approx(best["action"])
    shipped = load_checkpoint(tmp_path / "ck").model.state_dict()
    kept = BestWeights(tmp_path / "ck")
    model = load_checkpoint(tmp_path / "ck").model
    kept.restore(model, cfg.steps)
    assert all(torch.equal(shipped[k], v) for k, v in model.state_dict().items())


def test_best_weights_keep_the_lowest_figure_and_its_step(tmp_path: Path) -> None:
    net = torch.nn.Linear(2, 1)
    keep = BestWeights(tmp_path)
    assert keep.current() is None and keep.restore(net, 9) == Selected(9, None, None)
    for step, value in ((1, 3.0), (2, 1.0), (3, 2.0), (4, float("nan"))):
        with torch.no_grad():
            net.weight.fill_(float(step))
        keep.offer(net, {"step": float(step), "action": value, "loss": 0.0})
    assert keep.current() == Selected(2, "action", 1.0)
    sel = keep.restore(net, 4)
    assert sel.step == 2 and bool((net.weight == 2.0).all())
    assert sel.record()["rule"] == "lowest held-out action NLL"
    other = BestWeights(tmp_path / "nwm")  # no action head: the total held-out loss
    other.offer(net, {"step": 5.0, "loss": 0.5, "future": 0.4})
    assert other.current() == Selected(5, "loss", 0.5)
