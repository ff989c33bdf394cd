"""Node registration: where a route node is *now*, from its depth image and the live LiDAR.

Odometry alone puts a route node 0.3-0.8 m off by the goal (both the teach run and the robot
drift; docs/route.md), more than the 0.5 m goal region allows. Visual teach-and-repeat closes
that gap by matching what the robot senses against what was recorded at the node. Here the
node's depth image is back-projected through the camera mount (`robot_spec.CameraMount`) into
points on the horizontal plane through the camera — only pixels whose ray lies within
`RegisterConfig.band_deg` of horizontal, so the points sit at about the LiDAR's height — and
those points are aligned with the current 360° LiDAR scan by trimmed point-to-point ICP in
2-D, started from the odometry estimate and from a small grid of offsets around it.

A match counts only when it is unambiguous: enough node points, spread across two axes (not
one flat wall, `min_spread`), a large share of them within `inlier_m` of a scan point after
alignment, within `max_shift` of an estimate — within `ambiguity_m` and turned no more than
`weak_max_turn` where only one small cluster of the node's points pins the view along some
axis (an object that may have moved since the teach run, `movable_extent`) — and no
alternative start that fits about as well somewhere else (`ambiguity_m`). The answer is the
node's pose in the robot's body frame.

Nearest neighbours from scipy's k-d tree (the route layer is not the executor's: `import
wavego.executor` still needs numpy alone); the ICP itself, all starts in lock step and with
the look-ups that cannot change skipped, is `wavego.route._icp`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from wavego._angles import wrap
from wavego.errors import ConfigError, ShapeError
from wavego.robot_spec import DEFAULT_ROBOT, CameraMount
from wavego.route._icp import Pose, icp_from
from wavego.route.memory import _positive
from wavego.types import F32, F64


@dataclass(frozen=True)
class RegisterConfig:
    """Thresholds of node registration (metres, radians, shares)."""

    band_deg: float = 3.0  # node-image pixels whose ray lies this close to horizontal
    max_range: float = 6.0  # points further than this (either side) are not used
    min_points: int = 30  # node points needed to try
    iterations: int = 25  # ICP iterations per start
    trim: float = 0.8  # share of closest pairs kept in each ICP step
    inlier_m: float = 0.06  # a node point within this of a scan point fits
    # of node points, for a match to count: right matches score 0.85-0.95; in closed loop a
    # wrong one scored 0.61-0.78 (scene_ood-0025, 35 accepted at 0.6)
    min_inlier_share: float = 0.8
    search_xy: float = 0.4  # m: grid of starts at 0, ±search_xy around the estimate
    # rad: starts also at ±search_yaw around the estimate's heading (0: its heading only; 2-D
    # ICP pulls a heading error of 0.1 rad in by itself, and each value triples the cost)
    search_yaw: float = 0.0
    # the alternatives (`register`'s second seed, the uncorrected odometry) searched from a
    # grid too (True) or from their own pose alone (False: 10 ICP starts instead of 18; on the
    # 676 closed-loop problems of 20 calib episodes the same 299 accepted, none off the truth
    # by more than 0.15 m, the same error quantiles, 0.66x the time; docs/route.md)
    alternative_grid: bool = False
    max_shift: float = 1.2  # m: a match further than this from the estimate is refused
    ambiguity_m: float = 0.25  # another start this far off fitting nearly as well: refused
    ambiguity_share: float = 0.05  # "nearly as well": inlier share within this
    # m: the node's points must spread this far across their main axis (std of the minor
    # axis). A view of one flat wall (std ~0.01 m) leaves the position along the wall free:
    # scene_ood-0097's goal view matched 0.65 m off with 99 % inliers
    min_spread: float = 0.1
    # m: a cluster of node points (chained by gaps under `cluster_link`) no larger than this
    # may be a movable object, seen by the teach run and moved since. A view that no longer
    # spreads `min_spread` without one such cluster (a *weak* view: along its main surface
    # only that object pins it) is matched only within `ambiguity_m` of an estimate (and
    # `weak_max_turn` of its heading).
    # calib-0092 and -0185: goal views of a wall and one obstacle matched 0.33-0.56 m off at
    # 83-96 % inliers, pulled 0.30-0.50 m to put the obstacle's points where it stands now;
    # right matches of weak views moved <= 0.23 m (docs/route.md). None: no test
    movable_extent: float | None = 0.8
    cluster_link: float = 0.15
    # rad: a weak view's match may also turn the node no more than this from the estimate it
    # shifted least from. On 200 calib episodes the 172 right weak matches turned <= 0.128
    # rad; calib-0185's false goal match, pulled by a moved obstacle, 0.162 rad (and slid
    # 0.247 m, under `ambiguity_m`): docs/route.md. None: no bound
    weak_max_turn: float | None = 0.15

    def __post_init__(self) -> None:
        names = ["band_deg", "max_range", "inlier_m", "search_xy", "max_shift", "ambiguity_m",
                 "min_spread", "cluster_link"]
        names += [n for n in ("movable_extent", "weak_max_turn") if getattr(self, n) is not None]
        for name in names:
            _positive(name, getattr(self, name))
        if isinstance(self.search_yaw, bool) or not isinstance(self.search_yaw, int | float) \
                or not (math.isfinite(self.search_yaw) and self.search_yaw >= 0):
            raise ConfigError("search_yaw", self.search_yaw, "must be a finite number >= 0")
        if not isinstance(self.alternative_grid, bool):
            raise ConfigError("alternative_grid", self.alternative_grid, "must be a bool")
        for name in ("min_points", "iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(name, v, "must be an integer >= 1")
        for name in ("trim", "min_inlier_share"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < v <= 1.0:
                raise ConfigError(name, v, "must lie in (0, 1]")
        if not 0.0 <= self.ambiguity_share < 1.0:
            raise ConfigError("ambiguity_share", self.ambiguity_share, "must lie in [0, 1)")


DEFAULT_REGISTER = RegisterConfig()


@dataclass(frozen=True)
class Registration:
    """A node's pose in the robot's body frame, as the scan says, and how well it fits."""

    dx: float
    dy: float
    dyaw: float
    inlier_share: float
    n_points: int
    # only one small object pinned the view along some axis: the match was held to
    # `ambiguity_m` and `weak_max_turn` of an estimate
    weak: bool = False


def view_points(depth: F32, mount: CameraMount = DEFAULT_ROBOT.camera,
                config: RegisterConfig = DEFAULT_REGISTER) -> F64:
    """(M, 2) points (x forward, y left, m) in the body frame of the pose a depth image was
    taken from: pixels whose ray lies within ``band_deg`` of horizontal, hits only."""
    d = np.asarray(depth)
    if d.ndim != 2:
        raise ShapeError("depth", d.shape, "must be (H, W)")
    h, w = d.shape
    f = (w / 2) / math.tan(math.radians(mount.hfov_deg) / 2)
    u = (np.arange(w) + 0.5 - w / 2) / f  # right of the image: -y
    v = (np.arange(h) + 0.5 - h / 2) / f  # down the image: -z
    p = math.radians(mount.pitch_deg)
    # camera axes in the body frame: forward pitched down by p
    fwd = np.array([math.cos(p), 0.0, -math.sin(p)])
    up = np.array([math.sin(p), 0.0, math.cos(p)])
    uu, vv = np.meshgrid(u, v)
    # un-normalised ray (length 1 along the optical axis): fwd - u*left - v*up
    rays = (fwd[None, None, :] - uu[..., None] * np.array([0.0, 1.0, 0.0])
            - vv[..., None] * up[None, None, :])
    elevation = np.arctan2(rays[..., 2], np.hypot(rays[..., 0], rays[..., 1]))
    band = np.abs(elevation) <= math.radians(config.band_deg)
    z = d.astype(np.float64)
    pts = rays * z[..., None]  # z-depth times a ray whose optical-axis component is 1
    x = pts[..., 0] + mount.offset[0]
    y = pts[..., 1] + mount.offset[1]
    ok = band & np.isfinite(z) & (z > 0.05) & (np.hypot(x, y) <= config.max_range)
    return np.stack([x[ok], y[ok]], axis=1)


def scan_points(ranges: F32, max_range: float, config: RegisterConfig = DEFAULT_REGISTER
                ) -> F64:
    """(N, 2) points of a 360° scan (beam i at 2πi/N counter-clockwise from body +x), hits
    within ``config.max_range`` only."""
    r = np.asarray(ranges, dtype=np.float64)
    if r.ndim != 1 or r.size < 1:
        raise ShapeError("lidar", r.shape, "must be (N,) with N >= 1")
    a = 2.0 * np.pi * np.arange(r.size) / r.size
    ok = np.isfinite(r) & (r < max_range - 1e-6) & (r <= config.max_range) & (r > 0.02)
    return np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)


def spread(pts: F64) -> float:
    """Std of ``pts`` along their minor principal axis (m): ~0 for points on one line."""
    if len(pts) < 3:
        return 0.0
    return float(np.sqrt(max(float(np.linalg.eigvalsh(np.cov(pts.T))[0]), 0.0)))


def clusters(pts: F64, link: float) -> np.ndarray:
    """(M,) cluster label of each of ``pts``: points chained by gaps under ``link`` share
    one."""
    if len(pts) == 0:
        return np.zeros(0, np.intp)
    pairs = cKDTree(pts).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(pts), len(pts)))
    return np.asarray(connected_components(graph, directed=False)[1], np.intp)


def support_spread(pts: F64, config: RegisterConfig = DEFAULT_REGISTER) -> float:
    """What pins the view if any one small object has moved: the smallest `spread` of ``pts``
    without one of its clusters no larger than ``config.movable_extent`` (2 × the largest
    distance from its centroid); `spread` itself when there is none."""
    out = spread(pts)
    if config.movable_extent is None:
        return out
    labels = clusters(pts, config.cluster_link)
    for c in range(int(labels.max()) + 1 if len(labels) else 0):
        part = labels == c
        if part.all():
            continue
        p = pts[part]
        if 2.0 * float(np.sqrt(((p - p.mean(axis=0)) ** 2).sum(axis=1).max())) <= (
                config.movable_extent):
            out = min(out, spread(pts[~part]))
    return out


def is_weak(pts: F64, config: RegisterConfig = DEFAULT_REGISTER) -> bool:
    """The small-object test: whether one small cluster alone pins the view along some axis
    (`support_spread` under ``min_spread``)."""
    return support_spread(pts, config) < config.min_spread


def register(node_pts: F64, scan_pts: F64, estimate: Pose,
             config: RegisterConfig = DEFAULT_REGISTER,
             alternatives: tuple[Pose, ...] = (), weak: bool | None = None
             ) -> Registration | None:
    """The node's pose in the robot's body frame that aligns ``node_pts`` (its view, its own
    body frame) with ``scan_pts`` (the live scan, the robot's body frame), searched around
    ``estimate`` (the odometry's answer, a grid of starts around it) and any
    ``alternatives`` (e.g. the same node without an earlier correction, so one wrong match
    cannot lock the search in; one start each unless ``alternative_grid``); None when no
    unambiguous match exists. ``max_shift`` is judged from the nearest of the estimates.
    ``weak``: the view's small-object test (`is_weak`) when the caller already has it — it
    depends on the view alone, so a tracker makes it once per node."""
    if len(node_pts) < config.min_points or len(scan_pts) < config.min_points:
        return None
    if spread(node_pts) < config.min_spread:
        return None
    if weak is None:
        weak = is_weak(node_pts, config)
    g, gy = config.search_xy, config.search_yaw
    seeds = (estimate, *alternatives)
    grid = [(ox, oy, dyaw) for dyaw in ((0.0,) if gy == 0 else (0.0, -gy, gy))
            for ox in (0.0, -g, g) for oy in (0.0, -g, g)]
    starts = [(ex + ox, ey + oy, eyaw + dyaw) for i, (ex, ey, eyaw) in enumerate(seeds)
              for ox, oy, dyaw in (grid if i == 0 or config.alternative_grid
                                   else [(0.0, 0.0, 0.0)])]
    results = icp_from(node_pts, scan_pts, starts, config.iterations, config.trim,
                       config.inlier_m)
    results.sort(key=lambda r: -r[0])
    best_share, best = results[0]
    if best_share < config.min_inlier_share:
        return None
    shifts = [math.hypot(best[0] - e[0], best[1] - e[1]) for e in seeds]
    shift = min(shifts)
    if shift > config.max_shift or (weak and shift > config.ambiguity_m):
        return None
    nearest = seeds[shifts.index(shift)]  # the first, on a tie
    if weak and config.weak_max_turn is not None \
            and abs(wrap(best[2] - nearest[2])) > config.weak_max_turn:
        return None
    for share, pose in results[1:]:
        if share < best_share - config.ambiguity_share:
            break
        if math.hypot(pose[0] - best[0], pose[1] - best[1]) > config.ambiguity_m:
            return None
    return Registration(best[0], best[1], wrap(best[2]), best_share, len(node_pts), weak)
