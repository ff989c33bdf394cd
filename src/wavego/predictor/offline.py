"""Offline figures of a checkpoint on held-out scenes: does it use what it is given?

    python -m wavego.predictor.offline --ckpt runs/predictor/route_quick --data data/route

Measured on today's main before issue 15: the first-step R² (0.73 / 0.84 for vx / wz)
lost to "repeat the previous expert action" (0.90 / 0.95), swapping the goal image moved
the first-step turn rate by 0.12 rad/s, and the world latent had collapsed (std ≈ 0.05).
So this module reports, on the held-out scenes of the checkpoint's own split:

* first-step R² of vx and wz against the expert's label, beside the same R² of the
  "repeat the previous expert action" baseline (the label of step t - 1; rest at t = 0)
  and of "repeat the previous executed command" (what the model itself is given);
* swap tests (`swap_effect`): the next node, and separately the goal image, replaced by
  those of a sample of *another episode*; the effect is the mean |Δ| of the predicted wz
  (rad/s) and vx (m/s) over the first `SWAP_STEPS` steps (what a fixed-K prefix executes
  first). A model that ignores an input scores 0. The goal swap is also reported on the
  samples whose next node is the goal (the approach, where the goal image should decide);
* the world latent's spread: the per-dimension std of the predicted ẑ_{t+1} (ensemble mean)
  across samples, averaged over dimensions;
* the ensemble disagreement as a failure score: the AUC of the mean disagreement over
  j = 1..8 for "a failure (failed transition or new collision) within the next 8 steps".
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from wavego._ranking import rank_auc
from wavego.predictor.batch import NODE_ABSENT, NODE_LAST, Batch
from wavego.predictor.dataset import ShardDataset
from wavego.predictor.model import WorldActionModel
from wavego.predictor.tensors import batch_inputs

SWAP_STEPS = 4  # the first steps of the chunk, where a changed input must show
FAIL_STEPS = 8  # failure horizon of the disagreement AUC (a fixed-K = 8 prefix)


@dataclass(frozen=True)
class SwapEffect:
    """Mean |Δ| of the predicted actions over the first `SWAP_STEPS` steps."""

    wz: float  # rad/s
    vx: float  # m/s
    pairs: int


@dataclass(frozen=True)
class OfflineReport:
    samples: int
    r2_vx: float
    r2_wz: float
    repeat_r2_vx: float  # "repeat the previous expert action"
    repeat_r2_wz: float
    repeat_exec_r2_vx: float  # "repeat the previous executed command" (a model input)
    repeat_exec_r2_wz: float
    swap_node: SwapEffect | None  # None: no sample with a node
    swap_goal: SwapEffect
    swap_goal_last: SwapEffect | None  # the goal swap where the next node is the goal
    latent_std: float
    disagreement_auc: float | None  # None: no failure (or only failures) in the sample
    failures: int

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def other_episode(episode: np.ndarray) -> np.ndarray:
    """(B,) indices: for each sample, a sample of *another* episode (the batch sorted by
    episode and rolled by half; where one episode holds over half of it, another episode's
    sample picked in turn). Needs at least two episodes in the batch."""
    order = np.argsort(episode, kind="stable")
    pick = np.empty_like(order)
    pick[order] = np.roll(order, len(order) // 2)
    for i in np.flatnonzero(episode[pick] == episode):
        others = np.flatnonzero(episode != episode[i])
        if not others.size:
            raise ValueError("a swap needs samples of at least two episodes")
        pick[i] = others[i % others.size]
    return pick


@torch.no_grad()
def _actions(model: WorldActionModel, batch: Batch) -> np.ndarray:
    """Predicted actions (B, H, 4) in physical units (the most probable component)."""
    out = model(batch_inputs(batch))
    act: np.ndarray = model.denorm_action(out.act_mean).numpy()
    return act


Swapped = Literal["node", "goal_rgb"]


def swap_effect(model: WorldActionModel, batch: Batch, field: Swapped) -> SwapEffect:
    """Effect of replacing ``field`` ("node" or "goal_rgb") by another episode's."""
    perm = other_episode(batch.episode)
    swapped = replace(batch, **{field: getattr(batch, field)[perm]})
    base, alt = _actions(model, batch), _actions(model, swapped)
    d = np.abs(alt[:, :SWAP_STEPS] - base[:, :SWAP_STEPS])  # (B, J, 4)
    return SwapEffect(wz=float(d[..., 2].mean()), vx=float(d[..., 0].mean()), pairs=len(batch))


def r2(y: np.ndarray, p: np.ndarray) -> float:
    sst = float(((y - y.mean()) ** 2).sum())
    return 1.0 - float(((y - p) ** 2).sum()) / sst if sst > 0 else float("nan")


def _previous_label(data: ShardDataset, anchors: np.ndarray) -> np.ndarray:
    """The expert's label of step t - 1 for each anchor (the rest action at t = 0)."""
    first, t, _ = data.anchor_rows(anchors)
    prev: np.ndarray = data.array("step.label_action")[first + np.maximum(t - 1, 0)].copy()
    prev[t == 0, :3] = 0.0
    return prev


def failure_soon(data: ShardDataset, anchors: np.ndarray) -> np.ndarray:
    """True where a failed transition or a new collision happens in steps t .. t+7."""
    first, t, n = data.anchor_rows(anchors)
    bad = (data.array("step.event") != 0) | (data.array("step.collided") != 0)
    out = np.zeros(len(anchors), bool)
    for j in range(FAIL_STEPS):
        out |= (t + j < n) & bad[first + np.minimum(t + j, n - 1)]
    return out


@torch.no_grad()
def evaluate(model: WorldActionModel, data: ShardDataset, rng: np.random.Generator,
             samples: int = 2000, batch_size: int = 64) -> OfflineReport:
    """The module docstring's figures on ``samples`` anchors of ``data`` (uniform)."""
    model.eval()
    # random order: each batch mixes episodes, so every sample has swap partners
    anchors = rng.choice(len(data), size=min(samples, len(data)), replace=False)
    prev = _previous_label(data, anchors)
    fail = failure_soon(data, anchors)
    ys, ps, lat, dis, execs = [], [], [], [], []
    node_fx: list[SwapEffect] = []
    goal_fx: list[SwapEffect] = []
    last_fx: list[SwapEffect] = []
    for lo in range(0, len(anchors), batch_size):
        batch = data.batch(anchors[lo: lo + batch_size])
        out = model(batch_inputs(batch))
        ps.append(model.denorm_action(out.act_mean)[:, 0].numpy())
        ys.append(batch.target_action[:, 0])
        execs.append(batch.past_actions[:, -1])
        lat.append(out.latent[:, 0].mean(dim=1).numpy())  # (B, D) ensemble mean of ẑ_{t+1}
        dis.append(out.latent[:, :FAIL_STEPS].var(dim=2).mean(dim=(1, 2)).numpy())
        if len(np.unique(batch.episode)) > 1:
            goal_fx.append(swap_effect(model, batch, "goal_rgb"))
            has_node = batch.node[:, NODE_ABSENT] == 0
            if has_node.sum() > 1 and len(np.unique(batch.episode[has_node])) > 1:
                node_fx.append(swap_effect(model, batch.take(np.flatnonzero(has_node)),
                                           "node"))
            last = np.flatnonzero(batch.node[:, NODE_LAST] == 1)
            if len(np.unique(batch.episode[last])) > 1:
                last_fx.append(swap_effect(model, batch.take(last), "goal_rgb"))
    y, p, ex = np.concatenate(ys), np.concatenate(ps), np.concatenate(execs)
    return OfflineReport(
        samples=len(anchors), r2_vx=r2(y[:, 0], p[:, 0]), r2_wz=r2(y[:, 2], p[:, 2]),
        repeat_r2_vx=r2(y[:, 0], prev[:, 0]), repeat_r2_wz=r2(y[:, 2], prev[:, 2]),
        repeat_exec_r2_vx=r2(y[:, 0], ex[:, 0]), repeat_exec_r2_wz=r2(y[:, 2], ex[:, 2]),
        swap_node=_mean(node_fx) if node_fx else None, swap_goal=_mean(goal_fx),
        swap_goal_last=_mean(last_fx) if last_fx else None,
        latent_std=float(np.concatenate(lat).std(axis=0).mean()),
        disagreement_auc=rank_auc(np.concatenate(dis), fail), failures=int(fail.sum()))


def _mean(fx: list[SwapEffect]) -> SwapEffect:
    n = sum(f.pairs for f in fx)
    return SwapEffect(wz=sum(f.wz * f.pairs for f in fx) / n,
                      vx=sum(f.vx * f.pairs for f in fx) / n, pairs=n)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m wavego.predictor.offline", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", type=Path, required=True)
    p.add_argument("--data", type=Path, nargs="+", required=True)
    p.add_argument("--samples", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", type=Path, default=None, help="also write the report here")
    p.add_argument("--all", action="store_true",
                   help="use all of --data (a held-out collection), not the checkpoint's "
                        "held-out scenes of it")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    from wavego.predictor.checkpoint import load_checkpoint

    ckpt = load_checkpoint(args.ckpt)
    data = ShardDataset(args.data)
    val = data if args.all else data.split_by_scene(ckpt.config.val_fraction,
                                                    ckpt.config.seed)[1]
    rep = evaluate(ckpt.model, val, np.random.default_rng(args.seed), args.samples)
    text = json.dumps(rep.to_dict(), indent=1)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
