"""ONNX export of the inference graph and an onnxruntime inference path.

    path = export_onnx(model, "checkpoints/predictor/model.onnx")
    sess = OnnxSession(path)
    raw = sess.run(context_arrays(ctx, cfg))  # the same dict as `inference.run_torch`

The graph is the model's batch-1 forward (inputs named after `ModelInputs` fields, outputs
`inference.OUTPUT_NAMES`); post-processing into a `Prediction` is shared numpy code, so the
two backends differ only by the graph's numerics. `max_abs_diff` measures that agreement
(the tests require it below `ATOL`).
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from wavego.predictor.batch import NODE_DIM, TASK_DIM
from wavego.predictor.inference import context_arrays, run_torch
from wavego.predictor.model import ModelInputs, WorldActionModel
from wavego.predictor.synthetic import synthetic_context

INPUT_NAMES: tuple[str, ...] = ModelInputs._fields
OUTPUT_NAMES: tuple[str, ...] = ("latent", "act_mean", "act_log_std", "mode_logits", "cues",
                                 "act_logits")
ATOL = 1e-4  # max |onnxruntime - torch| over all raw outputs (float32)
OPSET = 20


class _Graph(nn.Module):
    """Positional tensors in, the raw output tuple out (what the exporter traces)."""

    def __init__(self, model: WorldActionModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, *xs: Tensor) -> tuple[Tensor, ...]:
        out = self.model(ModelInputs(*xs))
        return tuple(getattr(out, name) for name in OUTPUT_NAMES)


def example_inputs(model: WorldActionModel) -> tuple[Tensor, ...]:
    """Batch-1 example tensors of the right dtypes and shapes."""
    c = model.cfg
    t, s, n = c.steps, c.image_size, c.lidar_beams
    g = torch.Generator().manual_seed(0)
    return ModelInputs(
        rgb=torch.randint(0, 256, (1, t, s, s, 3), generator=g).to(torch.uint8),
        depth=torch.rand(1, t, s, s, generator=g) * 5.0,
        lidar=torch.rand(1, t, n, generator=g) * c.lidar_max_range,
        proprio=torch.randn(1, t, 6, generator=g) * 0.1,
        mode_hist=torch.zeros(1, t, dtype=torch.int64),
        past_actions=torch.randn(1, t - 1, 4, generator=g) * 0.1,
        goal_rgb=torch.randint(0, 256, (1, s, s, 3), generator=g).to(torch.uint8),
        language=torch.zeros(1, c.lang_len, dtype=torch.int64),
        has_language=torch.zeros(1, dtype=torch.bool),
        task_state=torch.rand(1, TASK_DIM, generator=g),
        node=torch.rand(1, NODE_DIM, generator=g),
    )


def export_onnx(model: WorldActionModel, path: str | Path) -> Path:
    """Export the batch-1 inference graph (static shapes) to ``path``."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(_Graph(model), example_inputs(model), str(out),
                          input_names=list(INPUT_NAMES), output_names=list(OUTPUT_NAMES),
                          opset_version=OPSET, dynamo=True, external_data=False)
    return out


class OnnxSession:
    """onnxruntime on CPU with a fixed thread count."""

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.path = Path(path)
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        self.inputs = [i.name for i in self.session.get_inputs()]

    @classmethod
    def from_model(cls, model: WorldActionModel, path: str | Path | None = None,
                   threads: int = 1) -> OnnxSession:
        if path is None:
            path = Path(tempfile.mkdtemp(prefix="wavego-onnx-")) / "model.onnx"
        return cls(export_onnx(model, path), threads)

    def run(self, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        feed = {k: np.ascontiguousarray(arrays[k]) for k in self.inputs}
        outs: list[Any] = self.session.run(list(OUTPUT_NAMES), feed)
        return {name: np.asarray(v) for name, v in zip(OUTPUT_NAMES, outs, strict=True)}


def max_abs_diff(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> float:
    return max(float(np.abs(a[k].astype(np.float64) - b[k]).max()) for k in OUTPUT_NAMES)


def agreement(model: WorldActionModel, session: OnnxSession, rng: np.random.Generator,
              n: int = 4) -> float:
    """max |onnxruntime - torch| over the raw outputs of ``n`` synthetic contexts drawn from
    ``rng`` (history and past-action lengths 1…n, with and without language)."""
    worst = 0.0
    for k in range(n):
        ctx = synthetic_context(rng, n_hist=k + 1, n_past=k,
                                language="go to the red panel" if k % 2 else None)
        arrays = context_arrays(ctx, model.cfg)
        worst = max(worst, max_abs_diff(run_torch(model, arrays), session.run(arrays)))
    return worst
