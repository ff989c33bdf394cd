"""NWM's rollout is the recursion its docstring states, ẑ_{k+1} = LN(ẑ_k + f(ẑ_k, a_k, c + e_k)),
bit for bit, with f the dynamics MLP as a module (the rollout calls its ops directly)."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from baseline_helpers import ROOT

from wavego.baselines.config import BaselineConfig
from wavego.baselines.nwm_cem.nwm import build_nwm
from wavego.predictor.batch import ACTION_DIM


@pytest.mark.parametrize("population", [1, 8, 64])
def test_rollout_is_the_residual_recursion_bit_for_bit(population: int) -> None:
    cfg = BaselineConfig.load(ROOT / "configs" / "nwm_cem.json")
    model = build_nwm(cfg.train.model, cfg.nwm, seed=3).eval()
    g = torch.Generator().manual_seed(population)
    with torch.no_grad():
        model.step.copy_(torch.randn(model.step.shape, generator=g))  # e_k ≠ 0
        d, h = cfg.train.model.latent_dim, cfg.train.model.horizon
        z0 = torch.randn(population, d, generator=g)
        c = torch.randn(1, cfg.nwm.context_dim, generator=g).expand(population, -1)
        actions = torch.randn(population, h, ACTION_DIM, generator=g)
        got = model.rollout(z0, c, actions)
        z, want = z0, []
        for k in range(h):
            u = torch.cat([z, actions[:, k], c + model.step[k]], dim=-1)
            z = F.layer_norm(z + model.dynamics(u), (d,))
            want.append(z)
    assert got.shape == (population, h, d)
    assert torch.equal(got, torch.stack(want, dim=1))


def test_rollout_still_trains() -> None:
    """The direct calls keep the graph: every dynamics weight gets a gradient."""
    cfg = BaselineConfig.load(ROOT / "configs" / "nwm_cem.json")
    model = build_nwm(cfg.train.model, cfg.nwm, seed=0)
    g = torch.Generator().manual_seed(0)
    z0 = torch.randn(4, cfg.train.model.latent_dim, generator=g)
    c = torch.randn(4, cfg.nwm.context_dim, generator=g)
    actions = torch.randn(4, cfg.train.model.horizon, ACTION_DIM, generator=g)
    model.rollout(z0, c, actions).pow(2).sum().backward()
    for p in (model.dynamics.fc1.weight, model.dynamics.fc2.bias, model.step):
        assert p.grad is not None and bool(p.grad.abs().sum() > 0)
