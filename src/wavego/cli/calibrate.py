"""`wavego calibrate`: fit, calibrate and report the conditional-risk model.

    wavego calibrate --train data/risk/train --calib data/risk/calib --out checkpoints/risk
    wavego calibrate --train T --calib C --test data/risk/id --sweep-episodes 10 --out DIR

Writes DIR/risk.json + manifest.json (the artifact `wavego run --selector risk` uses when it
was calibrated for the run's predictor), DIR/calibration.md and its reliability PNGs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego import paths
from wavego.errors import WaveGoError


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego calibrate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--train", type=Path, required=True, help="risk collection of train")
    p.add_argument("--calib", type=Path, required=True, help="risk collection of calib")
    p.add_argument("--test", type=Path, action="append", default=[],
                   help="a test-suite risk collection (repeatable): bound vs observed rate")
    p.add_argument("--out", type=Path, default=Path(paths.RISK))
    p.add_argument("--alpha", type=float, default=0.1, help="bound on the prefix failure rate")
    p.add_argument("--epsilon", type=float, default=0.1, help="1 - confidence of the bound")
    p.add_argument("--sweep-episodes", type=int, default=10,
                   help="calib episodes per threshold value in the closed-loop sweeps (0: none)")
    p.add_argument("--theta-sweep-episodes", type=int, default=None,
                   help="calib episodes per θ value of the EntropyK / UncertaintyK sweeps "
                        "(default: --sweep-episodes)")
    p.add_argument("--workers", type=int, default=1, help="processes for the sweep")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(list(argv))
    from wavego.calibrate.pipeline import CalibrateConfig, calibrate

    cmd = "wavego calibrate " + " ".join(argv)
    try:
        out = calibrate(CalibrateConfig(a.train, a.calib, a.out, tuple(a.test), a.alpha,
                                        a.epsilon, a.sweep_episodes, a.workers,
                                        theta_sweep_episodes=a.theta_sweep_episodes,
                                        commands=(cmd,)), progress=not a.no_progress)
    except WaveGoError as exc:
        print(f"wavego calibrate: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}/risk.json, {out}/manifest.json and {out}/calibration.md")
    return 0
