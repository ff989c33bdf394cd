"""`wavego export`: the shipped formats other tools read.

    wavego export onnx --ckpt checkpoints/predictor --out out/predictor.onnx
    wavego export lerobot --data data/train --data data/dagger1 --out out/lerobot

``onnx``: the predictor's batch-1 inference graph (static shapes, inputs named after
`ModelInputs`, outputs `OUTPUT_NAMES`), then the agreement check — the largest
|onnxruntime - torch| over the raw outputs of a few synthetic contexts — printed, and exit
status 1 when it exceeds `ATOL`.

``lerobot``: the episodes of one or more collection folders (expert and on-policy shards, in
the order given) as a LeRobotDataset v3 folder (`wavego.ecosystem.lerobot_v3`).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def _onnx(args: argparse.Namespace) -> int:
    import torch

    from wavego.predictor.checkpoint import load_checkpoint
    from wavego.predictor.onnx_export import ATOL, OnnxSession, agreement, export_onnx

    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    t0 = time.perf_counter()
    path = export_onnx(ckpt.model, args.out)
    seconds = time.perf_counter() - t0
    session = OnnxSession(path, threads=args.threads)
    diff = agreement(ckpt.model, session, np.random.default_rng(args.seed), n=args.checks)
    ok = diff <= ATOL
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB, {seconds:.1f} s)")
    print(f"agreement over {args.checks} synthetic contexts: max |onnxruntime - torch| = "
          f"{diff:.2e} ({'within' if ok else 'OVER'} ATOL {ATOL:.0e})")
    return 0 if ok else 1


def _lerobot(args: argparse.Namespace) -> int:
    from wavego.ecosystem.lerobot_v3 import export_lerobot

    done = export_lerobot(args.data, args.out)
    print(f"wrote {done.root}: LeRobotDataset v3, {done.episodes} episodes, {done.frames} "
          f"frames at {done.fps} fps, {done.bytes / 1e6:.2f} MB, {done.seconds:.1f} s")
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego export", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="format", required=True)
    o = sub.add_parser("onnx", help="the predictor's inference graph as ONNX")
    o.add_argument("--ckpt", type=Path, required=True, help="predictor checkpoint folder")
    o.add_argument("--out", type=Path, required=True, help="the .onnx file to write")
    o.add_argument("--checks", type=_positive, default=4,
                   help="synthetic contexts of the agreement check (default 4)")
    o.add_argument("--seed", type=int, default=0, help="seed of those contexts (default 0)")
    o.add_argument("--threads", type=_positive, default=1, help="torch/onnxruntime threads")
    o.set_defaults(run=_onnx)
    r = sub.add_parser("lerobot", help="collected episodes as a LeRobotDataset v3")
    r.add_argument("--data", type=Path, action="append", required=True,
                   help="a `wavego collect` folder (repeat: expert plus on-policy rounds)")
    r.add_argument("--out", type=Path, required=True,
                   help="the dataset folder to write (new or empty)")
    r.set_defaults(run=_lerobot)
    args = p.parse_args(list(argv))
    rc: int = args.run(args)
    return rc
