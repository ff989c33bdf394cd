"""Cost of the calibrated risk estimator per replanning time (cues + hazard), and of fitting.

    python benchmarks/bench_risk.py                  # the shipped artifact, else a random one

Times `CalibratedRiskEstimator.step_risk` on a synthetic observation (360 beams, a cluttered
ring of returns) and rollout, and `fit_hazard` on 50k synthetic person-period rows. Prints
median and p90 in ms.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from wavego.risk.artifact import (
    CalibratedRiskEstimator,
    RiskArtifact,
    load_risk_artifact,
)
from wavego.risk.cues import CueConfig
from wavego.risk.labels import FailureConfig
from wavego.risk.model import FEATURES, HazardModel, fit_hazard
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import HORIZON, Observation, Prediction, Proprio, Subgoal, TaskState


def _inputs(rng: np.random.Generator, t: float) -> tuple[Observation, Prediction]:
    h = DEFAULT_ROBOT.limits[Mode.WHEEL].nominal_height
    scan = rng.uniform(0.5, 8.0, 360).astype(np.float32)
    scan[rng.random(360) < 0.3] = 8.0
    prop = Proprio(vx=0.4, vy=0.0, wz=0.1, body_height=h, roll=0.0, pitch=0.0, mode=Mode.WHEEL,
                   stamp=t)
    obs = Observation(t=t, rgb=np.zeros((64, 64, 3), np.uint8),
                      depth=np.ones((64, 64), np.float32), rgbd_stamp=t - 0.05, lidar=scan,
                      lidar_stamp=t - 0.03, lidar_max_range=8.0, proprio=prop)
    act = np.tile([0.6, 0.0, 0.2], (HORIZON, 1)) + rng.normal(scale=0.05, size=(HORIZON, 3))
    act[:, 1] = 0.0
    task = TaskState(progress=0.0, evidence=0.0, subgoal=Subgoal.EXPLORE, confidence=0.5)
    pred = Prediction(latent=np.zeros((HORIZON, 32), np.float32), action=act,
                      posture=np.full(HORIZON, h), mode=(Mode.WHEEL,) * HORIZON,
                      action_entropy=np.full(HORIZON, 4.0),
                      disagreement=np.full(HORIZON, 1e-3), stamp=t, assumed_mode=Mode.WHEEL,
                      assumed_task=task)
    return obs, pred


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--artifact", type=Path, default=Path("checkpoints/risk"))
    p.add_argument("--calls", type=int, default=300)
    a = p.parse_args()
    rng = np.random.default_rng(0)
    if (a.artifact / "manifest.json").is_file():
        art = load_risk_artifact(a.artifact)
        label = str(a.artifact)
    else:
        f = len(FEATURES)
        art = RiskArtifact(HazardModel(np.full(HORIZON, -4.0), rng.normal(size=f),
                                       np.zeros(f), np.ones(f)), CueConfig(), FailureConfig(),
                           "0" * 64, {"delta": 0.1, "entropy_threshold": 1.0,
                                      "uncertainty_threshold": 0.1})
        label = "random model"
    est = CalibratedRiskEstimator(art)
    times = []
    for i in range(a.calls):
        obs, pred = _inputs(rng, 0.2 * (i + 1))
        t0 = time.perf_counter()
        est.step_risk(obs, pred)
        times.append(time.perf_counter() - t0)
    ms = 1e3 * np.array(times)
    print(f"step_risk ({label}): median {np.median(ms):.2f} ms, p90 "
          f"{np.quantile(ms, 0.9):.2f} ms over {a.calls} calls")
    n, fdim = 50_000, len(FEATURES)
    x = rng.normal(size=(n, fdim))
    off = rng.integers(0, HORIZON, n)
    y = (rng.random(n) < 1 / (1 + np.exp(-(x[:, 0] - 3.0)))).astype(float)
    t0 = time.perf_counter()
    fit_hazard(x, y, off)
    print(f"fit_hazard: {n} rows x {fdim} features in {1e3 * (time.perf_counter() - t0):.0f} ms"
          f" ({math.ceil(n / HORIZON)} records x {HORIZON} offsets)")


if __name__ == "__main__":
    main()
