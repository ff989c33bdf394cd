"""The trainer: seeded, resumable, validated on held-out scenes, curves to PNG.

All randomness comes from one ``torch.Generator`` (init, future-frame subsets, bootstrap
masks) and one ``np.random.Generator`` (batch sampling), both seeded from
``TrainConfig.seed``; nothing seeds globally. Every ``ckpt_every`` steps the full training
state (model, EMA target encoder, optimizer, step, both RNG states, the loss history) is
written atomically to ``OUT/train_state/`` (a safetensors file per save, then a JSON that
names it and its sha256, replaced last), so an interrupted run resumed with ``resume=True``
continues to the bit-identical result of an uninterrupted one on the same machine.

Batches come from ``data.sample(rng, B)`` which draws anchors ∝ the stratification weight
(see `wavego.predictor.dataset`), so the training loss is *unweighted* (``Batch.weight`` is
replaced by ones); validation samples the held-out scenes the same way with a fixed seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from wavego.predictor.batch import Batch
from wavego.predictor.checkpoint import (
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)
from wavego.predictor.config import TrainConfig
from wavego.predictor.losses import TERMS, TargetEncoder, compute_losses
from wavego.predictor.model import WorldActionModel, build_model, n_params
from wavego.predictor.tensors import batch_inputs, batch_targets
from wavego.predictor.train_state import STATE_DIR as STATE_DIR  # re-exported
from wavego.predictor.train_state import (
    BestWeights,
    LoopSpec,
    load_matching,
    manifest_record,
    remove_state,
    run_loop,
    save_state_files,
)

CURVES = "curves.png"


class Sampler(Protocol):
    """What the trainer needs of a dataset (`ShardDataset`, `SyntheticDataset`)."""

    def sample(self, rng: np.random.Generator, b: int) -> Batch: ...


@dataclass
class TrainState:
    model: WorldActionModel
    target: TargetEncoder
    opt: torch.optim.Optimizer
    gen: torch.Generator
    rng: np.random.Generator
    step: int = 0
    wall_s: float = 0.0
    history: list[dict[str, float]] = field(default_factory=list)  # train, every log_every
    val_history: list[dict[str, float]] = field(default_factory=list)


@dataclass(frozen=True)
class TrainResult:
    out: Path
    step: int
    wall_s: float
    samples_per_s: float
    final: dict[str, float]  # mean train logs over the last log window
    val: dict[str, float]  # last validation
    completed: bool


# ---------------------------------------------------------------- setup


def make_optimizer(model: WorldActionModel, cfg: TrainConfig) -> torch.optim.Optimizer:
    """AdamW; weight decay on matrices and conv kernels only."""
    decay = [p for p in model.parameters() if p.ndim >= 2]
    rest = [p for p in model.parameters() if p.ndim < 2]
    groups = [{"params": decay, "weight_decay": cfg.weight_decay},
              {"params": rest, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.98))


def fresh_state(cfg: TrainConfig) -> TrainState:
    gen = torch.Generator().manual_seed(cfg.seed)
    model = build_model(cfg.model, int(torch.randint(0, 2**31 - 1, (1,), generator=gen)))
    return TrainState(model, TargetEncoder(model.obs), make_optimizer(model, cfg), gen,
                      np.random.default_rng(cfg.seed))


def init_from(st: TrainState, ckpt: str | Path, cfg: TrainConfig) -> tuple[str, ...]:
    """Start from a trained checkpoint's weights (fine-tuning, e.g. a DAgger round);
    optimiser, schedule and step start afresh. The architecture must match, except that the
    action head may gain mixture components (``action_modes``): its layers then keep their
    fresh initialisation. Returns the names of the parameters not taken over."""
    src = load_checkpoint(ckpt)
    if replace(src.config.model, action_modes=cfg.model.action_modes) != cfg.model:
        raise CheckpointError(ckpt, "its model config differs from the training config's")
    own = st.model.state_dict()
    taken = {k: v for k, v in src.model.state_dict().items()
             if k in own and own[k].shape == v.shape}
    st.model.load_state_dict(taken, strict=False)
    st.target = TargetEncoder(st.model.obs)
    return tuple(sorted(set(own) - set(taken)))


def lr_at(cfg: TrainConfig, step: int) -> float:
    """Linear warm-up, then cosine decay to 10 % of ``lr``."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    frac = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return cfg.lr * (0.1 + 0.9 * 0.5 * (1.0 + math.cos(math.pi * min(frac, 1.0))))


# ---------------------------------------------------------------- state files


def save_state(folder: Path, st: TrainState, cfg: TrainConfig) -> None:
    save_state_files(folder, st, cfg.to_dict())


def load_state(folder: Path, cfg: TrainConfig) -> TrainState | None:
    return load_matching(folder, lambda c: TrainConfig.from_dict(c) == cfg,
                         lambda: fresh_state(cfg))


# ---------------------------------------------------------------- steps


def train_step(st: TrainState, cfg: TrainConfig, data: Sampler) -> dict[str, float]:
    st.model.train()
    batch = data.sample(st.rng, cfg.batch_size)
    x, y = batch_inputs(batch), batch_targets(batch)
    y = y._replace(weight=torch.ones_like(y.weight))  # sampling already applied the weights
    h, e = cfg.model.horizon, cfg.model.ensemble
    future_idx = torch.randperm(h, generator=st.gen)[: cfg.future_steps].sort().values
    member = torch.bernoulli(torch.full((cfg.batch_size, e), 0.5), generator=st.gen)
    for g in st.opt.param_groups:
        g["lr"] = lr_at(cfg, st.step)
    res = compute_losses(st.model, st.target, x, y, cfg.loss, future_idx, member)
    st.opt.zero_grad(set_to_none=True)
    res.loss.backward()  # type: ignore[no-untyped-call]
    gnorm = torch.nn.utils.clip_grad_norm_(st.model.parameters(), cfg.grad_clip)
    st.opt.step()
    st.target.update(st.model.obs, cfg.ema_decay)
    st.step += 1
    return {**res.logs, "grad_norm": float(gnorm), "lr": lr_at(cfg, st.step - 1)}


@torch.no_grad()
def validate(st: TrainState, cfg: TrainConfig, data: Sampler) -> dict[str, float]:
    """Mean losses on ``val_batches`` fixed batches (own seed: the training RNGs stay put)."""
    st.model.eval()
    rng = np.random.default_rng([cfg.seed, 0x7A1])
    idx = torch.arange(cfg.model.horizon)
    acc: dict[str, float] = {}
    for _ in range(cfg.val_batches):
        batch = data.sample(rng, cfg.batch_size)
        x, y = batch_inputs(batch), batch_targets(batch)
        y = y._replace(weight=torch.ones_like(y.weight))
        logs = compute_losses(st.model, st.target, x, y, cfg.loss, idx).logs
        for k, v in logs.items():
            acc[k] = acc.get(k, 0.0) + v / cfg.val_batches
    return acc


def train(cfg: TrainConfig, data: Sampler, val: Sampler | None, out: str | Path,
          resume: bool = False, progress: bool = True, stop_after: int | None = None,
          record: dict[str, Any] | None = None, keep_state: bool = False,
          on_step: Callable[[TrainState], None] | None = None,
          init: str | Path | None = None) -> TrainResult:
    """Train to ``cfg.steps`` and write the checkpoint folder ``out``.

    ``init`` names a checkpoint whose weights a fresh run starts from (a resumed run keeps
    its own state).

    ``stop_after`` ends early after that step (an interruption, used by tests). The training
    state is removed on completion unless ``keep_state`` (it is ~4x the model's size).
    """
    torch.set_num_threads(cfg.num_threads)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    st = load_state(folder, cfg) if resume else None
    if st is None:
        if resume and (folder / "manifest.json").is_file():
            raise CheckpointError(folder, "already complete (no training state to resume)")
        st = fresh_state(cfg)
        if init is not None:
            init_from(st, init, cfg)
    spec = LoopSpec(cfg.steps, cfg.batch_size, cfg.log_every, cfg.val_every, cfg.ckpt_every)
    run = st  # the loop's closures see the narrowed type
    best = BestWeights(folder)  # the shipped weights: the best held-out validation
    loop = run_loop(
        run, spec, step=lambda: train_step(run, cfg, data),
        validate=None if val is None else (lambda: validate(run, cfg, val)),
        save=lambda: save_state(folder, run, cfg), desc="train", progress=progress,
        postfix=lambda row: {"loss": f"{row['loss']:.3f}", "fut": f"{row['future']:.3f}",
                             "act": f"{row['action']:.2f}", "mode": f"{row['mode']:.3f}"},
        on_step=on_step, stop_after=stop_after,
        on_validate=lambda row: best.offer(run.model, row))
    if loop.done:
        rec = {**(record or {}), **manifest_record(
            st, spec, loop, seed=cfg.seed, threads=cfg.num_threads,
            n_params=n_params(st.model), loss_terms=list(TERMS))}
        rec["selected"] = best.restore(st.model, st.step).record()
        save_checkpoint(folder, st.model, cfg, rec)
        plot_curves(folder / CURVES, st.history, st.val_history)
        if not keep_state:
            remove_state(folder)
    return TrainResult(folder, st.step, st.wall_s, loop.samples_per_s, loop.final_train,
                       loop.final_val, loop.done)


def plot_curves(path: Path, history: list[dict[str, float]],
                val_history: list[dict[str, float]]) -> None:
    """One panel per loss term (train and held-out-scene validation), log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = ("loss", *TERMS, "action_mse", "mode_acc")
    cols = 3
    rows_n = -(-len(keys) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(14, 3.3 * rows_n))
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    for ax, key in zip(axes.flat, keys, strict=False):
        for rows, label in ((history, "train"), (val_history, "val (held-out scenes)")):
            if rows:
                ax.plot([r["step"] for r in rows], [r[key] for r in rows], label=label)
        ax.set_title(key)
        if key != "mode_acc" and any(r.get(key, 0.0) > 0 for r in history):
            ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes.flat[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
