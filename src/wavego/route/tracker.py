"""`RouteTracker`: where on the route the robot is, from its own odometry.

The robot starts where the traversal started (the episode's start pose), so its odometry
frame and the traversal's coincide up to both runs' drift. Each update takes the robot's
odometry pose and keeps a *next node* index that only moves forward: it searches a bounded
window of nodes ahead and moves past a node once the robot is within `TrackerConfig.reach`
of it, or has passed it along the route (beyond the node along the direction of the stretch
into it, within `TrackerConfig.corridor` of the route sideways). A window keeps a route that
doubles back from snapping ahead; only-forward keeps progress from flickering.

*Reached* needs the way on in sight when the update has a LiDAR scan: within `reach` of node
j counts only if no return lies in the corridor `sight_half_width` either side of the straight
line from the robot to node j + 1 (within `close_reach` it counts whatever the scan says). A
node is often a doorway's entry: reached 0.3 m to the side of it, the straight line to the
node beyond the door runs through the door's jamb, and a predictor steering on that node
pushes into the jamb until the episode times out (calib-0033, calib-0043: docs/route.md).

It answers with a `RouteFix`: the next node (index, its pose in the robot's body frame, its
required mode, whether it is the last), route progress p ∈ [0, 1] (the arc length of the
robot's projection onto the current stretch over the route's length; never decreasing) and
the distance to the next node.

Registration (`wavego.route.register`) corrects the odometry with what the robot senses: the
next node's depth image is aligned with the live LiDAR scan, and an unambiguous match moves
the whole route (a rigid correction, route frame → odometry frame) so that node sits where the
scan says. On the way it runs once per `TrackerConfig.register_every` metres travelled; once
less than `register_goal` of route is left it registers the goal node at every update on
which the robot has moved `register_goal_every` or turned `register_goal_turn` since the last
try (or, when the goal's view is refused, a node within `goal_anchor` of route before it), and from
the first such match on the fix says ``registered`` — its distance to the goal is then a
measurement, not dead reckoning (the reasoner stops on it).

A second hook, not built: a `NodeCorrector` may propose a node index from the current camera
frame (a learned temporal-distance or place-recognition head); the tracker accepts a proposal
only inside its forward window.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from wavego._angles import wrap
from wavego.errors import ConfigError
from wavego.robot_spec import Mode
from wavego.route.memory import Route
from wavego.route.register import (
    DEFAULT_REGISTER,
    RegisterConfig,
    is_weak,
    register,
    scan_points,
    view_points,
)
from wavego.types import F32, F64, U8, NodeRef, Observation

Pose = tuple[float, float, float]
Scan = tuple[F32, float]  # LiDAR ranges and the range that means "no hit"


def compose(a: Pose, b: Pose) -> Pose:
    """Pose ``b`` given in the frame of ``a``, in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def relative(a: Pose, b: Pose) -> Pose:
    """Pose ``b`` in the frame of ``a`` (both in the same parent frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    ex, ey = b[0] - a[0], b[1] - a[1]
    return (c * ex + s * ey, -s * ex + c * ey, wrap(b[2] - a[2]))


@dataclass(frozen=True)
class TrackerConfig:
    """Localisation thresholds (metres; ``window`` in nodes)."""

    reach: float = 0.3  # within this of the next node: reached (the way on in sight)
    # m: within this of the next node it is reached whatever the scan says
    close_reach: float = 0.12
    # m either side of the line from the robot to the node after the next one that must hold
    # no LiDAR return for `reach` to count: the robot's half-length, the room it needs to turn
    # onto that line (0.2 m, its half-width plus the clearance inflation, still let calib-0033
    # cut a door's corner and stick: docs/route.md); None: `reach` alone, no scan needed
    sight_half_width: float | None = 0.35
    corridor: float = 1.0  # "passed" counts only this close to the route sideways
    window: int = 4  # nodes ahead searched per update
    register: RegisterConfig | None = DEFAULT_REGISTER  # None: odometry alone
    register_every: float = 1.0  # m travelled between registrations on the way
    register_goal: float = 2.0  # m of route left: register the goal node ...
    # ... again once the robot has moved this far (m) or turned this much (rad) since the
    # last try; a robot that stands still (a deadlock, a wait) would only repeat the same
    # answer, and over these distances the odometry drifts by millimetres (docs/route.md)
    register_goal_every: float = 0.15
    register_goal_turn: float = 0.15
    goal_anchor: float = 1.0  # m of route before the goal whose nodes may stand in for it

    def __post_init__(self) -> None:
        names = ["reach", "close_reach", "corridor", "register_every", "register_goal",
                 "register_goal_every", "register_goal_turn", "goal_anchor"]
        if self.sight_half_width is not None:
            names.append("sight_half_width")
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0):
                raise ConfigError(name, value, "must be a finite number > 0")
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 1:
            raise ConfigError("window", self.window, "must be an integer >= 1")
        if self.close_reach > self.reach:
            raise ConfigError("close_reach", self.close_reach, f"must not exceed reach "
                              f"{self.reach}")


DEFAULT_TRACKER = TrackerConfig()


@dataclass(frozen=True)
class RouteFix:
    """The tracker's answer for one odometry pose."""

    index: int  # the next node
    dx: float  # its position in the robot's body frame (forward, left), m
    dy: float
    dyaw: float  # its heading relative to the robot's, rad
    mode: Mode  # required from the next node on
    last: bool  # the next node is the goal
    progress: float  # route progress in [0, 1]
    distance: float  # to the next node, m
    remaining: float = math.inf  # m of route left beyond the robot's projection onto it
    registered: bool = False  # the goal node has been matched to a scan: the pose is measured
    goal_distance: float = math.inf  # m to the goal node (straight line, corrected poses)

    def node_ref(self) -> NodeRef:
        """The next node as c_t carries it (`wavego.types.TaskState.next_node`)."""
        return NodeRef(index=self.index, dx=self.dx, dy=self.dy, dyaw=self.dyaw,
                       mode=self.mode, last=self.last)


class NodeCorrector(Protocol):
    """The image-correction hook: a node index the current frame suggests, or None."""

    def propose(self, route: Route, index: int, rgb: U8) -> int | None: ...


class RouteSource(Protocol):
    """Where the robot is on its route memory now: what a reasoner in the route setting
    holds (`LiveRoute`, or a test's scripted source); ``observation`` (camera, LiDAR) feeds
    registration and the corrector."""

    def locate(self, observation: Observation | None = None) -> RouteFix: ...


class RouteTracker:
    """Localises one run on one route; `update` each tick (or each reasoner call)."""

    def __init__(self, route: Route, config: TrackerConfig = DEFAULT_TRACKER,
                 corrector: NodeCorrector | None = None) -> None:
        self.route = route
        self.config = config
        self.corrector = corrector
        self.index = min(1, route.n - 1)  # the robot starts on node 0
        self._progress = 0.0
        self.fix: RouteFix | None = None
        self.correction: Pose = (0.0, 0.0, 0.0)  # route frame -> odometry frame
        self.poses: F64 = np.array(route.poses)  # the nodes in the odometry frame, corrected
        self.registered = False
        self.attempts = 0  # registrations tried
        self.matches = 0  # and accepted
        self._views: dict[int, F64] = {}
        self._weak: dict[int, bool] = {}  # each view's small-object test (`is_weak`)
        self._last_try: Pose | None = None
        self._last_near = False  # whether the last try was near the goal

    def update(self, pose: Pose, rgb: U8 | None = None, scan: Scan | None = None
               ) -> RouteFix:
        """Advance on ``pose`` (odometry frame) and answer; ``rgb`` feeds the corrector,
        ``scan`` registration and the sight test (its returns in the body frame, once)."""
        reg = self.config.register
        hits = None if scan is None else scan_points(scan[0], scan[1], reg or DEFAULT_REGISTER)
        if hits is not None and reg is not None:
            self._register(pose, hits, reg)
        self.index = self._advance(pose, hits)
        if self.corrector is not None and rgb is not None:
            proposal = self.corrector.propose(self.route, self.index, rgb)
            if proposal is not None and self.index < proposal <= min(
                    self.index + self.config.window, self.route.n - 1):
                self.index = proposal
        self.fix = self._answer(pose)
        return self.fix

    def _register(self, pose: Pose, points: F64, config: RegisterConfig) -> None:
        """Match a node against the scan's ``points`` (body frame) when due; on a match,
        move the route onto it.
        Near the goal: the goal node, else (its view refused, e.g. one flat wall) the nodes
        within `goal_anchor` of route before it, nearest first — any of them fixes the
        goal's position to within that short stretch of route."""
        r = self.route
        # near the goal along the route, or in a straight line (a robot that left the
        # route's way — the tracker's index behind — still gets the goal measured)
        near_goal = self.fix is not None and min(
            self.fix.remaining, self.fix.goal_distance) <= self.config.register_goal
        last = self._last_try
        if last is not None and not self._due(pose, last, near_goal):
            return
        self._last_try, self._last_near = pose, near_goal
        if near_goal:
            anchors = [j for j in range(r.n - 1, 0, -1)
                       if r.length - float(r.arc[j]) <= self.config.goal_anchor]
        else:
            anchors = [self.index]
        for j in anchors:
            if self._match(j, pose, points, config):
                self.registered = self.registered or near_goal
                return

    def _due(self, pose: Pose, last: Pose, near_goal: bool) -> bool:
        """Whether a registration is due at ``pose``, the last try having been at ``last``."""
        moved = math.dist(pose[:2], last[:2])
        if not near_goal:
            return moved >= self.config.register_every
        return (not self._last_near or moved >= self.config.register_goal_every
                or abs(wrap(pose[2] - last[2])) >= self.config.register_goal_turn)

    def _match(self, j: int, pose: Pose, points: F64, config: RegisterConfig) -> bool:
        r = self.route
        node = (float(self.poses[j, 0]), float(self.poses[j, 1]), float(self.poses[j, 2]))
        if j not in self._views:
            view = view_points(r.depth[j], config=config)
            self._views[j] = view
            self._weak[j] = is_weak(view, config)
        self.attempts += 1
        raw = (float(r.poses[j, 0]), float(r.poses[j, 1]), float(r.poses[j, 2]))
        others = () if self.correction == (0.0, 0.0, 0.0) else (relative(pose, raw),)
        match = register(self._views[j], points, relative(pose, node), config, others,
                         self._weak[j])
        if match is None:
            return False
        self.matches += 1
        seen = compose(pose, (match.dx, match.dy, match.dyaw))  # the node, odometry frame
        p = r.poses[j]
        self.correction = compose(seen, relative((float(p[0]), float(p[1]), float(p[2])),
                                                 (0.0, 0.0, 0.0)))
        cx, cy, cyaw = self.correction
        c, s = math.cos(cyaw), math.sin(cyaw)
        out = np.empty_like(r.poses)
        out[:, 0] = cx + c * r.poses[:, 0] - s * r.poses[:, 1]
        out[:, 1] = cy + s * r.poses[:, 0] + c * r.poses[:, 1]
        out[:, 2] = np.arctan2(np.sin(r.poses[:, 2] + cyaw), np.cos(r.poses[:, 2] + cyaw))
        self.poses = out
        return True

    def _advance(self, pose: Pose, hits: F64 | None) -> int:
        r, cfg = self.route, self.config
        i = self.index
        hi = min(i + cfg.window - 1, r.n - 1)  # the window: nodes i .. i + window - 1
        # the furthest node of the window already reached or passed
        for j in range(hi, i - 1, -1):
            if j < r.n - 1 and self._done_with(j, pose, hits):
                return j + 1
        return i

    def _done_with(self, j: int, pose: Pose, hits: F64 | None) -> bool:
        """Reached node ``j`` (the way on to node j + 1 in sight of ``hits``, the scan's
        returns in the body frame, unless within `close_reach`), or passed it: beyond it
        along the stretch into it, no further than the stretch out of it, inside the
        corridor, heading the route's way (so a route that doubles back next to itself does
        not count as passed from the other leg)."""
        p = self.poses
        x, y, yaw = pose
        nx, ny = float(p[j, 0]), float(p[j, 1])
        near = math.hypot(x - nx, y - ny)
        if near <= self.config.close_reach or (near <= self.config.reach
                                               and self._in_sight(j + 1, pose, hits)):
            return True
        tx, ty = nx - float(p[j - 1, 0]), ny - float(p[j - 1, 1])
        seg = math.hypot(tx, ty)
        if seg < 1e-6:
            return False  # a node on top of its predecessor (a mode switch): reach only
        tx, ty = tx / seg, ty / seg
        along = (x - nx) * tx + (y - ny) * ty
        across = abs(-(x - nx) * ty + (y - ny) * tx)
        out = float(np.hypot(*(p[j + 1, :2] - p[j, :2])))
        return (0.0 <= along <= out + self.config.reach and across <= self.config.corridor
                and math.cos(yaw) * tx + math.sin(yaw) * ty > 0.0)

    def _in_sight(self, j: int, pose: Pose, hits: F64 | None) -> bool:
        """Whether no return of ``hits`` lies within `sight_half_width` of the straight line
        from the robot to node ``j`` (True without a scan or with the test off)."""
        w = self.config.sight_half_width
        if hits is None or w is None or not len(hits):
            return True
        node = (float(self.poses[j, 0]), float(self.poses[j, 1]), float(self.poses[j, 2]))
        dx, dy, _ = relative(pose, node)
        length = math.hypot(dx, dy)
        if length < 1e-9:
            return True
        ux, uy = dx / length, dy / length
        along = hits[:, 0] * ux + hits[:, 1] * uy
        across = np.abs(hits[:, 1] * ux - hits[:, 0] * uy)
        return not bool(np.any((along >= 0.0) & (along <= length) & (across <= w)))

    def _answer(self, pose: Pose) -> RouteFix:
        r = self.route
        i = self.index
        x, y, yaw = pose
        nx, ny, nyaw = (float(v) for v in self.poses[i])
        c, s = math.cos(yaw), math.sin(yaw)
        ex, ey = nx - x, ny - y
        reached = self._reached_arc(pose)
        self._progress = max(self._progress, reached / r.length if r.length > 0 else 1.0)
        return RouteFix(index=i, dx=c * ex + s * ey, dy=-s * ex + c * ey,
                        dyaw=wrap(nyaw - yaw), mode=r.modes[i], last=i == r.n - 1,
                        progress=min(max(self._progress, 0.0), 1.0),
                        distance=math.hypot(ex, ey), remaining=max(r.length - reached, 0.0),
                        registered=self.registered,
                        goal_distance=math.hypot(float(self.poses[-1, 0]) - x,
                                                 float(self.poses[-1, 1]) - y))

    def _reached_arc(self, pose: Pose) -> float:
        """Arc length of the robot's projection onto the stretch into the next node."""
        r = self.route
        i = self.index
        if i == 0:
            return 0.0
        a, b = self.poses[i - 1, :2], self.poses[i, :2]
        seg = b - a
        length = float(np.hypot(*seg))
        if length < 1e-6:
            return float(r.arc[i])
        t = float(np.dot(np.asarray(pose[:2]) - a, seg)) / length
        return float(r.arc[i - 1]) + min(max(t, 0.0), length)


class LiveRoute:
    """A tracker bound to a live odometry source: what a reasoner holds in the route setting
    (`ReasonerContext` carries no odometry, so the reasoner reads it through this)."""

    def __init__(self, tracker: RouteTracker, odometry: Callable[[], Pose]) -> None:
        self.tracker = tracker
        self._odometry = odometry

    def locate(self, observation: Observation | None = None) -> RouteFix:
        """Update the tracker on the odometry now (and ``observation``'s camera and LiDAR)
        and answer."""
        if observation is None:
            return self.tracker.update(self._odometry())
        return self.tracker.update(self._odometry(), observation.rgb,
                                   (observation.lidar, observation.lidar_max_range))

    def start_node(self) -> NodeRef:
        """The next node now, e.g. before the robot has moved (the initial task state)."""
        fix = self.tracker.fix
        return (fix if fix is not None else self.locate()).node_ref()
