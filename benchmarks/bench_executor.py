"""Cost of one controller tick's checks and of one prefix selection (CPython, this machine).

    python benchmarks/bench_executor.py

Prints median and p99 in microseconds; the goal is p99 <= 50 µs per tick. It prints the
figures and does not assert them (timings depend on the machine).
"""

from __future__ import annotations

import time

import numpy as np

from wavego.executor import (
    CheckInput,
    ClearanceChecker,
    ClearanceConfig,
    FreshnessConfig,
    HeuristicRiskEstimator,
    PredictionContext,
    ResidualConfig,
    RiskBudgetK,
    RuntimeChecks,
    prefix_validity,
    validate_prediction,
)
from wavego.reasoner import initial_task_state
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import Observation, Prediction, Proprio


def _scene_depth(size: int = 64, box_x: float = 1.5, box_top: float = 0.5) -> np.ndarray:
    """z-depth of a floor and a 0.5 m box face 1.5 m ahead over the left half of the view,
    from the default camera mount at 0.34 m body height (what a room shows the camera)."""
    cam = DEFAULT_ROBOT.camera
    f = (size / 2.0) / np.tan(np.radians(cam.hfov_deg) / 2.0)
    c = (np.arange(size) + 0.5 - size / 2.0) / f
    u, v = np.meshgrid(c, c)
    p = np.radians(cam.pitch_deg)
    ax, az = np.cos(p) - np.sin(p) * v, -np.sin(p) - np.cos(p) * v  # per metre of z-depth
    height = cam.offset[2] + 0.34
    floor = np.where(az < -1e-6, height / np.maximum(-az, 1e-6), 9.0)
    box = (box_x - cam.offset[0]) / ax
    on_box = (u < 0) & (box > 0) & (height + box * az < box_top) & (box < floor)
    return np.where(on_box, box, np.minimum(floor, 9.0)).astype(np.float32)


_DEPTH = _scene_depth()
_DEPTH.flags.writeable = False


def observation(rng: np.random.Generator, t: float) -> Observation:
    lidar = rng.uniform(0.55, 4.0, 360).astype(np.float32)  # returns within reach
    lidar.flags.writeable = False
    p = Proprio(vx=0.5, vy=0.0, wz=0.1, body_height=0.34, roll=0.0, pitch=0.0, mode=Mode.WALK,
                stamp=t)
    rgb = np.zeros((64, 64, 3), np.uint8)
    depth = _DEPTH
    rgb.flags.writeable = depth.flags.writeable = False
    return Observation(t=t, rgb=rgb, depth=depth, rgbd_stamp=t - 0.1, lidar=lidar,
                       lidar_stamp=t - 0.03 - 0.05 * (int(t * 50) % 3 == 0), lidar_max_range=8.0,
                       proprio=p)


def prediction(obs: Observation) -> Prediction:
    task = initial_task_state(None)
    ctx = PredictionContext(obs, obs.rgb, None, task, Mode.WALK)
    h = 16
    raw = {"latent": np.zeros((h, 64), np.float32), "action": np.tile([0.5, 0.0, 0.1], (h, 1)),
           "posture": np.full(h, 0.34), "mode": np.full(h, 1),
           "action_entropy": np.full(h, 0.5), "disagreement": np.full(h, 0.1)}
    out = validate_prediction(raw, ctx, 1)
    if not isinstance(out, Prediction):
        raise RuntimeError(out)
    return out


def stats(samples: list[float]) -> str:
    arr = np.array(samples) * 1e6
    return f"median {np.median(arr):7.1f} µs   p99 {np.percentile(arr, 99):7.1f} µs"


def main(n: int = 5000) -> None:
    rng = np.random.default_rng(0)
    obs_list = [observation(rng, 1.0 + 0.02 * i) for i in range(60)]
    pred = prediction(obs_list[0])
    task = pred.assumed_task
    checker = ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig())
    checks = RuntimeChecks(checker, FreshnessConfig(), ResidualConfig())
    tick_times = []
    for i in range(n):
        obs = obs_list[i % len(obs_list)]
        inp = CheckInput(drive=(0.5, 0.0, 0.1), previous=(0.5, 0.0, 0.1), hold_left=0.06,
                         held_for=0.04, offset=3, prediction=pred)
        t0 = time.perf_counter()
        checker.emergency(obs, inp.drive)
        checks.run(obs, inp, task)
        tick_times.append(time.perf_counter() - t0)
    # closer to a run: the 20 Hz LiDAR brings a new scan every 2-3 ticks of 50 Hz, the check
    # sweeps the rest of a K = 8 prefix, and each command is held (re-checked) for 5 ticks
    real_times = []
    queue = ((0.5, 0.0, 0.1),) * 7
    for i in range(n):
        obs = obs_list[(i * 2) // 5 % len(obs_list)]
        inp = CheckInput(drive=(0.5, 0.0, 0.1), previous=(0.5, 0.0, 0.1),
                         hold_left=0.02 * (5 - i % 5), held_for=0.02 * (i % 5), offset=3,
                         prediction=pred, queue=queue)
        t0 = time.perf_counter()
        checker.emergency(obs, inp.drive)
        checks.run(obs, inp, task)
        real_times.append(time.perf_counter() - t0)
    risk, selector = HeuristicRiskEstimator(), RiskBudgetK(0.1)
    sel_times = []
    for i in range(n // 5):
        obs = obs_list[i % len(obs_list)]
        t0 = time.perf_counter()
        r = risk.step_risk(obs, pred)
        validity = prefix_validity(pred, obs, DEFAULT_ROBOT, 0.34, (4, 8, 16), FreshnessConfig(),
                                   0.02)
        selector.select(pred, r, validity)
        sel_times.append(time.perf_counter() - t0)
    print(f"controller tick checks (estop + stale + swept clearance + task + residual), "
          f"360 beams, new scan every tick, current command only: {stats(tick_times)}")
    print(f"  ... new scan every 2-3 ticks, sweeping the rest of a K=8 prefix:    "
          f"{stats(real_times)}   (goal p99 <= 50 µs)")
    print(f"prefix selection (heuristic r̂ + G_t(k) + RiskBudgetK):         {stats(sel_times)}")


if __name__ == "__main__":
    main()
