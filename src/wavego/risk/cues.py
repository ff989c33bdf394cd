"""The six cues of eq:step-risk, progress toward the next node and the offset j, computed
only from what is known at t.

Inputs are the observation delivered at the replanning time t, the rollout made from it,
the task state c_t held then (its next node: route-memory setting only), and — for the
dynamic-scene cue — the LiDAR scan kept from the previous replanning time (`ScanMemory`,
strictly older). Never ground truth, never anything later than t.

Per offset j (arrays of shape (H,)):

* world-model disagreement ``disagreement[j]`` (ensemble variance of ẑ);
* action entropy ``entropy[j]``;
* obstacle proximity along the predicted motion: ``gap[j]``, the signed distance (m) from
  the robot footprint at the predicted pose after step j (two samples per step, the motion
  since the scan's capture included) to the nearest return of the current LiDAR scan
  (negative: the footprint would overlap the return); ``path[j]`` the predicted distance
  travelled;
* progress toward the route's next node: ``progress[j]``, the predicted displacement after
  step j projected on the unit vector from the robot to c_t's next node (body frame, m;
  negative: away from it), and the scalar ``node_known`` (1 when c_t names a next node at a
  distance, else 0 and ``progress`` is 0) — a plan can travel far and still not bring the
  robot nearer the goal, which the path length cannot tell;
* mode status: ``event[j]`` a posture or mode transition is pending at or before step j,
  ``mode_unc[j]`` one minus the predictor's mode confidence (0 when it gives none), and the
  scalar ``mismatch`` (the rollout assumed another mode, or a transition is running);
* scalars: ``dynamic`` (share of near returns that moved between the previous scan and this
  one after ego-motion compensation), ``dynamic_known`` (a recent previous scan existed),
  sensor ages of LiDAR and RGB-D, and the measured planar speed (h̃_t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from wavego.errors import ConfigError
from wavego.executor.prefix import first_event
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.types import F64, HORIZON, NodeRef, Observation, Prediction

# new cues go at the end: an artifact fitted on the earlier ones still reads its own columns
STEP_CUES: tuple[str, ...] = ("disagreement", "entropy", "gap", "path", "event", "mode_unc",
                              "progress")
SCALAR_CUES: tuple[str, ...] = ("mismatch", "dynamic", "dynamic_known", "lidar_age",
                                "rgbd_age", "speed", "node_known")
NODE_MIN_DISTANCE = 1e-3  # m: a next node nearer than this gives no direction


@dataclass(frozen=True)
class CueConfig:
    """Geometry and windows of the cue computation."""

    step_dt: float = 0.1  # s per predicted command
    gap_cap: float = 3.0  # m: proximity beyond this is "far"
    dynamic_range: float = 3.0  # m: returns considered for scene change
    dynamic_threshold: float = 0.15  # m a return must move to count as change
    dynamic_max_gap: float = 2.0  # s: an older previous scan is not "recent"
    height_tolerance: float = 0.02  # m: posture event threshold (the runtime's default)

    def __post_init__(self) -> None:
        for name in ("step_dt", "gap_cap", "dynamic_range", "dynamic_threshold",
                     "dynamic_max_gap", "height_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(name, value, "must be finite and positive")


@dataclass(frozen=True, eq=False)
class ScanMemory:
    """A LiDAR scan kept for the next call: its hit points in the body frame at capture,
    its capture stamp and the measured body twist then."""

    stamp: float
    px: F64
    py: F64
    twist: tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class Cues:
    """The cues at one replanning time: ``step`` (H, len(STEP_CUES)) and ``scalar``
    (len(SCALAR_CUES),), both float64."""

    step: F64
    scalar: F64

    def __post_init__(self) -> None:
        if self.step.shape != (HORIZON, len(STEP_CUES)) or self.scalar.shape != (
                len(SCALAR_CUES),):
            raise ConfigError("cues", (self.step.shape, self.scalar.shape),
                              f"must be ({HORIZON}, {len(STEP_CUES)}) and "
                              f"({len(SCALAR_CUES)},)")


def hit_points(obs: Observation) -> tuple[F64, F64]:
    """Body-frame (at capture) points of the beams that returned."""
    n = obs.lidar.shape[0]
    ranges = obs.lidar.astype(np.float64)
    hit = ranges < obs.lidar_max_range * (1.0 - 1e-6)
    ang = 2.0 * np.pi * np.flatnonzero(hit) / n
    return ranges[hit] * np.cos(ang), ranges[hit] * np.sin(ang)


def remember(obs: Observation) -> ScanMemory:
    """What the next call may use of this observation's scan."""
    px, py = hit_points(obs)
    p = obs.proprio
    return ScanMemory(obs.lidar_stamp, px, py, (p.vx, p.vy, p.wz))


def _twist_pose(twist: tuple[float, float, float], t: float) -> tuple[float, float, float]:
    vx, vy, wz = twist
    th = wz * t
    if abs(wz) < 1e-6:
        return vx * t, vy * t, th
    s, c = math.sin(th), math.cos(th)
    return (vx * s + vy * (c - 1.0)) / wz, (vx * (1.0 - c) + vy * s) / wz, th


def predicted_poses(action: F64, start: tuple[float, float, float], dt: float,
                    sub: int = 2) -> tuple[F64, F64, F64]:
    """Poses (H·sub,) along the rollout's drive commands, each held ``dt``, from ``start``."""
    x, y, th = start
    xs, ys, ts = [], [], []
    h = dt / sub
    for a in action:
        vx, vy, wz = float(a[0]), float(a[1]), float(a[2])
        for _ in range(sub):
            c, s = math.cos(th + 0.5 * wz * h), math.sin(th + 0.5 * wz * h)
            x += (vx * c - vy * s) * h
            y += (vx * s + vy * c) * h
            th += wz * h
            xs.append(x)
            ys.append(y)
            ts.append(th)
    return np.array(xs), np.array(ys), np.array(ts)


def footprint_gap(px: F64, py: F64, xs: F64, ys: F64, ths: F64, half_l: float,
                  half_w: float) -> F64:
    """(S,) signed distance from the rectangle at each pose to the nearest point."""
    if px.size == 0:
        return np.full(xs.shape, np.inf)
    c, s = np.cos(ths)[:, None], np.sin(ths)[:, None]  # (S, 1)
    dx, dy = px[None, :] - xs[:, None], py[None, :] - ys[:, None]  # (S, P)
    bx, by = np.abs(c * dx + s * dy) - half_l, np.abs(c * dy - s * dx) - half_w
    outside = np.hypot(np.maximum(bx, 0.0), np.maximum(by, 0.0))
    inside = np.minimum(np.maximum(bx, by), 0.0)
    out: F64 = (outside + inside).min(axis=1)
    return out


def scene_change(obs: Observation, previous: ScanMemory | None, cfg: CueConfig
                 ) -> tuple[float, float]:
    """(share of near returns not explained by the previous scan after ego-motion, known)."""
    if previous is None:
        return 0.0, 0.0
    dt = obs.lidar_stamp - previous.stamp
    if not 0.0 < dt <= cfg.dynamic_max_gap:
        return 0.0, 0.0
    px, py = hit_points(obs)
    near = np.hypot(px, py) <= cfg.dynamic_range
    if not bool(near.any()) or previous.px.size == 0:
        return 0.0, 1.0
    p = obs.proprio
    twist = tuple(0.5 * (a + b) for a, b in zip(previous.twist, (p.vx, p.vy, p.wz),
                                                  strict=True))
    mx, my, mth = _twist_pose((twist[0], twist[1], twist[2]), dt)  # motion since previous
    c, s = math.cos(mth), math.sin(mth)
    qx, qy = previous.px - mx, previous.py - my
    ox, oy = c * qx + s * qy, -s * qx + c * qy  # previous points in the current frame
    return float(_unexplained(px[near], py[near], ox, oy, cfg.dynamic_threshold).mean()), 1.0


_BORDER = 1e-9  # m: a k-d tree distance this close to the threshold is decided by np.hypot


def _unexplained(px: F64, py: F64, ox: F64, oy: F64, threshold: float) -> np.ndarray:
    """Whether each point (px, py) lies further than ``threshold`` from every point (ox, oy),
    distances as ``np.hypot``: the k-d tree's nearest distance decides where it is more
    than `_BORDER` from the threshold (it and np.hypot differ by an ulp or so), np.hypot
    against every point where it is not (the answer of the full (P, Q) distance matrix,
    at a fraction of its cost)."""
    dist, _ = cKDTree(np.stack([ox, oy], axis=1)).query(
        np.stack([px, py], axis=1), distance_upper_bound=threshold + 2 * _BORDER)
    out: np.ndarray = dist > threshold
    border = np.flatnonzero(np.abs(dist - threshold) <= _BORDER)
    if len(border):
        d = np.hypot(px[border][:, None] - ox[None, :], py[border][:, None] - oy[None, :])
        out[border] = d.min(axis=1) > threshold
    return out


def node_progress(xs: F64, ys: F64, start: tuple[float, float, float],
                  node: NodeRef | None) -> tuple[F64, float]:
    """(progress (S,) of the poses ``xs, ys`` from ``start`` toward ``node``, known)."""
    d = math.hypot(node.dx, node.dy) if node is not None else 0.0
    if node is None or d < NODE_MIN_DISTANCE:
        return np.zeros(xs.shape), 0.0
    out: F64 = ((xs - start[0]) * node.dx + (ys - start[1]) * node.dy) / d
    return out, 1.0


def compute_cues(obs: Observation, pred: Prediction, previous: ScanMemory | None,
                 cfg: CueConfig = CueConfig(), robot: RobotSpec = DEFAULT_ROBOT,
                 node: NodeRef | None = None) -> Cues:
    """The cues at replanning time ``obs.t`` (see the module doc); ``node``: c_t's next node
    (None in the image-goal setting)."""
    h = pred.horizon
    p = obs.proprio
    lidar_age = max(obs.t - obs.lidar_stamp, 0.0)
    start = _twist_pose((p.vx, p.vy, p.wz), lidar_age)  # motion since the scan's capture
    sub = 2
    xs, ys, ths = predicted_poses(pred.action, start, cfg.step_dt, sub)
    px, py = hit_points(obs)
    gap = footprint_gap(px, py, xs, ys, ths, robot.length / 2, robot.width / 2)
    gap = np.minimum(gap.reshape(h, sub).min(axis=1), cfg.gap_cap)
    step_len = np.hypot(pred.action[:, 0], pred.action[:, 1]) * cfg.step_dt
    event_j = first_event(pred, obs.mode, p.body_height, cfg.height_tolerance)
    event = np.zeros(h) if event_j is None else (np.arange(h) >= event_j).astype(float)
    conf = pred.extra.get("mode_confidence")
    mode_unc = np.zeros(h) if conf is None else np.clip(1.0 - np.asarray(conf), 0.0, 1.0)
    progress, known = node_progress(xs, ys, start, node)
    step = np.stack([pred.disagreement, pred.action_entropy, gap, np.cumsum(step_len),
                     event, mode_unc, progress.reshape(h, sub)[:, -1]], axis=1)
    mismatch = float(pred.assumed_mode != obs.mode or p.transition_active)
    dynamic, dyn_known = scene_change(obs, previous, cfg)
    scalar = np.array([mismatch, dynamic, dyn_known, lidar_age,
                       max(obs.t - obs.rgbd_stamp, 0.0), p.planar_speed, known])
    return Cues(step.astype(np.float64), scalar)


class CueTracker:
    """Computes the cues at each call and keeps scans for the next one (one episode).

    The dynamic-scene cue compares with the latest scan seen at an earlier call whose
    capture is strictly older than the current one (two calls on the same scan compare
    both with the scan before it)."""

    def __init__(self, cfg: CueConfig = CueConfig(), robot: RobotSpec = DEFAULT_ROBOT) -> None:
        self.cfg = cfg
        self.robot = robot
        self._prev: ScanMemory | None = None
        self._last: ScanMemory | None = None

    def __call__(self, obs: Observation, pred: Prediction,
                 node: NodeRef | None = None) -> Cues:
        last = self._last
        if last is not None and last.stamp < obs.lidar_stamp:
            self._prev = last
        elif last is not None and last.stamp > obs.lidar_stamp:  # time went back: new run
            self._prev = None
        cues = compute_cues(obs, pred, self._prev, self.cfg, self.robot, node)
        self._last = remember(obs)
        return cues
