"""The evaluator's ground truth: tallies the agent never sees, and the true-obstacle query.

Everything here is computed from the simulator's privileged state. Metrics follow the paper's
§Navigation metrics: success needs done declared inside the goal region with the terminal mode
satisfied before the timeout; SPL is eq:spl; each continuous unintended contact counts once
until separation (the floor is excluded by construction: nothing collides with it).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from wavego.robot_spec import Mode
from wavego.sim.scene import SceneGrid

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class ContactEvent:
    t: float
    robot_part: str  # "torso" or "feet"
    other: str  # MuJoCo geom name of what was hit
    kind: str  # scene element kind, or "mover"


@dataclass
class Tally:
    """Mutable counters the world updates as it steps. Read through `EpisodeMetrics`."""

    path_length: float = 0.0
    collisions: int = 0
    contact_events: list[ContactEvent] = field(default_factory=list)
    head_strikes: int = 0
    transitions_dispatched: int = 0
    transitions_completed: int = 0
    transitions_failed: int = 0  # dispatched, then failed its preconditions (or head strike)
    transitions_refused: int = 0  # not an edge of the graph (controller refused)
    transitions_rejected: int = 0  # rejected by an agent's gate before dispatch (reported)
    ttl_expiries: int = 0
    done_t: float | None = None
    done_dist: float | None = None
    done_mode: Mode | None = None
    deadlock: bool = False


@dataclass(frozen=True)
class EpisodeMetrics:
    """One finished episode, as the evaluator scores it."""

    success: bool
    spl: float
    path_length: float
    l_star: float
    collisions: int
    completion_time: float
    timed_out: bool
    deadlock: bool
    head_strikes: int
    transitions_dispatched: int
    transitions_failed: int
    transitions_rejected: int
    final_goal_distance: float

    def as_dict(self) -> dict[str, float | int | bool]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def spl_term(success: bool, l_star: float, length: float) -> float:
    """One episode's term of eq:spl: S · l* / max(l*, l)."""
    if not success:
        return 0.0
    return l_star / max(l_star, length)


@functools.lru_cache(maxsize=16)
def footprint_points(length: float, width: float, spacing: float = 0.08) -> np.ndarray:
    """Sample points (M, 2) on and inside the robot rectangle, in the body frame (cached and
    read-only: the evaluator builds an oracle for every reaction check)."""
    nx = max(2, math.ceil(length / spacing) + 1)
    ny = max(2, math.ceil(width / spacing) + 1)
    gx, gy = np.meshgrid(np.linspace(-length / 2, length / 2, nx),
                         np.linspace(-width / 2, width / 2, ny))
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    pts.setflags(write=False)
    return pts


def integrate_drive(pose: Pose, drive: Sequence[float], duration: float,
                    dt: float = 0.05) -> list[Pose]:
    """Poses along a body-frame velocity command held for ``duration`` (exact per sub-step)."""
    x, y, yaw = pose
    vx, vy, wz = float(drive[0]), float(drive[1]), float(drive[2])
    out = []
    n = max(1, math.ceil(duration / dt - 1e-9))
    h = duration / n
    for _ in range(n):
        c, s = math.cos(yaw + 0.5 * wz * h), math.sin(yaw + 0.5 * wz * h)
        x += (vx * c - vy * s) * h
        y += (vx * s + vy * c) * h
        yaw += wz * h
        out.append((x, y, yaw))
    return out


class ObstacleOracle:
    """Does a swept footprint meet a true obstacle? The evaluator's judge of invalidation."""

    def __init__(self, grid: SceneGrid, mode_blocked: Callable[[Mode], np.ndarray],
                 movers: Sequence[tuple[float, Callable[[float], tuple[float, float]]]],
                 length: float, width: float) -> None:
        self.grid = grid
        self._mode_blocked = mode_blocked
        self._movers = list(movers)  # (radius, position_at)
        self._pts = footprint_points(length, width)

    def pose_hits(self, pose: Pose, mode: Mode, t: float) -> bool:
        """True when the robot footprint at ``pose`` overlaps a true obstacle at time ``t``."""
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        px = x + self._pts[:, 0] * c - self._pts[:, 1] * s
        py = y + self._pts[:, 0] * s + self._pts[:, 1] * c
        g = self.grid
        ny, nx = g.shape
        ix = np.floor((px - g.origin[0]) / g.res).astype(np.int64)
        iy = np.floor((py - g.origin[1]) / g.res).astype(np.int64)
        outside = (ix < 0) | (iy < 0) | (ix >= nx) | (iy >= ny)
        if outside.any():
            return True
        if self._mode_blocked(mode)[iy, ix].any():
            return True
        for radius, position_at in self._movers:
            mx, my = position_at(t)
            if np.min((px - mx) ** 2 + (py - my) ** 2) < radius**2:
                return True
        return False

    def poses_hit(self, poses: Sequence[Pose], mode: Mode, times: Sequence[float]) -> int | None:
        """Index of the first of ``poses`` (at ``times``) whose footprint meets a true obstacle.

        The same test as `pose_hits`, done for all poses in one array operation (the same
        floating-point operations per point, so the answer is identical)."""
        if not poses:
            return None
        arr = np.asarray(poses, dtype=float)
        c = np.asarray([math.cos(p[2]) for p in poses])[:, None]  # math, as pose_hits does
        s = np.asarray([math.sin(p[2]) for p in poses])[:, None]
        fx, fy = self._pts[None, :, 0], self._pts[None, :, 1]
        px = arr[:, 0:1] + fx * c - fy * s
        py = arr[:, 1:2] + fx * s + fy * c
        g = self.grid
        ny, nx = g.shape
        ix = np.floor((px - g.origin[0]) / g.res).astype(np.int64)
        iy = np.floor((py - g.origin[1]) / g.res).astype(np.int64)
        outside = (ix < 0) | (iy < 0) | (ix >= nx) | (iy >= ny)
        blocked = self._mode_blocked(mode)[np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)]
        hit = (outside | blocked).any(axis=1)
        for radius, position_at in self._movers:
            centre = np.asarray([position_at(t) for t in times], dtype=float)
            d2 = (px - centre[:, 0:1]) ** 2 + (py - centre[:, 1:2]) ** 2
            hit |= d2.min(axis=1) < radius**2
        first = np.flatnonzero(hit)
        return int(first[0]) if first.size else None

    def first_hit(self, pose: Pose, mode: Mode, t0: float, drives: Sequence[Sequence[float]],
                  step_s: float) -> int | None:
        """Index of the first queued command whose swept footprint meets a true obstacle."""
        return self.first_hit_timed(pose, mode, t0, [(d, step_s) for d in drives])

    def first_hit_timed(self, pose: Pose, mode: Mode, t0: float,
                        drives: Sequence[tuple[Sequence[float], float]]) -> int | None:
        """`first_hit` for commands held for their own durations: (drive, seconds) pairs."""
        poses: list[Pose] = []
        times: list[float] = []
        owner: list[int] = []
        current, t = pose, t0
        for i, (drive, seconds) in enumerate(drives):
            swept = integrate_drive(current, drive, seconds)
            h = seconds / len(swept)
            poses += swept
            times += [t + (k + 1) * h for k in range(len(swept))]
            owner += [i] * len(swept)
            current = swept[-1]
            t += seconds
        k = self.poses_hit(poses, mode, times)
        return None if k is None else owner[k]
