"""Each baseline trains on tiny data into a hash-checked checkpoint; resume is bit-identical."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from baseline_helpers import DATA, VAL, tiny

from wavego.baselines import baseline_names
from wavego.baselines.checkpoint import load_baseline
from wavego.baselines.policy import PolicyModel
from wavego.baselines.trainer import CURVES, STATE_DIR, train_baseline
from wavego.predictor.checkpoint import CheckpointError


@pytest.mark.parametrize("method", baseline_names())
def test_trains_and_records(method: str, tiny_ckpts: dict[str, Path]) -> None:
    folder = tiny_ckpts[method]
    man = json.loads((folder / "manifest.json").read_text())
    rec = man["training"]
    assert man["method"] == method and rec["command"] == f"test {method}"
    assert rec["steps"] == 4 and rec["seed"] == 0 and rec["wall_s"] > 0
    assert (folder / CURVES).stat().st_size > 0 and not (folder / STATE_DIR).exists()
    assert load_baseline(folder, method).method == method
    # which terms were trained
    terms = set(rec["final_train"])
    assert ("future" in terms) == (method != "action_only")
    assert ("action" in terms) == (method != "nwm_cem")
    # the shipped weights: the best held-out validation, by action NLL where there is one
    sel = rec["selected"]
    assert sel["key"] == ("loss" if method == "nwm_cem" else "action")
    assert 1 <= sel["step"] <= rec["steps"] and sel["value"] is not None


@pytest.mark.parametrize("method", baseline_names())
def test_loss_falls_on_a_small_pool(method: str, tmp_path: Path) -> None:
    from wavego.predictor.synthetic import SyntheticDataset

    cfg = tiny(method, steps=12, lr=0.003, val_every=12, log_every=3, ckpt_every=12)
    train_baseline(cfg, SyntheticDataset(8, seed=3), None, tmp_path, progress=False,
                   keep_state=True)
    rows = json.loads((tmp_path / STATE_DIR / "state.json").read_text())["history"]
    assert len(rows) == 4 and rows[-1]["loss"] < rows[0]["loss"]


def test_action_only_has_no_world_model_parts(tiny_ckpts: dict[str, Path]) -> None:
    model = load_baseline(tiny_ckpts["action_only"]).model
    assert isinstance(model, PolicyModel) and not model.aux_future
    names = [n for n, _ in model.named_parameters()]
    assert not any(n.startswith(("inverse.", "head.ens", "head.w2", "head.cues", "head.future"))
                   for n in names)


def test_resume_matches_uninterrupted_run(tmp_path: Path) -> None:
    cfg = tiny("nwm_cem", steps=6, ckpt_every=3, log_every=3, val_every=3)
    full = train_baseline(cfg, DATA, VAL, tmp_path / "full", progress=False)
    cut = train_baseline(cfg, DATA, VAL, tmp_path / "cut", progress=False, stop_after=3)
    assert not cut.completed
    resumed = train_baseline(cfg, DATA, VAL, tmp_path / "cut", progress=False, resume=True)
    assert resumed.completed
    a = load_baseline(tmp_path / "full").model.state_dict()
    b = load_baseline(tmp_path / "cut").model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert resumed.final == full.final


def test_tampered_or_foreign_checkpoint_is_refused(tiny_ckpts: dict[str, Path],
                                                   tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="expected 'nwm_cem'"):
        load_baseline(tiny_ckpts["futurenav"], "nwm_cem")
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(tiny_ckpts["action_only"], bad)
    w = bad / "model.safetensors"
    data = bytearray(w.read_bytes())
    data[-1] ^= 1
    w.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="sha256"):
        load_baseline(bad)
