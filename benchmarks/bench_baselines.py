"""Batch-1 `predict` latency of the baseline predictors (what NWM + CEM's planning costs).

    python benchmarks/bench_baselines.py                       # shipped checkpoints
    python benchmarks/bench_baselines.py --methods nwm_cem --population 128 --iterations 8

Times the full ``predict`` (context -> `Prediction`) on a synthetic context, 1 thread by
default, with each shipped checkpoint (configs/<method>.json at random init when a checkpoint
folder is missing). Prints median and p90 in ms, and for NWM + CEM the rollouts per call and
the simulated latency the closed loop applies (max(nominal 0.12 s, measured)).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from wavego import paths
from wavego.baselines import BaselineConfig, baseline_model, baseline_names
from wavego.baselines.checkpoint import load_baseline, save_baseline
from wavego.baselines.factory import baseline_predictor
from wavego.baselines.nwm_cem.predictor import NWMCEMPredictor
from wavego.executor.config import TimingConfig
from wavego.predictor.synthetic import synthetic_context


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--methods", nargs="+", default=list(baseline_names()),
                   choices=baseline_names())
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--population", type=int, default=None, help="override cem.population")
    p.add_argument("--iterations", type=int, default=None, help="override cem.iterations")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    ctx = synthetic_context(np.random.default_rng(0), n_hist=4, n_past=3)
    nominal = TimingConfig().predictor_latency
    for method in args.methods:
        folder = Path(paths.method_checkpoint(method))
        if not (folder / "manifest.json").is_file():
            cfg = BaselineConfig.load(Path("configs") / f"{method}.json")
            model = baseline_model(method).build(cfg, 0)
            folder = save_baseline(Path(tempfile.mkdtemp()) / method, model, cfg)
            print(f"{method}: no shipped checkpoint, random init of configs/{method}.json")
        ckpt = load_baseline(folder, method)
        pred = baseline_predictor(ckpt)
        if isinstance(pred, NWMCEMPredictor):
            over = {k: v for k, v in (("population", args.population),
                                      ("iterations", args.iterations)) if v is not None}
            pred.cem = dataclasses.replace(pred.cem, **over)
        for _ in range(5):
            pred.predict(ctx)
        ts = []
        for _ in range(args.n):
            t0 = time.perf_counter()
            pred.predict(ctx)
            ts.append(time.perf_counter() - t0)
        med, p90 = float(np.median(ts) * 1e3), float(np.percentile(ts, 90) * 1e3)
        line = f"{method:12s} predict median {med:7.2f} ms  p90 {p90:7.2f} ms"
        if isinstance(pred, NWMCEMPredictor):
            c = pred.cem
            line += (f"  ({c.iterations} x {c.population} rollouts of H=16; simulated latency "
                     f"max({nominal:.2f} s, measured) = {max(nominal, med / 1e3):.3f} s)")
        print(line)


if __name__ == "__main__":
    main()
