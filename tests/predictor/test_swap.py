"""Swap test: replacing the next node (and, separately, the goal image) by another episode's
moves the predicted actions. Required effect sizes (docs/predictor.md, "Swap test"): on
held-out samples, mean |Δwz| over the first 4 steps >= 0.2 rad/s for the node swap and mean
|Δvx| >= 0.05 m/s for the goal swap. A tiny model trained for 200 steps on the
`conditioned_batch` pool (the action depends on both inputs) must meet them; without the
node input the node swap changes nothing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from predictor_helpers import tiny_config

from wavego._ranking import rank_auc as auc
from wavego.predictor.config import TrainConfig
from wavego.predictor.model import WorldActionModel
from wavego.predictor.offline import SWAP_STEPS, other_episode, r2, swap_effect
from wavego.predictor.synthetic import SyntheticDataset, conditioned_batch
from wavego.predictor.train import fresh_state, train_step

NODE_WZ, GOAL_VX = 0.2, 0.05  # required: rad/s and m/s, mean over the first SWAP_STEPS


def _config(node: bool) -> TrainConfig:
    cfg = tiny_config()
    model = replace(cfg.model, image_size=32, image_downsample=1, lidar_beams=36,
                    lidar_sectors=36, node_input=node, displacement_head=node)
    return replace(cfg, model=model, loss=replace(cfg.loss, displacement=0.5 if node else 0.0),
                   steps=200, batch_size=16, future_steps=2, warmup_steps=10)


def _trained(node: bool) -> WorldActionModel:
    cfg = _config(node)
    torch.set_num_threads(1)
    st = fresh_state(cfg)
    data = SyntheticDataset(256, seed=0, side=32, beams=36, conditioned=True)
    for _ in range(cfg.steps):
        train_step(st, cfg, data)
    return st.model.eval()


@pytest.fixture(scope="module")
def held_out() -> object:
    return conditioned_batch(np.random.default_rng(5), 64, side=32, beams=36,
                             episode_offset=1000)


def test_node_and_goal_swaps_move_the_actions(held_out: object) -> None:
    model = _trained(node=True)
    node = swap_effect(model, held_out, "node")  # type: ignore[arg-type]
    goal = swap_effect(model, held_out, "goal_rgb")  # type: ignore[arg-type]
    assert node.wz >= NODE_WZ, node
    assert goal.vx >= GOAL_VX, goal
    assert node.pairs == 64 and SWAP_STEPS == 4


def test_a_model_without_the_node_input_ignores_it(held_out: object) -> None:
    cfg = _config(node=False)
    model = fresh_state(cfg).model.eval()  # untrained is enough: the input is not wired
    fx = swap_effect(model, held_out, "node")  # type: ignore[arg-type]
    assert fx.wz == 0.0 and fx.vx == 0.0


def test_swap_partners_come_from_other_episodes() -> None:
    ep = np.array([3, 3, 3, 3, 3, 1, 2])  # one episode holds most of the batch
    pick = other_episode(ep)
    assert (ep[pick] != ep).all()
    with pytest.raises(ValueError):
        other_episode(np.array([4, 4]))


def test_r2_and_auc() -> None:
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert r2(y, y) == 1.0 and r2(y, np.full(4, y.mean())) == 0.0
    s = np.array([0.1, 0.4, 0.35, 0.8])
    assert auc(s, np.array([False, False, True, True])) == 0.75
    assert auc(s, np.zeros(4, bool)) is None
