"""`RouteTracker`: where on the route the robot is, from its own odometry.

The robot starts where the traversal started (the episode's start pose), so its odometry
frame and the traversal's coincide up to both runs' drift. Each update takes the robot's
odometry pose and keeps a *next node* index that only moves forward: it searches a bounded
window of nodes ahead and moves past a node once the robot is within `TrackerConfig.reach`
of it, or has passed it along the route (beyond the node along the direction of the stretch
into it, within `TrackerConfig.corridor` of the route sideways). A window keeps a route that
doubles back from snapping ahead; only-forward keeps progress from flickering.

It answers with a `RouteFix`: the next node (index, its pose in the robot's body frame, its
required mode, whether it is the last), route progress p ∈ [0, 1] (the arc length of the
robot's projection onto the current stretch over the route's length; never decreasing) and
the distance to the next node.

Image correction is a hook, not built: a `NodeCorrector` may propose a node index from the
current camera frame (a learned temporal-distance or place-recognition head); the tracker
accepts a proposal only inside its forward window.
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
from wavego.types import U8, NodeRef

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class TrackerConfig:
    """Localisation thresholds (metres; ``window`` in nodes)."""

    reach: float = 0.3  # within this of the next node: reached
    corridor: float = 1.0  # "passed" counts only this close to the route sideways
    window: int = 4  # nodes ahead searched per update

    def __post_init__(self) -> None:
        for name in ("reach", "corridor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0):
                raise ConfigError(name, value, "must be a finite number > 0")
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 1:
            raise ConfigError("window", self.window, "must be an integer >= 1")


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

    def node_ref(self) -> NodeRef:
        """The next node as c_t carries it (`wavego.types.TaskState.next_node`)."""
        return NodeRef(index=self.index, dx=self.dx, dy=self.dy, dyaw=self.dyaw,
                       mode=self.mode, last=self.last)


class NodeCorrector(Protocol):
    """The image-correction hook: a node index the current frame suggests, or None."""

    def propose(self, route: Route, index: int, rgb: U8) -> int | None: ...


class RouteSource(Protocol):
    """Where the robot is on its route memory now: what a reasoner in the route setting
    holds (`LiveRoute`, or a test's scripted source)."""

    def locate(self, rgb: U8 | None = None) -> RouteFix: ...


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

    def update(self, pose: Pose, rgb: U8 | None = None) -> RouteFix:
        """Advance on ``pose`` (odometry frame) and answer; ``rgb`` feeds the corrector."""
        self.index = self._advance(pose)
        if self.corrector is not None and rgb is not None:
            proposal = self.corrector.propose(self.route, self.index, rgb)
            if proposal is not None and self.index < proposal <= min(
                    self.index + self.config.window, self.route.n - 1):
                self.index = proposal
        self.fix = self._answer(pose)
        return self.fix

    def _advance(self, pose: Pose) -> int:
        r, cfg = self.route, self.config
        i = self.index
        hi = min(i + cfg.window - 1, r.n - 1)  # the window: nodes i .. i + window - 1
        # the furthest node of the window already reached or passed
        for j in range(hi, i - 1, -1):
            if j < r.n - 1 and self._done_with(j, pose):
                return j + 1
        return i

    def _done_with(self, j: int, pose: Pose) -> bool:
        """Reached node ``j``, or passed it: beyond it along the stretch into it, no further
        than the stretch out of it, inside the corridor, heading the route's way (so a route
        that doubles back next to itself does not count as passed from the other leg)."""
        p = self.route.poses
        x, y, yaw = pose
        nx, ny = float(p[j, 0]), float(p[j, 1])
        if math.hypot(x - nx, y - ny) <= self.config.reach:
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

    def _answer(self, pose: Pose) -> RouteFix:
        r = self.route
        i = self.index
        x, y, yaw = pose
        nx, ny, nyaw = (float(v) for v in r.poses[i])
        c, s = math.cos(yaw), math.sin(yaw)
        ex, ey = nx - x, ny - y
        reached = self._reached_arc(pose)
        self._progress = max(self._progress, reached / r.length if r.length > 0 else 1.0)
        return RouteFix(index=i, dx=c * ex + s * ey, dy=-s * ex + c * ey,
                        dyaw=wrap(nyaw - yaw), mode=r.modes[i], last=i == r.n - 1,
                        progress=min(max(self._progress, 0.0), 1.0),
                        distance=math.hypot(ex, ey), remaining=max(r.length - reached, 0.0))

    def _reached_arc(self, pose: Pose) -> float:
        """Arc length of the robot's projection onto the stretch into the next node."""
        r = self.route
        i = self.index
        if i == 0:
            return 0.0
        a, b = r.poses[i - 1, :2], r.poses[i, :2]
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

    def locate(self, rgb: U8 | None = None) -> RouteFix:
        """Update the tracker on the odometry now and answer."""
        return self.tracker.update(self._odometry(), rgb)

    def start_node(self) -> NodeRef:
        """The next node now, e.g. before the robot has moved (the initial task state)."""
        fix = self.tracker.fix
        return (fix if fix is not None else self.locate()).node_ref()
