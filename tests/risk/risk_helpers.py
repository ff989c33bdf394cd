"""Small builders for the risk tests: observations, rollouts and synthetic hazard data."""

from __future__ import annotations

import math

import numpy as np

from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import HORIZON, Observation, Prediction, Proprio, Subgoal, TaskState

N_BEAMS = 360
MAX_RANGE = 8.0
TASK = TaskState(progress=0.0, evidence=0.0, subgoal=Subgoal.EXPLORE, confidence=0.5)


def ring_scan(discs: list[tuple[float, float, float]], n: int = N_BEAMS) -> np.ndarray:
    """Ranges (n,) from the body centre to circular obstacles (x, y, r), else max range."""
    out = np.full(n, MAX_RANGE, np.float32)
    for i in range(n):
        a = 2 * math.pi * i / n
        dx, dy = math.cos(a), math.sin(a)
        for x, y, r in discs:
            b = x * dx + y * dy
            c = x * x + y * y - r * r
            disc = b * b - c
            if disc >= 0 and b - math.sqrt(disc) > 0:
                out[i] = min(out[i], b - math.sqrt(disc))
    return out


def observation(t: float, scan: np.ndarray, vx: float = 0.0, lidar_age: float = 0.03,
                mode: Mode = Mode.WHEEL) -> Observation:
    height = DEFAULT_ROBOT.limits[mode].nominal_height
    prop = Proprio(vx=vx, vy=0.0, wz=0.0, body_height=height, roll=0.0, pitch=0.0, mode=mode,
                   stamp=t)
    return Observation(t=t, rgb=np.zeros((8, 8, 3), np.uint8), depth=np.ones((8, 8), np.float32),
                       rgbd_stamp=max(t - 0.05, 0.0), lidar=scan,
                       lidar_stamp=max(t - lidar_age, 0.0), lidar_max_range=MAX_RANGE,
                       proprio=prop)


def prediction(t: float, vx: float = 0.5, entropy: float = 1.0, disagreement: float = 0.01,
               mode: Mode = Mode.WHEEL) -> Prediction:
    height = DEFAULT_ROBOT.limits[mode].nominal_height
    action = np.zeros((HORIZON, 3))
    action[:, 0] = vx
    return Prediction(latent=np.zeros((HORIZON, 4), np.float32), action=action,
                      posture=np.full(HORIZON, height), mode=(mode,) * HORIZON,
                      action_entropy=np.full(HORIZON, entropy),
                      disagreement=np.full(HORIZON, disagreement), stamp=t, assumed_mode=mode,
                      assumed_task=TASK)


def synthetic_hazard(n: int, rng: np.random.Generator, w: np.ndarray, base: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Records with features x (n, H, F) and a known hazard σ(x·w + base_j); returns x, the
    true hazard (n, H), the first failure j (0: none) and the observed offsets (all H)."""
    f = len(w)
    per = rng.normal(size=(n, 1, f))
    drift = rng.normal(scale=0.3, size=(n, HORIZON, f))
    x = per + np.cumsum(drift, axis=1) / np.sqrt(np.arange(1, HORIZON + 1))[None, :, None]
    z = x @ w + base[None, :]
    hazard = 1.0 / (1.0 + np.exp(-z))
    fail = rng.random((n, HORIZON)) < hazard
    fail_j = np.where(fail.any(axis=1), fail.argmax(axis=1) + 1, 0)
    return x, hazard, fail_j, np.full(n, HORIZON)
