"""Cost of one controller tick's checks and of one prefix selection (CPython, this machine).

    python benchmarks/bench_executor.py [--n 5000]

Prints median and p99 in microseconds, wall clock and thread CPU time (the CPU figure leaves
out the time the process waited for a core, so it is the one to read on a shared machine),
for the checker as shipped and, interleaved in the same run, for the reference: the numpy
sweep test, the vectorised sample composition and the numpy depth points (what the checker
ran before the compiled kernels; same answers). The goal is p99 <= 50 µs per tick; each line
says met / not met. It prints the figures and asserts nothing (timings depend on the machine).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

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
    _kernels,
    prefix_validity,
    validate_prediction,
)
from wavego.executor.clearance import _compose
from wavego.executor.depth_points import DepthObstacles
from wavego.reasoner import initial_task_state
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import F64, Drive, Observation, Prediction, Proprio

GOAL_P99_US = 50.0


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


def _reference_poses(drive: Drive, first: float, queue: tuple[Drive, ...], step_s: float,
                     tail: float, dt: float, max_move: float) -> tuple[F64, F64, F64]:
    """The sample composition before the plain-float one (numpy arrays, concatenated)."""
    head = [(0.0, 0.0, 0.0)]
    _compose(head, ((drive, first),), dt, max_move, 0.1)
    rest_poses = [(0.0, 0.0, 0.0)]
    rest = (*((d, step_s) for d in queue), (queue[-1] if queue else drive, tail))
    _compose(rest_poses, rest, dt, max_move, 0.1)
    arr = np.array(rest_poses[1:], dtype=float).reshape(-1, 3)
    tx, ty, tth = arr[:, 0], arr[:, 1], arr[:, 2]
    x0, y0, th0 = head[-1]
    c, s = math.cos(th0), math.sin(th0)
    hx = np.array([p[0] for p in head])
    hy = np.array([p[1] for p in head])
    hth = np.array([p[2] for p in head])
    return (np.concatenate([hx, x0 + c * tx - s * ty]),
            np.concatenate([hy, y0 + s * tx + c * ty]),
            np.concatenate([hth, th0 + tth]))


class _ReferenceDepth(DepthObstacles):
    def _compute(self, obs: Observation):  # type: ignore[no-untyped-def]
        return self._compute_numpy(obs)


class ReferenceChecker(ClearanceChecker):
    """The checker with its pre-kernel inner loops: same answers, the old cost."""

    def __init__(self) -> None:
        cfg = ClearanceConfig()
        super().__init__(DEFAULT_ROBOT, cfg)
        self._depth = _ReferenceDepth(DEFAULT_ROBOT, cfg.depth) if cfg.depth else None

    def _sweep(self, px: F64, py: F64, drive: Drive, first: float, queue: tuple[Drive, ...],
               step_s: float, tail: float, margin: float | None = None) -> bool:
        if px.size == 0:
            return True
        cfg = self._cfg
        inflate = cfg.margin if margin is None else margin
        hl, hw = self._half_l + inflate, self._half_w + inflate
        xs, ys, th = _reference_poses(drive, first, queue, step_s, tail, cfg.sample_dt,
                                      max(inflate, 0.01))
        return not _kernels.blocked_numpy(px, py, xs, ys, np.cos(th), np.sin(th), hl, hw)


def stats(wall: list[float], cpu: list[int], goal: float | None = None) -> str:
    w, c = np.array(wall) * 1e6, np.array(cpu) / 1e3
    out = (f"wall median {np.median(w):6.1f} p99 {np.percentile(w, 99):7.1f} µs | "
           f"cpu median {np.median(c):6.1f} p99 {np.percentile(c, 99):6.1f} µs")
    if goal is not None:
        p99 = float(np.percentile(c, 99))
        out += f"  (goal cpu p99 <= {goal:.0f} µs: {'met' if p99 <= goal else 'not met'})"
    return out


def _timed(fn: Callable[[], object], wall: list[float], cpu: list[int]) -> None:
    t0, c0 = time.perf_counter(), time.thread_time_ns()
    fn()
    cpu.append(time.thread_time_ns() - c0)
    wall.append(time.perf_counter() - t0)


def _tick_loops(n: int, obs_list: list[Observation], pred: Prediction,
                checkers: dict[str, Callable[[], ClearanceChecker]]
                ) -> dict[str, list[tuple[list[float], list[int]]]]:
    """Both tick loops for every checker (a fresh one per loop: their caches are per scan),
    interleaved tick by tick so that each sees the same load."""
    task = pred.assumed_task
    queue = ((0.5, 0.0, 0.1),) * 7
    out: dict[str, list[tuple[list[float], list[int]]]] = {name: [] for name in checkers}
    for loop in (0, 1):
        made = {name: make() for name, make in checkers.items()}
        runs = {name: RuntimeChecks(c, FreshnessConfig(), ResidualConfig())
                for name, c in made.items()}
        times: dict[str, tuple[list[float], list[int]]] = {name: ([], []) for name in made}
        for i in range(n):
            if loop == 0:  # a new scan every tick, the current command only
                obs = obs_list[i % len(obs_list)]
                inp = CheckInput(drive=(0.5, 0.0, 0.1), previous=(0.5, 0.0, 0.1),
                                 hold_left=0.06, held_for=0.04, offset=3, prediction=pred)
            else:  # closer to a run: the 20 Hz LiDAR brings a new scan every 2-3 ticks of
                # 50 Hz, the check sweeps the rest of a K = 8 prefix, each command is held
                # (re-checked) for 5 ticks
                obs = obs_list[(i * 2) // 5 % len(obs_list)]
                inp = CheckInput(drive=(0.5, 0.0, 0.1), previous=(0.5, 0.0, 0.1),
                                 hold_left=0.02 * (5 - i % 5), held_for=0.02 * (i % 5),
                                 offset=3, prediction=pred, queue=queue)
            for name, checker in made.items():

                def tick(o: Observation = obs, p: CheckInput = inp,
                         c: ClearanceChecker = checker, k: RuntimeChecks = runs[name]) -> None:
                    c.emergency(o, p.drive)
                    k.run(o, p, task)

                _timed(tick, *times[name])
        for name in made:
            out[name].append(times[name])
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=5000)
    n = p.parse_args().n
    rng = np.random.default_rng(0)
    obs_list = [observation(rng, 1.0 + 0.02 * i) for i in range(60)]
    pred = prediction(obs_list[0])
    t0 = time.perf_counter()
    ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig()).swept_clear(
        obs_list[0], (0.5, 0.0, 0.1), 0.1, ((0.5, 0.0, 0.1),))
    first = time.perf_counter() - t0
    print(f"kernels: {_kernels.KERNEL} (first sweep, compiling or loading the kernel cache: "
          f"{first:.2f} s)")
    times = _tick_loops(n, obs_list, pred, {
        "shipped": lambda: ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig()),
        "reference": ReferenceChecker})
    labels = ("360 beams, new scan every tick, current command only",
              "new scan every 2-3 ticks, sweeping the rest of a K=8 prefix")
    for j, label in enumerate(labels):
        print(f"controller tick checks (estop + stale + swept clearance + task + residual), "
              f"{label}:")
        for name in ("reference", "shipped"):
            print(f"  {name:<9} {stats(*times[name][j], goal=GOAL_P99_US)}")
    risk, selector = HeuristicRiskEstimator(), RiskBudgetK(0.1)
    wall: list[float] = []
    cpu: list[int] = []
    for i in range(n // 5):
        obs = obs_list[i % len(obs_list)]

        def select(o: Observation = obs) -> None:
            r = risk.step_risk(o, pred)
            validity = prefix_validity(pred, o, DEFAULT_ROBOT, 0.34, (4, 8, 16),
                                       FreshnessConfig(), 0.02)
            selector.select(pred, r, validity)

        _timed(select, wall, cpu)
    print(f"prefix selection (heuristic r̂ + G_t(k) + RiskBudgetK), no goal: "
          f"{stats(wall, cpu)}")


if __name__ == "__main__":
    main()
