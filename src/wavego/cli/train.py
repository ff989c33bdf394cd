"""Train the world–action predictor on a collection folder; writes a checkpoint folder.

    wavego train --config configs/predictor_default.json --data data/train \\
        --out checkpoints/predictor/
    wavego train ... --resume          # continue an interrupted run in the same --out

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
    args = p.parse_args(list(argv))
    # OpenMP threads that spin while waiting fight each other on a busy shared machine
    # (measured: 2 spinning threads ran 15x slower than 1 under load); passive waiting keeps
    # 2 threads useful. Only effective before torch starts its thread pool, hence here.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    from wavego.predictor.config import TrainConfig
    from wavego.predictor.dataset import ShardDataset
    from wavego.predictor.train import train

    cfg = TrainConfig.load(args.config)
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
