"""Geometric checks: swept-footprint clearance (LiDAR and depth), free ring, emergency stop.

Runs every controller tick: the per-scan work (hit points, their distances) is cached by the
scan's stamp and checksum (at 50 Hz ticks and a 20 Hz LiDAR, most ticks reuse the previous
scan's geometry), sweep samples are plain floats, and the samples × points test is
`wavego.executor._kernels.blocked` (a compiled loop where numba is installed, the numpy
reference otherwise; the same answers bit for bit).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from wavego.executor._kernels import blocked
from wavego.executor.config import ClearanceConfig
from wavego.executor.depth_points import DepthObstacles
from wavego.robot_spec import RobotSpec
from wavego.types import F64, Drive, Observation


@dataclass(frozen=True, eq=False)
class ScanGeometry:
    """Hit points of one scan in the body frame at capture time, and per-beam geometry."""

    key: tuple[float, int, float]  # (stamp, beams, checksum): the scan this was computed from
    ranges: F64  # (N,)
    cos: F64  # (N,)
    sin: F64  # (N,)
    extent: F64  # (N,) distance from body centre to footprint edge along each beam
    px: F64  # (P,) hit points (beams that returned, range < max)
    py: F64  # (P,)
    pr: F64  # (P,) their ranges
    gap: F64  # (N,) range minus footprint extent: free distance beyond the footprint edge


def _pose_at(drive: Drive, t: float) -> tuple[float, float, float]:
    """Pose (x, y, θ) after holding a constant body-frame twist for ``t`` seconds (plain
    floats: a handful per tick)."""
    vx, vy, wz = drive
    theta = wz * t
    if abs(wz) < 1e-6:
        return vx * t, vy * t, theta
    s, c = math.sin(theta), math.cos(theta)
    return (vx * s + vy * (c - 1.0)) / wz, (vx * (1.0 - c) + vy * s) / wz, theta


def _segment_poses(seg_drive: Drive, duration: float, dt: float, max_move: float,
                   max_turn: float) -> list[tuple[float, float, float]]:
    """Poses along one constant twist, samples at most ``dt`` s, ``max_move`` m and
    ``max_turn`` rad apart (the start pose excluded)."""
    if duration <= 0.0:
        return []
    speed, turn = math.hypot(seg_drive[0], seg_drive[1]), abs(seg_drive[2])
    n = max(1, math.ceil(duration / dt - 1e-9), math.ceil(duration * speed / max_move),
            math.ceil(duration * turn / max_turn))
    return [_pose_at(seg_drive, duration * k / n) for k in range(1, n + 1)]


def _compose(poses: list[tuple[float, float, float]], segments: tuple[tuple[Drive, float], ...],
             dt: float, max_move: float, max_turn: float) -> None:
    x0, y0, th0 = poses[-1]
    for seg_drive, duration in segments:
        c, s = math.cos(th0), math.sin(th0)
        for lx, ly, lth in _segment_poses(seg_drive, duration, dt, max_move, max_turn):
            poses.append((x0 + c * lx - s * ly, y0 + s * lx + c * ly, th0 + lth))
        x0, y0, th0 = poses[-1]


@functools.lru_cache(maxsize=64)
def _tail_poses(segments: tuple[tuple[Drive, float], ...], dt: float, max_move: float,
                max_turn: float) -> tuple[tuple[float, float, float], ...]:
    """Poses along the queued commands and the braking tail, in the frame where the queue
    starts. The same queue is swept on every tick of a command: computed once."""
    poses = [(0.0, 0.0, 0.0)]
    _compose(poses, segments, dt, max_move, max_turn)
    return tuple(poses[1:])


def _sweep_poses(drive: Drive, first: float, queue: tuple[Drive, ...], step_s: float,
                 tail: float, dt: float, max_move: float = 0.05,
                 max_turn: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, θ) samples along: ``drive`` for ``first`` s, each queued drive for ``step_s``,
    then the last drive for ``tail`` s — in the frame of the starting pose, which is sample
    0. Samples are at most ``dt`` s, ``max_move`` m and ``max_turn`` rad apart, so consecutive
    footprints overlap (the margin covers the gaps) without oversampling slow motion.

    Plain floats throughout and one array at the end: a sweep has a few dozen samples, where
    a numpy call costs more than the arithmetic (IEEE doubles either way, same operations in
    the same order, so the samples are bit for bit those of a vectorised composition)."""
    head = [(0.0, 0.0, 0.0)]
    _compose(head, ((drive, first),), dt, max_move, max_turn)
    rest = (*((d, step_s) for d in queue), (queue[-1] if queue else drive, tail))
    x0, y0, th0 = head[-1]
    c, s = math.cos(th0), math.sin(th0)
    xs, ys, th = [p[0] for p in head], [p[1] for p in head], [p[2] for p in head]
    for tx, ty, tth in _tail_poses(rest, dt, max_move, max_turn):
        xs.append(x0 + c * tx - s * ty)
        ys.append(y0 + s * tx + c * ty)
        th.append(th0 + tth)
    arr = np.array((xs, ys, th))  # (3, S)
    return arr[0], arr[1], arr[2]


class ClearanceChecker:
    """Clearance against the latest LiDAR scan and depth frame; free-ring and emergency-stop
    tests against the LiDAR scan."""

    def __init__(self, robot: RobotSpec, config: ClearanceConfig) -> None:
        self._robot = robot
        self._cfg = config
        self._half_l = robot.length / 2.0
        self._half_w = robot.width / 2.0
        self._scan: ScanGeometry | None = None
        self._scan_obs: Observation | None = None
        self._beams: tuple[int, F64, F64, F64] | None = None
        # (scan key + commands, horizon, result) of the last sweep
        self._sweep_memo: tuple[tuple[object, ...], float, bool] | None = None
        self._cone_offsets: dict[tuple[int, int], np.ndarray] = {}
        self._depth = DepthObstacles(robot, config.depth) if config.depth is not None else None

    def scan(self, obs: Observation) -> ScanGeometry:
        """Geometry of ``obs``'s scan, computed once per LiDAR stamp."""
        cached = self._scan
        if cached is not None and obs is self._scan_obs:
            return cached
        key = (obs.lidar_stamp, obs.lidar.shape[0], float(obs.lidar.sum()))
        if cached is not None and cached.key == key:
            self._scan_obs = obs
            return cached
        n = obs.lidar.shape[0]
        if self._beams is None or self._beams[0] != n:
            ang = 2.0 * np.pi * np.arange(n) / n
            c, s = np.cos(ang), np.sin(ang)
            with np.errstate(divide="ignore"):
                ext = np.minimum(self._half_l / np.abs(c), self._half_w / np.abs(s))
            self._beams = (n, c, s, ext)
        _, c, s, ext = self._beams
        ranges = obs.lidar.astype(np.float64)
        hit = ranges < obs.lidar_max_range * (1.0 - 1e-6)
        pr = ranges[hit]
        geom = ScanGeometry(key, ranges, c, s, ext, pr * c[hit], pr * s[hit], pr, ranges - ext)
        self._scan = geom
        self._scan_obs = obs
        return geom

    def swept_clear(self, obs: Observation, drive: Drive, hold: float,
                    queue: tuple[Drive, ...] = (), step_s: float = 0.1) -> bool:
        """True when the inflated footprint, swept along the pending commands, meets no new
        hit point.

        The sweep starts at the scan's capture pose (the robot has moved since: the scan's age
        is added), follows ``drive`` for its remaining ``hold`` time, then each command of
        ``queue`` (the rest of the prefix) for ``step_s``, then a reaction time and the
        braking distance v²/(2a) of the last command at constant speed. A point already inside
        the inflated footprint at the start (the robot is closer than the margin) blocks only
        a motion that pushes it deeper at some sample, so the robot can always back or slide
        away from a wall, never into it.

        Hot path (every tick): sample poses are plain floats, hit points are first cut to the
        sweep's bounding box, and only the survivors get the exact per-sample test; the
        queued part of the sweep is computed once per queue. Within one scan the age grows as
        the hold shrinks, so the horizon repeats and the last result is reused.
        """
        geom = self.scan(obs)
        depth = self._depth.points(obs) if self._depth is not None else None
        cfg = self._cfg
        last = queue[-1] if queue else drive
        tail = cfg.reaction_time + math.hypot(last[0], last[1]) / (2.0 * cfg.braking_decel)
        ages = (max(obs.t - obs.lidar_stamp, 0.0), max(obs.t - obs.rgbd_stamp, 0.0))
        horizon = max(ages) + max(hold, 0.0) + step_s * len(queue) + tail
        key = (geom.key, None if depth is None else depth.stamp, str(obs.mode), (drive, *queue))
        memo = self._sweep_memo
        # the same scans and commands: a shorter sweep of a clear one is clear, a longer
        # sweep of a blocked one is blocked
        if memo is not None and memo[0] == key and (
                (memo[2] and horizon <= memo[1] + 1e-9)
                or (not memo[2] and horizon >= memo[1] - 1e-9)):
            return memo[2]
        hold = max(hold, 0.0)
        clear = self._sweep(geom.px, geom.py, drive, ages[0] + hold, queue, step_s, tail)
        if clear and depth is not None:
            clear = self._sweep(depth.px, depth.py, drive, ages[1] + hold, queue, step_s, tail)
        self._sweep_memo = (key, horizon, clear)
        return clear

    def _sweep(self, px: F64, py: F64, drive: Drive, first: float, queue: tuple[Drive, ...],
               step_s: float, tail: float, margin: float | None = None) -> bool:
        """The exact test for one point set (body frame at its capture; ``first`` includes
        its age), with the footprint inflated by ``margin`` (default: the configured one)."""
        if px.size == 0:
            return True
        cfg = self._cfg
        inflate = cfg.margin if margin is None else margin
        hl, hw = self._half_l + inflate, self._half_w + inflate
        xs, ys, th = _sweep_poses(drive, first, queue, step_s, tail, cfg.sample_dt,
                                  max(inflate, 0.01))
        return not blocked(px, py, xs, ys, np.cos(th), np.sin(th), hl, hw)

    def move_clear(self, obs: Observation, drive: Drive, hold: float) -> bool:
        """Neither the emergency stop nor the swept check stops ``drive`` held for ``hold`` s:
        what a clearing move runs under, asked of a candidate before it is chosen."""
        return not self.emergency(obs, drive) and self.swept_clear(obs, drive, hold)

    def ring_clear(self, obs: Observation, distance: float) -> bool:
        """True when no beam returns within ``distance`` of the footprint edge."""
        geom = self.scan(obs)
        return bool((geom.gap >= distance).all())

    def emergency(self, obs: Observation, drive: Drive) -> bool:
        """True when the motion is about to run into a return.

        Independent of the interruption switch, deliberately simple. At or above the speed
        floor: a return within the stop distance in a cone around the commanded planar
        direction (range minus footprint extent below the threshold; beams are evenly
        spaced, so the cone is a contiguous, wrapping run of beam indices) — translation
        *towards* an obstacle; motion away from it passes. Below the floor (a turn in place,
        a creep): the true footprint swept over the next ``estop_horizon`` s must not push
        into a return, so a robot next to a wall can still turn free of it.
        """
        speed = math.hypot(drive[0], drive[1])
        cfg = self._cfg
        if speed < cfg.estop_speed_floor:
            if speed < 1e-6 and abs(drive[2]) < 1e-6:
                return False
            geom = self.scan(obs)
            return not self._sweep(geom.px, geom.py, drive, cfg.estop_horizon, (), 0.0, 0.0,
                                   margin=0.0)
        geom = self.scan(obs)
        n = geom.ranges.shape[0]
        step = 2.0 * math.pi / n
        centre = round(math.atan2(drive[1], drive[0]) / step)
        half = int(self._cfg.estop_half_angle / step)
        offsets = self._cone_offsets.get((n, half))
        if offsets is None:
            offsets = np.arange(-half, half + 1)
            self._cone_offsets[(n, half)] = offsets
        gap = geom.gap[(centre + offsets) % n]
        return bool(gap.min() < self._cfg.estop_distance)
