"""Train the world–action predictor on a collection folder; writes a checkpoint folder.

    wavego train --config configs/predictor_default.json --data data/train \\
        --out checkpoints/predictor/
    wavego train ... --resume          # continue an interrupted run in the same --out
    wavego train --method nwm_cem --config configs/nwm_cem.json --data data/train \\
        --out checkpoints/nwm_cem/       # a baseline (docs/baselines.md)

``--method`` picks what is trained: ``navwam`` (default) is the joint world–action predictor
of `wavego.predictor`; every other choice is a baseline of `wavego.baselines` (one folder
each: ``action_only``, ``nwm_cem``, ``futurenav``), whose config files name their method.
``--steps N`` overrides the config's step budget (the schedule is fitted to N; the manifest
records the command); ``--threads N`` its torch thread count.

Whole scenes are held out for validation (``val_fraction`` of the config). The manifest of
the checkpoint records this command, the seed, the data size, wall time, samples/s and the
final train and validation losses; ``OUT/curves.png`` plots the loss terms.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from wavego.baselines.registry import baseline_names


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, required=True, help="TrainConfig JSON")
    p.add_argument("--data", type=Path, required=True, nargs="+",
                   help="collection folder(s) (index.json); several are concatenated")
    p.add_argument("--init", type=Path, default=None,
                   help="start from this checkpoint's weights (fine-tuning, DAgger rounds)")
    p.add_argument("--out", type=Path, required=True, help="checkpoint folder to write")
    p.add_argument("--resume", action="store_true", help="continue from OUT/train_state")
    p.add_argument("--keep-state", action="store_true",
                   help="keep the resumable training state after completion (~4x the model)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--method", default="navwam", choices=("navwam", *baseline_names()),
                   help="navwam: the joint predictor (default); or a baseline")
    p.add_argument("--steps", type=int, default=None, help="override the config's steps")
    p.add_argument("--threads", type=int, default=None,
                   help="override the config's torch threads (a shared machine: 1)")
    args = p.parse_args(list(argv))
    # OpenMP threads that spin while waiting fight each other on a busy shared machine
    # (measured: 2 spinning threads ran 15x slower than 1 under load); passive waiting keeps
    # 2 threads useful. Only effective before torch starts its thread pool, hence here.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    from wavego.predictor.config import TrainConfig
    from wavego.predictor.dataset import ShardDataset
    from wavego.predictor.train import train

    if args.method != "navwam":
        return _train_baseline(args, argv)
    cfg = TrainConfig.load(args.config)
    if args.steps is not None:
        cfg = _with_steps(cfg, args.steps)
    if args.threads is not None:
        cfg = TrainConfig.from_dict({**cfg.to_dict(), "num_threads": args.threads})
    data = ShardDataset(args.data)
    tr, val = data.split_by_scene(cfg.val_fraction, cfg.seed)
    record = {
        "command": "wavego train " + " ".join(shlex.quote(a) for a in argv),
        "data": [str(d) for d in args.data],
        "init": None if args.init is None else str(args.init),
        "data_size": {"episodes": data.n_episodes, "samples": len(data),
                      "train_episodes": tr.n_episodes, "train_samples": len(tr),
                      "val_episodes": val.n_episodes, "val_samples": len(val),
                      "val_scenes": len(set(val.scene_seeds.tolist()))},
    }
    print(f"data: {len(tr)} train samples ({tr.n_episodes} episodes), {len(val)} val samples "
          f"({val.n_episodes} episodes, held-out scenes)", file=sys.stderr)
    res = train(cfg, tr, val, args.out, resume=args.resume, progress=not args.no_progress,
                record=record, keep_state=args.keep_state, init=args.init)
    f, v = res.final, res.val
    print(f"steps={res.step} wall={res.wall_s:.0f}s samples/s={res.samples_per_s:.1f}")
    print("final train: " + " ".join(f"{k}={f[k]:.4f}" for k in ("loss", "future", "inverse",
                                                               "action", "mode", "consistency",
                                                               "aux") if k in f))
    if v:
        print("final val:   " + " ".join(f"{k}={v[k]:.4f}" for k in (
            "loss", "future", "inverse", "action", "mode", "consistency", "aux")))
    print(f"checkpoint: {res.out}")
    return 0


def _with_steps(cfg: Any, steps: int) -> Any:
    from wavego.predictor.config import TrainConfig

    raw = {**cfg.to_dict(), "steps": steps, "warmup_steps": min(cfg.warmup_steps, steps - 1)}
    return TrainConfig.from_dict(raw)


def _record(args: argparse.Namespace, argv: Sequence[str], data: Any, tr: Any,
            val: Any) -> dict[str, Any]:
    print(f"data: {len(tr)} train samples ({tr.n_episodes} episodes), {len(val)} val samples "
          f"({val.n_episodes} episodes, held-out scenes)", file=sys.stderr)
    return {
        "command": "wavego train " + " ".join(shlex.quote(a) for a in argv),
        "data": [str(d) for d in args.data],
        "data_size": {"episodes": data.n_episodes, "samples": len(data),
                      "train_episodes": tr.n_episodes, "train_samples": len(tr),
                      "val_episodes": val.n_episodes, "val_samples": len(val),
                      "val_scenes": len(set(val.scene_seeds.tolist()))},
    }


def _train_baseline(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from wavego.baselines.config import BaselineConfig
    from wavego.baselines.trainer import train_baseline
    from wavego.errors import ConfigError
    from wavego.predictor.dataset import ShardDataset

    cfg = BaselineConfig.load(args.config)
    if cfg.method != args.method:
        raise ConfigError("method", cfg.method, f"{args.config} is a {cfg.method!r} config, "
                                                f"not --method {args.method}")
    if args.init is not None:
        raise ConfigError("init", str(args.init), "fine-tuning is for --method navwam only")
    if args.steps is not None:
        cfg = cfg.with_steps(args.steps)
    data = ShardDataset(args.data)
    tr, val = data.split_by_scene(cfg.train.val_fraction, cfg.train.seed)
    record = _record(args, argv, data, tr, val)
    res = train_baseline(cfg, tr, val, args.out, resume=args.resume,
                         progress=not args.no_progress, record=record, keep_state=args.keep_state)
    print(f"method={cfg.method} steps={res.step} wall={res.wall_s:.0f}s "
          f"samples/s={res.samples_per_s:.1f}")
    print("final train: " + " ".join(f"{k}={v:.4f}" for k, v in res.final.items()))
    if res.val:
        print("final val:   " + " ".join(f"{k}={v:.4f}" for k, v in res.val.items()
                                         if k != "step"))
    print(f"checkpoint: {res.out}")
    return 0
