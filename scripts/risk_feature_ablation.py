"""The risk model's fit with and without the first-window features, on the same collections.

    python scripts/risk_feature_ablation.py data/risk/<predictor>-cues<hash>

Fits the hazard on ``train`` and the shipped (banded) calibration on the even ``calib``
episodes exactly as `wavego calibrate` does, once reading every feature of
`wavego.risk.model.FEATURES` and once only those before the ``*_first`` columns (the
artifact before them), and prints the prefix-level ECE and AUC at k = 4 / 8 / 16 on the odd
calib episodes (held out) and on each test-suite collection present (id, scene_ood,
dynamic_ood). In-sample figures on train are printed too: a miscalibration that shows there
is the model's form, not its data. Nothing is written. BLAS runs on one thread, as in
`scripts/make_risk.sh`, so the "all features" rows are the report's to the digit (threaded
sums move the optimiser's path by ~0.001 of ECE).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy: the report's BLAS threads

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from wavego.calibrate.fit import Dataset, evaluate, fit_all, load_dataset
from wavego.risk.calibration import KS
from wavego.risk.model import FEATURES, FIRST_WINDOW


def _columns(data: Dataset, keep: int) -> Dataset:
    """``data`` reading only its first ``keep`` feature columns."""
    return dataclasses.replace(data, x=np.ascontiguousarray(data.x[..., :keep]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("collections", type=Path, help="folder holding train/, calib/, <suite>/")
    args = p.parse_args()
    root = args.collections
    train, calib = load_dataset(root / "train", "train"), load_dataset(root / "calib", "calib")
    tests = [load_dataset(root / s, s) for s in ("id", "scene_ood", "dynamic_ood")
             if (root / s / "index.json").is_file()]
    for label, keep in (("all features", len(FEATURES)),
                        ("without *_first", len(FEATURES) - len(FIRST_WINDOW))):
        fitted = fit_all(_columns(train, keep), _columns(calib, keep))
        print(f"{label} ({keep} features), banded calibration: ECE / AUC at k = 4 / 8 / 16")
        for data in (fitted.held_out, *(_columns(t, keep) for t in tests),
                     _columns(train, keep)):
            metrics, _ = evaluate(fitted.banded, data)
            ece = " / ".join(f"{metrics[k].ece:.3f}" for k in KS)
            auc = " / ".join(f"{metrics[k].auc:.3f}" for k in KS)
            print(f"  {data.name:<12} ECE {ece}   AUC {auc}")


if __name__ == "__main__":
    main()
