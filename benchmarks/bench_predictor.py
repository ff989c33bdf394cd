"""Batch-1 latency of the world–action predictor: torch eager and onnxruntime.

    python benchmarks/bench_predictor.py                      # default config, random init
    python benchmarks/bench_predictor.py --ckpt checkpoints/predictor --threads 1

Times the raw graph (model forward / session.run on prepared arrays) and the full
`LearnedPredictor.predict` (context -> validated `Prediction`), interleaved call by call so
that each sees the same load. Prints median and p90 in ms and, next to each figure, its goal
and met / not met: <= 2 ms eager and <= 0.5 ms onnxruntime (graph only, median), predict()
within 1.2x of its graph (median ratio). Asserts nothing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from wavego.predictor.checkpoint import load_checkpoint, save_checkpoint
from wavego.predictor.config import TrainConfig
from wavego.predictor.inference import LearnedPredictor, context_arrays, run_torch
from wavego.predictor.model import build_model, n_params
from wavego.predictor.onnx_export import OnnxSession, max_abs_diff
from wavego.predictor.synthetic import synthetic_context

GRAPH_GOAL_MS = {"torch eager": 2.0, "onnxruntime": 0.5}
WRAPPER_GOAL = 1.2  # predict() / graph


def _time(fns: dict[str, Callable[[], object]], n: int) -> dict[str, list[float]]:
    """Seconds per call of each function, the functions taking turns call by call."""
    for fn in fns.values():
        for _ in range(max(10, n // 10)):
            fn()
    ts: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(n):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            ts[name].append(time.perf_counter() - t0)
    return ts


def _verdict(ok: bool) -> str:
    return "met" if ok else "not met"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", type=Path, default=None, help="checkpoint folder (default: "
                   "configs/predictor_default.json, random init)")
    p.add_argument("--config", type=Path, default=Path("configs/predictor_default.json"))
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--n", type=int, default=500)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    tmp = Path(tempfile.mkdtemp(prefix="bench-predictor-"))
    if args.ckpt is None:
        cfg = TrainConfig.load(args.config)
        args.ckpt = save_checkpoint(tmp / "ck", build_model(cfg.model, 0), cfg)
    model = load_checkpoint(args.ckpt).model
    ctx = synthetic_context(np.random.default_rng(0), n_hist=4, n_past=3,
                            language="go to the red panel")
    arrays = context_arrays(ctx, model.cfg)
    sess = OnnxSession.from_model(model, tmp / "model.onnx", threads=args.threads)
    diff = max_abs_diff(run_torch(model, arrays), sess.run(arrays))
    eager = LearnedPredictor(args.ckpt, threads=args.threads)
    ort = LearnedPredictor(args.ckpt, backend="onnx", threads=args.threads,
                           onnx_path=tmp / "model2.onnx")
    print(f"predictor: {n_params(model)} parameters, threads={args.threads}, "
          f"torch {torch.__version__}, max |ort - torch| = {diff:.2e}")
    rows: dict[str, Callable[[], object]] = {
        "torch eager, graph": lambda: run_torch(model, arrays),
        "onnxruntime, graph": lambda: sess.run(arrays),
        "torch eager, predict()": lambda: eager.predict(ctx),
        "onnxruntime, predict()": lambda: ort.predict(ctx),
    }
    ts = _time(rows, args.n)
    med = {name: float(np.median(t)) * 1e3 for name, t in ts.items()}
    for name, t in ts.items():
        backend, what = name.split(", ")
        if what == "graph":
            goal = GRAPH_GOAL_MS[backend]
            note = f"goal <= {goal} ms: {_verdict(med[name] <= goal)}"
        else:
            ratio = med[name] / med[f"{backend}, graph"]
            note = (f"{ratio:.2f}x the graph, goal <= {WRAPPER_GOAL}x: "
                    f"{_verdict(ratio <= WRAPPER_GOAL)}")
        print(f"{name:<24} median {med[name]:6.3f} ms   p90 "
              f"{float(np.percentile(t, 90)) * 1e3:6.3f} ms   ({note})")


if __name__ == "__main__":
    main()
