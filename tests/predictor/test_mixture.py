"""The chunk-level action mixture (`ModelConfig.action_modes`): the executed chunk is the most
probable component, the loss is the mixture likelihood (the Gaussian NLL for one component),
a two-way choice is explained by committed components, and the ONNX path agrees."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from predictor_helpers import context, tiny_config

from wavego.predictor.checkpoint import save_checkpoint
from wavego.predictor.config import TrainConfig
from wavego.predictor.inference import LearnedPredictor
from wavego.predictor.losses import mixture_nll
from wavego.predictor.model import build_model
from wavego.predictor.onnx_export import ATOL, max_abs_diff
from wavego.predictor.synthetic import synthetic_batch
from wavego.predictor.tensors import batch_inputs


def _cfg(modes: int) -> TrainConfig:
    cfg = tiny_config()
    return replace(cfg, model=replace(cfg.model, action_modes=modes))


def test_the_chunk_of_largest_weight_is_the_output() -> None:
    cfg = _cfg(3)
    model = build_model(cfg.model, 0).eval()
    batch = synthetic_batch(np.random.default_rng(0), 5)
    out = model(batch_inputs(batch))
    assert out.act_means is not None and out.act_log_stds is not None
    assert out.act_logits is not None and out.act_logits.shape == (5, 3)
    assert out.act_means.shape == (5, 3, cfg.model.horizon, 4)
    pick = out.act_logits.argmax(-1)
    torch.testing.assert_close(out.act_mean, out.act_means[torch.arange(5), pick])
    torch.testing.assert_close(out.act_log_std, out.act_log_stds[torch.arange(5), pick])
    single = build_model(tiny_config().model, 0)(batch_inputs(batch))
    assert single.act_means is None and single.act_logits is not None
    assert single.act_logits.shape == (5, 1)


LOG_STD_MIN = math.log(0.02)


def test_mixture_nll_is_the_gaussian_nll_for_one_component() -> None:
    g = torch.Generator().manual_seed(0)
    a, mu = torch.randn(6, 16, 4, generator=g), torch.randn(6, 16, 4, generator=g)
    log_std = torch.rand(6, 16, 4, generator=g) - 1.0
    valid = (torch.rand(6, 16, generator=g) > 0.2).float()
    weight = torch.rand(6, generator=g) + 0.5
    z = (a - mu) * torch.exp(-log_std)
    per_step = (0.5 * z.pow(2) + (log_std - LOG_STD_MIN)).sum(-1)
    m = valid * weight[:, None]
    expect = (per_step * m).sum() / m.sum()
    got = mixture_nll(a, mu[:, None], log_std[:, None], torch.zeros(6, 1), valid, weight,
                      LOG_STD_MIN)
    torch.testing.assert_close(got, expect)


def test_a_two_way_choice_is_likelier_under_two_committed_components() -> None:
    """The expert turns left (+1.2) in half the samples and right in the other half: two
    components at ±1.2 explain that better than any single Gaussian, and the weight
    gradient moves towards the component that fits a sample."""
    a = torch.zeros(2, 16, 4)
    a[0, :, 2], a[1, :, 2] = 1.2, -1.2
    valid, weight = torch.ones(2, 16), torch.ones(2)
    std = torch.full((2, 1, 16, 4), math.log(0.1))
    wide = std.clone()
    wide[..., 2] = math.log(1.2)  # the single Gaussian's best σ for ±1.2 around 0
    averaged = mixture_nll(a, torch.zeros(2, 1, 16, 4), wide, torch.zeros(2, 1), valid,
                           weight, LOG_STD_MIN)
    both = torch.zeros(2, 2, 16, 4)
    both[:, 0, :, 2], both[:, 1, :, 2] = 1.2, -1.2
    logits = torch.zeros(2, 2, requires_grad=True)
    mixed = mixture_nll(a, both, std.expand(2, 2, 16, 4), logits, valid, weight, LOG_STD_MIN)
    assert float(mixed.detach()) < float(averaged) - 1.0
    mixed.backward()  # type: ignore[no-untyped-call]
    assert logits.grad is not None
    assert logits.grad[0, 0] < 0 < logits.grad[0, 1]  # sample 0 (left) raises component 0
    assert logits.grad[1, 1] < 0 < logits.grad[1, 0]


def test_onnx_agrees_with_torch_with_a_mixture(tmp_path: Path) -> None:
    cfg = _cfg(3)
    folder = save_checkpoint(tmp_path / "p", build_model(cfg.model, 1), cfg)
    a = LearnedPredictor(folder)
    b = LearnedPredictor(folder, backend="onnx", onnx_path=tmp_path / "m.onnx")
    ctx = context(np.random.default_rng(0), n_hist=3, n_past=2)
    assert max_abs_diff(a.raw(ctx), b.raw(ctx)) < ATOL
    pa, pb = a.predict(ctx), b.predict(ctx)
    np.testing.assert_allclose(pa.action, pb.action, atol=1e-4)
    np.testing.assert_allclose(pa.action_entropy, pb.action_entropy, atol=1e-3)
