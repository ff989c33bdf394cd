"""Checkpoints: bit-exact round trip; tampered, pickled and foreign files are refused."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from predictor_helpers import tiny_config

from wavego.predictor.checkpoint import (
    CONFIG,
    MANIFEST,
    WEIGHTS,
    CheckpointError,
    load_checkpoint,
    read_safetensors,
    save_checkpoint,
    write_safetensors,
)
from wavego.predictor.model import build_model
from wavego.predictor.synthetic import synthetic_batch
from wavego.predictor.tensors import batch_inputs


@pytest.fixture()
def ckpt(tmp_path: Path) -> Path:
    cfg = tiny_config()
    return save_checkpoint(tmp_path / "ck", build_model(cfg.model, 3), cfg, {"seed": 3})


def test_round_trip_is_bit_exact(ckpt: Path) -> None:
    cfg = tiny_config()
    model = build_model(cfg.model, 3).eval()
    loaded = load_checkpoint(ckpt)
    assert loaded.config == cfg
    a, b = model.state_dict(), loaded.model.state_dict()
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    x = batch_inputs(synthetic_batch(np.random.default_rng(0), 2))
    with torch.no_grad():
        oa, ob = model(x), loaded.model(x)
    assert all((u is None and v is None) or torch.equal(u, v)
               for u, v in zip(oa, ob, strict=True))
    manifest = json.loads((ckpt / MANIFEST).read_text())
    assert set(manifest["files"]) == {WEIGHTS, CONFIG}
    assert manifest["training"] == {"seed": 3}


def test_tampered_weights_are_refused(ckpt: Path) -> None:
    raw = bytearray((ckpt / WEIGHTS).read_bytes())
    raw[-5] ^= 0x01  # one bit of one weight
    (ckpt / WEIGHTS).write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="sha256 mismatch"):
        load_checkpoint(ckpt)


def test_tampered_config_is_refused(ckpt: Path) -> None:
    cfg = json.loads((ckpt / CONFIG).read_text())
    cfg["seed"] = 4
    (ckpt / CONFIG).write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="sha256 mismatch"):
        load_checkpoint(ckpt)


def test_pickle_in_place_of_weights_is_refused(ckpt: Path) -> None:
    (ckpt / WEIGHTS).write_bytes(pickle.dumps({"w": np.zeros(3)}))
    with pytest.raises(CheckpointError, match="pickle"):
        load_checkpoint(ckpt)


def test_torch_save_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "model.pt"
    torch.save({"w": torch.zeros(3)}, path)
    with pytest.raises(CheckpointError, match="pickled checkpoints are never loaded"):
        load_checkpoint(path)
    disguised = tmp_path / "weights.data"
    disguised.write_bytes(path.read_bytes())
    with pytest.raises(CheckpointError, match="pickle"):
        load_checkpoint(disguised)


def test_missing_manifest_is_refused(ckpt: Path) -> None:
    (ckpt / MANIFEST).unlink()
    with pytest.raises(CheckpointError, match="manifest"):
        load_checkpoint(ckpt)


def test_a_header_length_starting_with_byte_0x80_is_no_pickle(tmp_path: Path) -> None:
    """safetensors begins with its header length (u64 LE); a length of 128 mod 256 starts
    the file with 0x80, the pickle protocol opcode — that file must still load."""
    for pad in range(300):
        path = tmp_path / "w.safetensors"
        write_safetensors(path, {"w": torch.arange(3.0)}, {"pad": "x" * pad})
        if path.read_bytes()[0] == 0x80:
            break
    else:
        raise AssertionError("no padding gave a 0x80 first byte")
    torch.testing.assert_close(read_safetensors(path, None)["w"], torch.arange(3.0))
