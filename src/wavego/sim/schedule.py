"""Moving obstacles on scheduled, seeded paths (MuJoCo mocap bodies in the world).

A mover is a vertical cylinder that follows a polyline at constant speed, after waiting at its
first waypoint until ``start_time``; it either ping-pongs along the polyline or loops around it
(closing the polygon). Its position is a pure function of time, so every method in a paired
comparison meets exactly the same obstacles, and the evaluator can ask where a mover *will* be.

The generators draw movers for an episode and reject any that would make it unfair or
unsolvable: a mover never passes through walls, clutter, barriers or step slabs; its whole path
keeps clear of the start and goal poses (so it never sits on the robot at t=0 nor parks on the
goal); movers do not run into each other; and each mover leaves the part of the reference path
it conflicts with for long enough that a robot that waits beside it can always pass.
"""

from __future__ import annotations

import bisect
import colorsys
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy import ndimage

from wavego.errors import ConfigError, InvalidValue
from wavego.robot_spec import DEFAULT_ROBOT, Mode, RobotSpec
from wavego.sim.planner import DEFAULT_PLANNER, ReferencePath, line_of_sight
from wavego.sim.scene import Door, Scene, SceneGrid

Point = tuple[float, float]


@dataclass(frozen=True)
class MovingObstacle:
    """A cylinder (``radius``, ``height`` in m) moving along ``waypoints`` at ``speed`` m/s."""

    radius: float
    height: float
    rgba: tuple[float, float, float, float]
    waypoints: tuple[Point, ...]
    speed: float
    start_time: float = 0.0
    ping_pong: bool = True  # False: loop, returning from the last waypoint to the first

    def __post_init__(self) -> None:
        for name in ("radius", "height", "speed"):
            v = getattr(self, name)
            if not (isinstance(v, float | int) and math.isfinite(v) and v > 0):
                raise InvalidValue(name, v, "must be a positive finite number")
        if not (math.isfinite(self.start_time) and self.start_time >= 0):
            raise InvalidValue("start_time", self.start_time, "must be finite and >= 0")
        if len(self.rgba) != 4 or not all(0.0 <= c <= 1.0 for c in self.rgba):
            raise InvalidValue("rgba", self.rgba, "need 4 components in [0, 1]")
        if len(self.waypoints) < 2:
            raise InvalidValue("waypoints", self.waypoints, "need at least 2 waypoints")
        for p in self.waypoints:
            if len(p) != 2 or not all(math.isfinite(c) for c in p):
                raise InvalidValue("waypoints", p, "each waypoint is a finite (x, y)")
        if self._cum[-1] <= 1e-6:
            raise InvalidValue("waypoints", self.waypoints, "the path has zero length")

    @cached_property
    def polyline(self) -> np.ndarray:
        """(K, 2) the points actually traversed once: closed for a loop."""
        pts = np.asarray(self.waypoints, dtype=float)
        return pts if self.ping_pong else np.vstack([pts, pts[:1]])

    @cached_property
    def _cum(self) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self.polyline, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def path_length(self) -> float:
        """Length of one traversal of the polyline (closed for a loop)."""
        return float(self._cum[-1])

    @property
    def period(self) -> float:
        """Seconds until the motion repeats (after ``start_time``)."""
        return (2.0 if self.ping_pong else 1.0) * self.path_length / self.speed

    def _arc(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc position along the polyline and the direction sign (+1 out, -1 back)."""
        s = self.speed * np.maximum(t - self.start_time, 0.0)
        length = self.path_length
        if not self.ping_pong:
            return np.mod(s, length), np.ones_like(s)
        u = np.mod(s, 2.0 * length)
        back = u > length
        return np.where(back, 2.0 * length - u, u), np.where(back, -1.0, 1.0)

    def _segment(self, arc: np.ndarray) -> np.ndarray:
        """Index of the polyline segment holding each arc position."""
        return np.clip(np.searchsorted(self._cum, arc, side="right") - 1, 0, len(self._cum) - 2)

    def positions(self, t: np.ndarray | Sequence[float] | float) -> np.ndarray:
        """Positions at times ``t``: shape ``t.shape + (2,)``."""
        tt = np.asarray(t, dtype=float)
        arc, _ = self._arc(tt)
        pts, cum = self.polyline, self._cum
        i = self._segment(arc)
        seg = cum[i + 1] - cum[i]
        frac = np.where(seg > 0, (arc - cum[i]) / np.where(seg > 0, seg, 1.0), 0.0)
        return np.asarray(pts[i] + frac[..., None] * (pts[i + 1] - pts[i]))

    def velocities(self, t: np.ndarray | Sequence[float] | float) -> np.ndarray:
        """Planar velocities at times ``t`` (zero while waiting): shape ``t.shape + (2,)``."""
        tt = np.asarray(t, dtype=float)
        arc, sign = self._arc(tt)
        pts = self.polyline
        i = self._segment(arc)
        d = pts[i + 1] - pts[i]
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        unit = d / np.where(n > 0, n, 1.0)
        moving = (tt >= self.start_time)[..., None]
        return np.asarray(np.where(moving, unit * (self.speed * sign)[..., None], 0.0))

    @cached_property
    def _scalar_path(self) -> tuple[tuple[float, ...], tuple[tuple[float, float], ...]]:
        pts = tuple((float(x), float(y)) for x, y in self.polyline)
        return tuple(float(c) for c in self._cum), pts

    def _scalar_arc(self, t: float) -> tuple[float, float, int]:
        """`_arc` and `_segment` for one time in plain floats: (arc position, direction
        sign, segment index)."""
        cum = self._scalar_path[0]
        s = self.speed * max(t - self.start_time, 0.0)
        length = cum[-1]
        sign = 1.0
        if self.ping_pong:
            u = s % (2.0 * length)
            back = u > length
            arc, sign = (2.0 * length - u, -1.0) if back else (u, 1.0)
        else:
            arc = s % length
        return arc, sign, min(max(bisect.bisect_right(cum, arc) - 1, 0), len(cum) - 2)

    def position_at(self, t: float) -> tuple[float, float]:
        """Scalar `positions`: the world calls it for every mover on every controller tick,
        so it avoids numpy's per-call overhead (same arithmetic, plain floats)."""
        cum, pts = self._scalar_path
        arc, _, i = self._scalar_arc(t)
        seg = cum[i + 1] - cum[i]
        frac = (arc - cum[i]) / seg if seg > 0 else 0.0
        (x0, y0), (x1, y1) = pts[i], pts[i + 1]
        return (x0 + frac * (x1 - x0), y0 + frac * (y1 - y0))

    def velocity_at(self, t: float) -> tuple[float, float]:
        """Scalar `velocities` (the yielding rule asks for it every tick): the same
        arithmetic in plain floats, bit for bit (tests/sim/test_schedule.py)."""
        if not t >= self.start_time:
            return (0.0, 0.0)
        _, sign, i = self._scalar_arc(t)
        (x0, y0), (x1, y1) = self._scalar_path[1][i], self._scalar_path[1][i + 1]
        dx, dy = x1 - x0, y1 - y0
        n = math.sqrt(dx * dx + dy * dy)
        n = n if n > 0 else 1.0
        rate = self.speed * sign
        return ((dx / n) * rate, (dy / n) * rate)

    def to_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "height": self.height, "rgba": list(self.rgba),
                "waypoints": [list(p) for p in self.waypoints], "speed": self.speed,
                "start_time": self.start_time, "ping_pong": self.ping_pong}


# --------------------------------------------------------------------------- admissibility


@dataclass(frozen=True)
class ScheduleConfig:
    """Rules and ranges of the generators. Distances in metres, speeds in m/s."""

    id_count: tuple[int, int] = (0, 2)
    id_speed: tuple[float, float] = (0.3, 0.6)
    ood_count: tuple[int, int] = (3, 5)
    ood_speed: tuple[float, float] = (0.7, 1.2)
    radius: tuple[float, float] = (0.18, 0.28)
    height: tuple[float, float] = (0.9, 1.7)
    robot_half_length: float = 0.35
    margin: float = 0.10  # extra gap in every clearance rule
    keep_out: float = 0.25  # extra gap kept around the start and goal poses
    wall_margin: float = 0.05  # mover surface to walls / clutter / zones
    pass_speed_fraction: float = 0.6  # robot speed assumed when passing: fraction of mode max
    horizon_s: float = 120.0  # mover–mover separation is checked over this long
    tries: int = 30

    def __post_init__(self) -> None:
        for name in ("id_count", "ood_count", "id_speed", "ood_speed", "radius", "height"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ConfigError(name, (lo, hi), "need 0 <= min <= max")
        if not (0 < self.pass_speed_fraction <= 1 and self.horizon_s > 0 and self.tries > 0):
            raise ConfigError("pass_speed_fraction/horizon_s/tries",
                              (self.pass_speed_fraction, self.horizon_s, self.tries),
                              "need 0 < fraction <= 1, horizon > 0, tries > 0")


DEFAULT_SCHEDULE = ScheduleConfig()


@dataclass
class _Context:
    """Everything the admissibility rules need, derived once per episode."""

    grid: SceneGrid
    scene: Scene
    ref: ReferencePath
    config: ScheduleConfig
    robot: RobotSpec
    horizon_s: float
    obstacle_dist: np.ndarray = field(init=False)  # m to anything a mover may not touch
    ref_pts: np.ndarray = field(init=False)  # ref path resampled every 5 cm
    ref_s: np.ndarray = field(init=False)
    ref_modes: list[Mode] = field(init=False)

    def __post_init__(self) -> None:
        g = self.grid
        hard = g.blocked | g.barrier | g.step
        self.obstacle_dist = np.asarray(ndimage.distance_transform_edt(~hard)) * g.res
        self.ref_pts, self.ref_s, self.ref_modes = _resample(self.ref, 0.05)

    def conflict(self, radius: float) -> float:
        """Centre distance below which a mover may touch the robot, whatever its heading."""
        return radius + self.config.robot_half_length + self.config.margin

    def free_mask(self, radius: float) -> np.ndarray:
        return np.asarray(self.obstacle_dist >= radius + self.config.wall_margin)


def _resample(ref: ReferencePath, step: float) -> tuple[np.ndarray, np.ndarray, list[Mode]]:
    """The dense (grid, clearance-biased) path, resampled every ``step`` m: that is what a
    tracking controller drives, and it strays from the taut waypoints by up to a few dm."""
    pts: list[np.ndarray] = []
    modes: list[Mode] = []
    wp = ref.dense
    for i in range(len(wp) - 1):
        n = max(1, math.ceil(np.linalg.norm(wp[i + 1] - wp[i]) / step))
        u = np.arange(n)[:, None] / n
        pts.append(wp[i] + u * (wp[i + 1] - wp[i]))
        modes += [ref.dense_modes[i]] * n
    pts.append(wp[-1:])
    modes.append(ref.dense_modes[-1])
    p = np.concatenate(pts, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return p, s, modes


def _seg_dist(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(P,) distance from each point to the polyline ``poly`` (K, 2); K = 1 is a point."""
    if len(poly) == 1:
        return np.asarray(np.linalg.norm(points - poly[0], axis=1))
    a, b = poly[:-1], poly[1:]  # (S, 2)
    d = b - a
    dd = np.maximum((d * d).sum(axis=1), 1e-12)
    rel = points[:, None, :] - a[None]  # (P, S, 2)
    u = np.clip((rel * d[None]).sum(axis=2) / dd[None], 0.0, 1.0)
    close = a[None] + u[..., None] * d[None]
    return np.asarray(np.linalg.norm(points[:, None, :] - close, axis=2).min(axis=1))


def _longest_true_run(flags: np.ndarray) -> int:
    """Longest circular run of True (the motion is periodic)."""
    if flags.all():
        return len(flags)
    if not flags.any():
        return 0
    k = int(np.argmin(flags))  # rotate so the sequence starts on a False
    f = np.roll(flags, -k)
    best = run = 0
    for v in f:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def _zone(ctx: _Context, mover: MovingObstacle) -> tuple[float, float] | None:
    """Arc interval of the reference path where this mover's path may touch the robot."""
    near = _seg_dist(ctx.ref_pts, mover.polyline) < ctx.conflict(mover.radius)
    if not near.any():
        return None
    idx = np.flatnonzero(near)
    return (float(ctx.ref_s[idx[0]]), float(ctx.ref_s[idx[-1]]))


def _passable(ctx: _Context, mover: MovingObstacle, zone: tuple[float, float]) -> bool:
    """A robot waiting just before ``zone`` gets a window long enough to drive through it."""
    s0, s1 = zone
    sel = (ctx.ref_s >= s0) & (ctx.ref_s <= s1)
    slowest = min(ctx.robot.limits[m].vx[1] for m, k in zip(ctx.ref_modes, sel, strict=True) if k)
    need = (s1 - s0 + 2 * ctx.config.margin) / (ctx.config.pass_speed_fraction * slowest) + 0.5
    dt = 0.05
    t = mover.start_time + np.arange(0.0, mover.period, dt)
    clear = _seg_dist(mover.positions(t), ctx.ref_pts[sel]) >= ctx.conflict(mover.radius)
    return _longest_true_run(clear) * dt >= need


@dataclass(frozen=True)
class _Verdict:
    ok: bool
    zone: tuple[float, float] | None = None  # arc interval of the path it conflicts with


def _admissible(ctx: _Context, mover: MovingObstacle, placed: list[MovingObstacle],
                zones: list[tuple[float, float]]) -> _Verdict:
    """Whether ``mover`` keeps every rule of the module docstring, given those ``placed``."""
    mask = ctx.free_mask(mover.radius)
    poly = mover.polyline
    for a, b in itertools.pairwise(poly):
        if not line_of_sight(ctx.grid, mask, (a[0], a[1]), (b[0], b[1])):
            return _Verdict(False)
    ends = np.array([ctx.ref.waypoints[0], ctx.ref.waypoints[-1]])
    if _seg_dist(ends, poly).min() < ctx.conflict(mover.radius) + ctx.config.keep_out:
        return _Verdict(False)
    t = np.arange(0.0, ctx.horizon_s, 0.1)
    here = mover.positions(t)
    for other in placed:
        gap = np.linalg.norm(here - other.positions(t), axis=1).min()
        if gap < mover.radius + other.radius + ctx.config.margin:
            return _Verdict(False)
    zone = _zone(ctx, mover)
    if zone is None:
        return _Verdict(True)
    if not _passable(ctx, mover, zone):
        return _Verdict(False)
    gap = 2 * ctx.config.margin
    if any(zone[0] - gap < z[1] and z[0] < zone[1] + gap for z in zones):
        return _Verdict(False)  # overlapping zones: no safe place to wait between two movers
    return _Verdict(True, zone)


# --------------------------------------------------------------------------- candidates


def _rgba(rng: np.random.Generator) -> tuple[float, float, float, float]:
    r, g, b = colorsys.hsv_to_rgb(float(rng.uniform()), 0.55, float(rng.uniform(0.45, 0.8)))
    return (round(r, 4), round(g, 4), round(b, 4), 1.0)


def _r(x: float) -> float:
    return round(float(x), 4)


def _mover(rng: np.random.Generator, ctx: _Context, pts: Sequence[Point], speed: float,
           start_time: float, radius: float, ping_pong: bool = True) -> MovingObstacle:
    return MovingObstacle(
        radius=_r(radius), height=_r(rng.uniform(*ctx.config.height)), rgba=_rgba(rng),
        waypoints=tuple((_r(x), _r(y)) for x, y in pts), speed=_r(speed),
        start_time=_r(start_time), ping_pong=ping_pong)


def _room_weights(ctx: _Context) -> np.ndarray:
    """Rooms the reference path visits are three times as likely to hold a mover."""
    w = np.ones(len(ctx.scene.rooms))
    for k, room in enumerate(ctx.scene.rooms):
        if any(room.contains(float(x), float(y)) for x, y in ctx.ref_pts[::10]):
            w[k] = 3.0
    return np.asarray(w / w.sum())


def _pacer(rng: np.random.Generator, ctx: _Context, speed: tuple[float, float],
           min_len: float) -> MovingObstacle | None:
    """A mover pacing inside one room: out and back along a free line, or a loop over three
    points (whose closing legs the admissibility check still has to clear)."""
    room = ctx.scene.rooms[int(rng.choice(len(ctx.scene.rooms), p=_room_weights(ctx)))]
    radius = float(rng.uniform(*ctx.config.radius))
    mask = ctx.free_mask(radius)
    g = ctx.grid
    lo_x, lo_y = g.cell(room.x0, room.y0)[1], g.cell(room.x0, room.y0)[0]
    hi_x, hi_y = g.cell(room.x1, room.y1)[1], g.cell(room.x1, room.y1)[0]
    iy, ix = np.nonzero(mask[lo_y:hi_y + 1, lo_x:hi_x + 1])
    if not len(iy):
        return None
    k = int(rng.integers(len(iy)))
    p = np.array(g.centre(int(iy[k]) + lo_y, int(ix[k]) + lo_x))
    ang = float(rng.uniform(0, 2 * math.pi))
    direction = np.array([math.cos(ang), math.sin(ang)])
    ext = _extent(ctx, mask, p, direction, limit=4.0)
    if ext < min_len:
        return None
    q = p + float(rng.uniform(min_len, ext)) * direction
    pts = [(float(p[0]), float(p[1])), (float(q[0]), float(q[1]))]
    loop = rng.uniform() < 0.3
    if loop:
        k = int(rng.integers(len(iy)))
        pts.append(g.centre(int(iy[k]) + lo_y, int(ix[k]) + lo_x))
    return _mover(rng, ctx, pts, float(rng.uniform(*speed)), float(rng.uniform(0.0, 3.0)),
                  radius, ping_pong=not loop)


def _extent(ctx: _Context, mask: np.ndarray, p: np.ndarray, direction: np.ndarray,
            limit: float = 3.0) -> float:
    """How far from ``p`` along ``direction`` a mover's centre stays on ``mask`` (0: p is off)."""
    steps = np.arange(0.0, limit + 1e-9, 0.05)
    pts = p[None] + steps[:, None] * direction[None]
    ny, nx = mask.shape
    ix = np.floor((pts[:, 0] - ctx.grid.origin[0]) / ctx.grid.res).astype(int)
    iy = np.floor((pts[:, 1] - ctx.grid.origin[1]) / ctx.grid.res).astype(int)
    inside = (ix >= 0) & (iy >= 0) & (ix < nx) & (iy < ny)
    ok = np.zeros(len(steps), dtype=bool)
    ok[inside] = mask[iy[inside], ix[inside]]
    bad = np.flatnonzero(~ok)
    return float(limit if not len(bad) else max(steps[bad[0]] - 0.05, 0.0))


def _crosser(rng: np.random.Generator, ctx: _Context) -> MovingObstacle | None:
    """A fast mover sweeping across the reference path, perpendicular to it: a long leg to one
    side (the robot's window to pass) and a short one to the other."""
    total = float(ctx.ref_s[-1])
    k = int(np.searchsorted(ctx.ref_s, rng.uniform(1.5, total - 1.5)))
    k = min(max(k, 1), len(ctx.ref_pts) - 2)
    p = ctx.ref_pts[k]
    tangent = ctx.ref_pts[k + 1] - ctx.ref_pts[k - 1]
    normal = np.array([-tangent[1], tangent[0]]) / max(float(np.linalg.norm(tangent)), 1e-9)
    radius = float(rng.uniform(*ctx.config.radius))
    speed = float(rng.uniform(*ctx.config.ood_speed))
    mask = ctx.free_mask(radius)
    ext = (_extent(ctx, mask, p, normal), _extent(ctx, mask, p, -normal))
    side = 0 if ext[0] >= ext[1] else 1
    long_min = ctx.conflict(radius) + _window_reach(ctx, speed)
    if ext[side] < long_min:
        return None
    long = float(rng.uniform(long_min, ext[side]))
    short = float(rng.uniform(0.0, ext[1 - side]))
    sgn = 1.0 if side == 0 else -1.0
    a, b = p + sgn * long * normal, p - sgn * short * normal
    pts = [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
    if rng.uniform() < 0.5:
        pts.reverse()
    return _mover(rng, ctx, pts, speed, float(rng.uniform(0.0, 2.0)), radius)


def _window_reach(ctx: _Context, speed: float) -> float:
    """How far past the conflict band a mover at ``speed`` must go, out and back, to leave a
    wheel-mode robot time to cross a perpendicular band (see `_passable`)."""
    band = 2 * ctx.config.robot_half_length + 4 * ctx.config.margin + 0.5
    need = band / (ctx.config.pass_speed_fraction * ctx.robot.limits[Mode.WHEEL].vx[1]) + 0.5
    return 0.5 * speed * need


def _doors_on_path(ctx: _Context) -> list[tuple[Door, float]]:
    """Doors the reference path goes through, with the arc length where it does."""
    out = []
    for door in ctx.scene.doors:
        d = np.hypot(ctx.ref_pts[:, 0] - door.x, ctx.ref_pts[:, 1] - door.y)
        k = int(np.argmin(d))
        if d[k] < door.width / 2:
            out.append((door, float(ctx.ref_s[k])))
    return out


def _emerger(rng: np.random.Generator, ctx: _Context) -> MovingObstacle | None:
    """A mover hidden beside a door on the far side of the wall, that starts walking across the
    doorway, delayed, about when the robot arrives there (occluded until it emerges)."""
    doors = _doors_on_path(ctx)
    door, s_door = doors[int(rng.integers(len(doors)))]
    k = int(np.searchsorted(ctx.ref_s, s_door))
    after = ctx.ref_pts[min(k + 10, len(ctx.ref_pts) - 1)]
    centre = np.array([door.x, door.y])
    axis = 0 if door.vertical else 1  # the robot crosses the wall along this axis
    into = np.zeros(2)
    into[axis] = 1.0 if after[axis] > centre[axis] else -1.0
    along = np.zeros(2)
    along[1 - axis] = 1.0 if rng.uniform() < 0.5 else -1.0
    radius = float(rng.uniform(*ctx.config.radius))
    mask = ctx.free_mask(radius)
    q = centre + float(rng.uniform(0.8, 1.3)) * into  # in the far room, in front of the door
    speed = float(rng.uniform(*ctx.config.ood_speed))
    hide_min = max(door.width / 2 + radius + 0.3, ctx.conflict(radius) + _window_reach(ctx, speed))
    ext_hide, ext_other = _extent(ctx, mask, q, along), _extent(ctx, mask, q, -along)
    if ext_hide < hide_min:
        return None
    hide = float(rng.uniform(hide_min, min(ext_hide, hide_min + 0.8)))
    other = float(rng.uniform(0.0, min(ext_other, door.width / 2 + 1.0)))
    a, b = q + hide * along, q - other * along
    arrive = s_door / (ctx.config.pass_speed_fraction * ctx.robot.limits[Mode.WHEEL].vx[1])
    delay = max(0.0, arrive - hide / speed + float(rng.uniform(-1.5, 1.0)))
    pts = [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
    mover = _mover(rng, ctx, pts, speed, delay, radius)
    return mover if _hidden(ctx, mover, s_door - 2.0) else None


def _hidden(ctx: _Context, mover: MovingObstacle, s_before: float) -> bool:
    """True when the mover's first waypoint is out of sight from the path ``s_before`` earlier."""
    k = int(np.searchsorted(ctx.ref_s, max(s_before, 0.0)))
    src = ctx.ref_pts[min(max(k, 0), len(ctx.ref_pts) - 1)]
    return not line_of_sight(ctx.grid, ~ctx.grid.blocked, (src[0], src[1]), mover.waypoints[0])


# --------------------------------------------------------------------------- generators


def _fill(rng: np.random.Generator, ctx: _Context, kinds: list[str]) -> tuple[MovingObstacle, ...]:
    """Place one mover per kind (bounded retries; a kind that finds no room is dropped)."""
    placed: list[MovingObstacle] = []
    zones: list[tuple[float, float]] = []
    for wanted in kinds:
        kind = wanted
        if kind == "emerger" and not _doors_on_path(ctx):
            kind = "crosser"  # the path goes through no door: nothing to emerge from
        if kind == "crosser" and ctx.ref_s[-1] < 3.0:
            kind = "fast_pacer"
        fallback = "pacer" if kind == "pacer" else "fast_pacer"
        for attempt in range(2 * ctx.config.tries):
            cand = _candidate(rng, ctx, kind if attempt < ctx.config.tries else fallback)
            if cand is None:
                continue
            verdict = _admissible(ctx, cand, placed, zones)
            if not verdict.ok:
                continue
            placed.append(cand)
            if verdict.zone is not None:
                zones.append(verdict.zone)
            break
    return tuple(placed)


def _candidate(rng: np.random.Generator, ctx: _Context, kind: str) -> MovingObstacle | None:
    if kind == "pacer":
        return _pacer(rng, ctx, ctx.config.id_speed, 1.2)
    if kind == "fast_pacer":
        return _pacer(rng, ctx, ctx.config.ood_speed, 1.5)
    if kind == "crosser":
        return _crosser(rng, ctx)
    return _emerger(rng, ctx)


def _context(scene: Scene, ref: ReferencePath, grid: SceneGrid | None, config: ScheduleConfig,
             robot: RobotSpec, horizon_s: float | None) -> _Context:
    g = grid if grid is not None else scene.rasterize(DEFAULT_PLANNER.res)
    return _Context(g, scene, ref, config, robot,
                    horizon_s if horizon_s is not None else config.horizon_s)


def id_schedule(rng: np.random.Generator, scene: Scene, ref_path: ReferencePath, *,
                grid: SceneGrid | None = None, config: ScheduleConfig = DEFAULT_SCHEDULE,
                robot: RobotSpec = DEFAULT_ROBOT, horizon_s: float | None = None
                ) -> tuple[MovingObstacle, ...]:
    """The in-distribution pattern: 0–2 slow movers pacing inside rooms."""
    ctx = _context(scene, ref_path, grid, config, robot, horizon_s)
    n = int(rng.integers(config.id_count[0], config.id_count[1] + 1))
    return _fill(rng, ctx, ["pacer"] * n)


def dynamic_ood_schedule(rng: np.random.Generator, scene: Scene, ref_path: ReferencePath, *,
                         grid: SceneGrid | None = None, config: ScheduleConfig = DEFAULT_SCHEDULE,
                         robot: RobotSpec = DEFAULT_ROBOT, horizon_s: float | None = None
                         ) -> tuple[MovingObstacle, ...]:
    """New dynamics, never trained on: 3–5 fast movers — one crossing the reference path
    perpendicularly, one emerging from behind a door edge with a delay (when the path goes
    through a door), the rest crossing or pacing fast."""
    ctx = _context(scene, ref_path, grid, config, robot, horizon_s)
    n = int(rng.integers(config.ood_count[0], config.ood_count[1] + 1))
    extra = [("crosser" if rng.uniform() < 0.5 else "fast_pacer") for _ in range(n - 2)]
    return _fill(rng, ctx, ["emerger", "crosser", *extra])
