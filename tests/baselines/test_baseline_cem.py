"""The CEM planner: interpolation, bounds, convergence, and improvement on the world model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from baseline_helpers import CEM_TINY
from hypothesis import given, settings
from hypothesis import strategies as st

from wavego.baselines import CEMConfig
from wavego.baselines.checkpoint import load_baseline
from wavego.baselines.nwm_cem.cem import cem_plan, interpolation
from wavego.baselines.nwm_cem.predictor import NWMCEMPredictor
from wavego.predictor.synthetic import synthetic_context


@given(st.integers(2, 32), st.integers(2, 8))
@settings(max_examples=30, deadline=None)
def test_interpolation_is_convex_and_hits_the_ends(h: int, k: int) -> None:
    m = interpolation(h, k)
    assert m.shape == (h, k) and (m >= 0).all() and np.allclose(m.sum(1), 1.0)
    assert m[0, 0] == 1.0 and m[-1, -1] == pytest.approx(1.0)


def test_converges_on_a_quadratic_inside_the_bounds() -> None:
    target = np.array([0.6, 0.0, -0.3])
    lo, hi = np.array([-1.0, 0.0, -1.0]), np.array([1.0, 0.0, 1.0])  # channel 1 masked

    def cost(seqs: np.ndarray) -> np.ndarray:
        out: np.ndarray = ((seqs - target) ** 2).sum(axis=(1, 2))
        return out

    cfg = CEMConfig(population=64, iterations=8, elites=8, knots=4)
    res = cem_plan(cost, lo, hi, 16, cfg, np.random.default_rng(0))
    assert np.abs(res.plan - target).max() < 0.1
    assert (res.plan >= lo).all() and (res.plan <= hi).all() and (res.plan[:, 1] == 0).all()
    assert (np.diff(res.best_costs) <= 0).all() and res.elite_costs[-1] < res.elite_costs[0]
    assert res.evaluations == 8 * 64 + 1
    again = cem_plan(cost, lo, hi, 16, cfg, np.random.default_rng(0))
    assert np.array_equal(res.plan, again.plan)  # deterministic in the generator


def test_improves_the_world_model_objective_on_a_fixed_context(
        tiny_ckpts: dict[str, Path]) -> None:
    ckpt = load_baseline(tiny_ckpts["nwm_cem"], "nwm_cem")
    cfg = CEMConfig(**{**CEM_TINY, "population": 32, "iterations": 6})
    pred = NWMCEMPredictor(ckpt.model, cfg, rng=np.random.default_rng(1))  # type: ignore[arg-type]
    ctx = synthetic_context(np.random.default_rng(5), n_hist=4, n_past=3)
    res, z_plan, elites, goal = pred.plan(ctx)
    assert res.elite_costs[-1] < res.elite_costs[0]
    assert (np.diff(res.best_costs) <= 0).all()
    # the reported cost is the plan's own: its rollout's weighted distance to the goal latent
    w = np.ones(16)
    w[-1] = cfg.terminal_weight
    d = ((z_plan - goal) ** 2).sum(-1)
    assert (d * w / w.sum()).sum() == pytest.approx(res.cost, rel=1e-4)
    assert elites.shape == (cfg.elites, 16, z_plan.shape[1])
