"""Batch-1 `predict` latency of the baseline predictors (what NWM + CEM's planning costs).

    python benchmarks/bench_baselines.py                       # shipped checkpoints
    python benchmarks/bench_baselines.py --methods nwm_cem --population 128 --iterations 8

Times the full ``predict`` (context -> `Prediction`) on a synthetic context, 1 thread by
default, with each shipped checkpoint (configs/<method>.json at random init when a checkpoint
folder is missing). Prints median and p90 in ms, and for NWM + CEM the rollouts per call and
the CPU time per call of the calling thread (`time.thread_time`, what the closed loop charges).

    python benchmarks/bench_baselines.py --methods nwm_cem --write

also writes that median CPU time as the checkpoint's ``latency.json``
(`wavego.baselines.latency.LatencyCharge`): the closed loop then charges
max(nominal 0.12 s, that figure) per call in every run, instead of each call's wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from wavego import paths
from wavego.baselines import BaselineConfig, baseline_model, baseline_names
from wavego.baselines.checkpoint import load_baseline, save_baseline
from wavego.baselines.factory import baseline_predictor
from wavego.baselines.latency import LatencyCharge
from wavego.baselines.nwm_cem.predictor import NWMCEMPredictor
from wavego.executor.config import TimingConfig
from wavego.predictor.synthetic import synthetic_context


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--methods", nargs="+", default=list(baseline_names()),
                   choices=baseline_names())
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--population", type=int, default=None, help="override cem.population")
    p.add_argument("--iterations", type=int, default=None, help="override cem.iterations")
    p.add_argument("--write", action="store_true",
                   help="write each shipped checkpoint's latency.json (the CPU-time median)")
    args = p.parse_args()
    load = os.getloadavg()[0]
    torch.set_num_threads(args.threads)
    ctx = synthetic_context(np.random.default_rng(0), n_hist=4, n_past=3)
    nominal = TimingConfig().predictor_latency
    for method in args.methods:
        folder = Path(paths.method_checkpoint(method))
        shipped = (folder / "manifest.json").is_file()
        if not shipped:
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
        ts, cpu = [], []
        for _ in range(args.n):
            t0, c0 = time.perf_counter(), time.thread_time()
            pred.predict(ctx)
            cpu.append(time.thread_time() - c0)
            ts.append(time.perf_counter() - t0)
        med, p90 = float(np.median(ts) * 1e3), float(np.percentile(ts, 90) * 1e3)
        cpu_med = float(np.median(cpu))
        line = (f"{method:12s} predict median {med:7.2f} ms  p90 {p90:7.2f} ms  "
                f"CPU {cpu_med * 1e3:7.2f} ms")
        if isinstance(pred, NWMCEMPredictor):
            c = pred.cem
            line += (f"  ({c.iterations} x {c.population} rollouts of H=16; charged latency "
                     f"max({nominal:.2f} s, CPU) = {max(nominal, cpu_med):.3f} s)")
        print(line)
        if args.write and shipped:
            charge = LatencyCharge(
                seconds=cpu_med, calls=args.n, threads=args.threads,
                statistic="median thread CPU time of predict (time.thread_time)",
                machine=_cpu_model(), load_avg=load,
                command=shlex.join(["python", *sys.argv]))
            print(f"  wrote {charge.write(folder)}")


if __name__ == "__main__":
    main()
