"""Train a baseline: the joint predictor's trainer discipline for other models and losses.

Same sampling (stratified ``data.sample``, unweighted loss), schedule (`lr_at`: warm-up then
cosine to 10 %), AdamW groups, gradient clipping, EMA target encoder (methods with a
future-latent term), future-frame subsets and validation on held-out scenes as
`wavego.predictor.train`, and the same determinism: one ``torch.Generator`` and one
``np.random.Generator`` seeded from ``TrainConfig.seed``. Every ``ckpt_every`` steps the
training state is written atomically to ``OUT/train_state/`` so ``resume=True`` continues an
interrupted run to the bit-identical result. On completion: the checkpoint folder
(`save_baseline`) and ``OUT/curves.png``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from wavego.baselines.checkpoint import MANIFEST, save_baseline
from wavego.baselines.config import BaselineConfig
from wavego.baselines.registry import baseline_model, get_baseline
from wavego.errors import ConfigError
from wavego.predictor.checkpoint import CheckpointError
from wavego.predictor.losses import TargetEncoder
from wavego.predictor.model import ObsEncoder, n_params
from wavego.predictor.tensors import batch_inputs, batch_targets
from wavego.predictor.train import Sampler, TrainResult, lr_at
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


@dataclass
class _State:
    model: nn.Module
    target: TargetEncoder | None
    opt: torch.optim.Optimizer
    gen: torch.Generator
    rng: np.random.Generator
    step: int = 0
    wall_s: float = 0.0
    history: list[dict[str, float]] = field(default_factory=list)
    val_history: list[dict[str, float]] = field(default_factory=list)


def _obs_encoder(model: nn.Module) -> ObsEncoder:
    enc = getattr(model, "obs", None)
    if not isinstance(enc, ObsEncoder):
        raise ConfigError("model", type(model).__name__, "has no E_obs for the EMA target")
    return enc


def _fresh(cfg: BaselineConfig) -> _State:
    t = cfg.train
    gen = torch.Generator().manual_seed(t.seed)
    model = baseline_model(cfg.method).build(
        cfg, int(torch.randint(0, 2**31 - 1, (1,), generator=gen)))
    target = TargetEncoder(_obs_encoder(model)) if get_baseline(cfg.method).uses_target else None
    decay = [p for p in model.parameters() if p.ndim >= 2]
    rest = [p for p in model.parameters() if p.ndim < 2]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": t.weight_decay},
                             {"params": rest, "weight_decay": 0.0}], lr=t.lr, betas=(0.9, 0.98))
    return _State(model, target, opt, gen, np.random.default_rng(t.seed))


def _save_state(folder: Path, st: _State, cfg: BaselineConfig) -> None:
    save_state_files(folder, st, cfg.to_dict())


def _load_state(folder: Path, cfg: BaselineConfig) -> _State | None:
    return load_matching(folder, lambda c: BaselineConfig.from_dict(c) == cfg,
                         lambda: _fresh(cfg))


def _step(st: _State, cfg: BaselineConfig, data: Sampler) -> dict[str, float]:
    t = cfg.train
    st.model.train()
    batch = data.sample(st.rng, t.batch_size)
    x, y = batch_inputs(batch), batch_targets(batch)
    y = y._replace(weight=torch.ones_like(y.weight))  # sampling already applied the weights
    future_idx = torch.randperm(t.model.horizon, generator=st.gen)[: t.future_steps].sort().values
    for g in st.opt.param_groups:
        g["lr"] = lr_at(t, st.step)
    loss, logs = baseline_model(cfg.method).loss(st.model, st.target, x, y, cfg, future_idx)
    st.opt.zero_grad(set_to_none=True)
    loss.backward()  # type: ignore[no-untyped-call]
    gnorm = torch.nn.utils.clip_grad_norm_(st.model.parameters(), t.grad_clip)
    st.opt.step()
    if st.target is not None:
        st.target.update(_obs_encoder(st.model), t.ema_decay)
    st.step += 1
    return {**logs, "grad_norm": float(gnorm), "lr": lr_at(t, st.step - 1)}


@torch.no_grad()
def _validate(st: _State, cfg: BaselineConfig, data: Sampler) -> dict[str, float]:
    """Mean losses on fixed held-out batches (training mode, no gradient: the FutureNav
    auxiliary layer runs so its term is validated too; nothing else depends on the mode)."""
    t = cfg.train
    st.model.train()
    rng = np.random.default_rng([t.seed, 0x7A1])
    idx = torch.arange(t.model.horizon)
    loss = baseline_model(cfg.method).loss
    acc: dict[str, float] = {}
    for _ in range(t.val_batches):
        batch = data.sample(rng, t.batch_size)
        x, y = batch_inputs(batch), batch_targets(batch)
        y = y._replace(weight=torch.ones_like(y.weight))
        for k, v in loss(st.model, st.target, x, y, cfg, idx)[1].items():
            acc[k] = acc.get(k, 0.0) + v / t.val_batches
    return acc


def train_baseline(cfg: BaselineConfig, data: Sampler, val: Sampler | None, out: str | Path,
                   resume: bool = False, progress: bool = True, stop_after: int | None = None,
                   record: dict[str, Any] | None = None, keep_state: bool = False
                   ) -> TrainResult:
    """Train ``cfg.method`` to ``cfg.train.steps`` and write the checkpoint folder ``out``."""
    t = cfg.train
    torch.set_num_threads(t.num_threads)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    st = _load_state(folder, cfg) if resume else None
    if st is None:
        if resume and (folder / MANIFEST).is_file():
            raise CheckpointError(folder, "already complete (no training state to resume)")
        st = _fresh(cfg)
    spec = LoopSpec(t.steps, t.batch_size, t.log_every, t.val_every, t.ckpt_every)
    run = st  # the loop's closures see the narrowed type
    best = BestWeights(folder)  # the shipped weights: the best held-out validation
    loop = run_loop(run, spec, step=lambda: _step(run, cfg, data),
                    validate=None if val is None else (lambda: _validate(run, cfg, val)),
                    save=lambda: _save_state(folder, run, cfg), desc=f"train {cfg.method}",
                    progress=progress, stop_after=stop_after,
                    on_validate=lambda row: best.offer(run.model, row))
    if loop.done:
        rec = {**(record or {}), "method": cfg.method, **manifest_record(
            st, spec, loop, seed=t.seed, threads=t.num_threads, n_params=n_params(st.model),
            loss_terms=sorted(get_baseline(cfg.method).terms))}
        rec["selected"] = best.restore(st.model, st.step).record()
        save_baseline(folder, st.model, cfg, rec)
        plot_curves(folder / CURVES, st.history, st.val_history, cfg.method)
        if not keep_state:
            remove_state(folder)
    return TrainResult(folder, st.step, st.wall_s, loop.samples_per_s, loop.final_train,
                       loop.final_val, loop.done)


def plot_curves(path: Path, history: list[dict[str, float]],
                val_history: list[dict[str, float]], title: str) -> None:
    """One panel per logged quantity (train and held-out-scene validation)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in (history[0] if history else {}) if k not in ("step", "lr", "grad_norm")]
    cols = 3
    rows_n = max(1, -(-len(keys) // cols))
    fig, axes = plt.subplots(rows_n, cols, figsize=(14, 3.3 * rows_n), squeeze=False)
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    for ax, key in zip(axes.flat, keys, strict=False):
        for rows, label in ((history, "train"), (val_history, "val (held-out scenes)")):
            pts = [(r["step"], r[key]) for r in rows if key in r]
            if pts:
                ax.plot(*zip(*pts, strict=True), label=label)
        ax.set_title(key)
        if key != "mode_acc" and all(r.get(key, 1.0) > 0 for r in history):
            ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes.flat[0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
