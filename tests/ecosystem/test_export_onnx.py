"""`wavego export onnx`: the exported file runs in onnxruntime and agrees with torch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wavego.cli.main import main
from wavego.predictor.checkpoint import load_checkpoint, save_checkpoint
from wavego.predictor.config import TrainConfig
from wavego.predictor.inference import context_arrays, run_torch
from wavego.predictor.model import build_model
from wavego.predictor.onnx_export import ATOL, OnnxSession, max_abs_diff
from wavego.predictor.synthetic import synthetic_context

TINY = Path(__file__).resolve().parents[2] / "configs" / "predictor_tiny.json"


def test_export_onnx_writes_a_graph_that_agrees_with_torch(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = TrainConfig.load(TINY)
    ckpt = save_checkpoint(tmp_path / "ck", build_model(cfg.model, 3), cfg)
    out = tmp_path / "deep" / "model.onnx"
    assert main(["export", "onnx", "--ckpt", str(ckpt), "--out", str(out), "--checks", "2"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed
    assert "max |onnxruntime - torch| = " in printed and "within ATOL" in printed
    # the file stands alone: a fresh session on it matches torch on a context not in the check
    model = load_checkpoint(ckpt).model
    arrays = context_arrays(synthetic_context(np.random.default_rng(11), n_hist=3, n_past=2),
                            model.cfg)
    assert max_abs_diff(run_torch(model, arrays), OnnxSession(out).run(arrays)) < ATOL


def test_export_onnx_refuses_a_folder_that_is_not_a_checkpoint(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "onnx", "--ckpt", str(tmp_path), "--out",
                 str(tmp_path / "m.onnx")]) == 2
    err = capsys.readouterr().err
    assert "CheckpointError" in err and "manifest.json" in err
    assert not (tmp_path / "m.onnx").exists()
