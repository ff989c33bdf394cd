"""Stratification tags (§Predictor Adaptation): where the interesting transitions are.

Collection stores, per command step, *raw event bits* computed from the world's ground truth
(used for TAGGING only, never as a model input):

* ``DISCOVERY``  — the goal becomes visible: in the camera's horizontal field of view, within
  depth range, with a clear line of sight (walls, clutter and movers block it);
* ``OCCLUSION``  — the goal, in view and in range, becomes hidden by a mover or by clutter;
* ``APPEARANCE`` — a mover enters the camera's field of view (in range, in line of sight);
* ``STOPPING``   — the expert's commanded drive falls to zero;
* ``MODE``       — a mode event (expert or executed) or a completed mode change;
* ``FAILURE``    — a failed transition (instability or head strike) or a new collision.

Each bit marks an *onset* step e. The dataset turns onsets into windows of anchors t with
``e - before < t <= e + after`` (the prediction from t covers e when ``before = HORIZON``) and
gives an anchor the largest factor among the windows it lies in (1 outside every window).

One tag is a *state*, not an onset, and is set when the dataset loads (`homing_bits`), from
what every shard stores already:

* ``HOMING`` — the next route node is the goal and the goal is still more than
  ``homing_min`` away (truth, the displacement label): the last metre, where the robot must
  drive home. Measured on the calib split before this tag (docs/predictor.md): 3 % of the
  anchors, outnumbered 5 : 1 by the stationary terminal phase that shares their "next node is
  the goal" input, and the model drove them at 0.16–0.29 m/s against the expert's 0.30–0.91.
  With the tag at weight 8: 0.21–0.34 m/s, and no closed-loop gain — what is missing is
  states at rest short of the goal, not weight on the ones there are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntFlag

import numpy as np

from wavego.errors import ConfigError
from wavego.predictor.batch import NODE_LAST
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.scene import Kind
from wavego.sim.world import World
from wavego.types import HORIZON


class Tag(IntFlag):
    DISCOVERY = 1
    OCCLUSION = 2
    APPEARANCE = 4
    STOPPING = 8
    MODE = 16
    FAILURE = 32
    HOMING = 64  # a state (`homing_bits`), never an onset bit


TAGS: tuple[Tag, ...] = tuple(Tag)
ONSET_TAGS: tuple[Tag, ...] = tuple(t for t in TAGS if t is not Tag.HOMING)


def _default_factors() -> dict[str, float]:
    return {"discovery": 3.0, "occlusion": 3.0, "appearance": 3.0, "stopping": 3.0,
            "mode": 3.0, "failure": 4.0, "homing": 8.0}


@dataclass(frozen=True)
class StratConfig:
    """Per-anchor sampling weights: ``factors[tag]`` inside a tag's window, else 1."""

    factors: dict[str, float] = field(default_factory=_default_factors)
    before: int = HORIZON  # anchors up to this many steps before an onset (it is predicted)
    after: int = 4  # ... and this many after it (the reaction to it)
    homing_min: float = 0.25  # m: the expert's goal tolerance (`ExpertConfig.goal_tolerance`)

    def __post_init__(self) -> None:
        names = {t.name.lower() for t in TAGS if t.name is not None}
        unknown = set(self.factors) - names
        if unknown:
            raise ConfigError("factors", sorted(unknown), f"tags are {sorted(names)}")
        for name, value in self.factors.items():
            if not (math.isfinite(value) and value >= 1.0):
                raise ConfigError(f"factors.{name}", value, "must be a finite number >= 1")
        for name in ("before", "after"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(name, value, "must be an integer >= 0")
        if not (math.isfinite(self.homing_min) and self.homing_min >= 0.0):
            raise ConfigError("homing_min", self.homing_min, "must be a finite number >= 0")

    def factor(self, tag: Tag) -> float:
        return self.factors.get(str(tag.name).lower(), 1.0)

    def to_dict(self) -> dict[str, object]:
        return {"factors": dict(self.factors), "before": self.before, "after": self.after,
                "homing_min": self.homing_min}


DEFAULT_STRAT = StratConfig()


def _segment_hits_circle(a: np.ndarray, b: np.ndarray, c: np.ndarray, r: float) -> bool:
    ab = b - a
    denom = float(ab @ ab)
    u = 0.0 if denom <= 0 else min(max(float((c - a) @ ab) / denom, 0.0), 1.0)
    return float(np.hypot(*(a + u * ab - c))) < r


def _segment_hits_box(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Slab test of segment a→b against an axis-aligned box."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for i in range(2):
        if abs(d[i]) < 1e-12:
            if a[i] < lo[i] or a[i] > hi[i]:
                return False
            continue
        ta, tb = (lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 > t1:
            return False
    return True


@dataclass(frozen=True)
class Sight:
    """Ground-truth view facts at one instant."""

    goal_visible: bool
    goal_occluded: bool
    movers_in_view: frozenset[int]


class SightProbe:
    """What the camera could see now, from the world's true state (tagging only)."""

    def __init__(self, world: World, episode: EpisodeSpec) -> None:
        self.world = world
        self.goal = np.asarray(episode.goal, np.float64)
        sc = world.cfg.sensors
        self.half_fov = math.radians(sc.camera_hfov_deg) / 2.0
        self.max_range = float(sc.camera_max_depth)
        # clutter (not walls): what counts as occluding a goal that would otherwise be seen
        self.clutter = [e for e in world.scene.elements if e.kind is Kind.OBSTACLE]

    def _in_fov(self, x: float, y: float, yaw: float, p: np.ndarray, radius: float) -> bool:
        dx, dy = float(p[0]) - x, float(p[1]) - y
        dist = math.hypot(dx, dy)
        if dist > self.max_range + radius:
            return False
        if dist <= radius:
            return True
        off = abs((math.atan2(dy, dx) - yaw + math.pi) % (2 * math.pi) - math.pi)
        return off <= self.half_fov + math.asin(min(radius / dist, 1.0))

    def _blocked_by_walls(self, a: np.ndarray, b: np.ndarray) -> bool:
        for e in self.world.scene.elements:
            if e.kind in (Kind.WALL, Kind.LANDMARK):
                lo, hi = np.array([e.x - e.hx, e.y - e.hy]), np.array([e.x + e.hx, e.y + e.hy])
                if _segment_hits_box(a, b, lo, hi):
                    return True
        return False

    def _clutter_blocks(self, a: np.ndarray, b: np.ndarray) -> bool:
        for e in self.clutter:
            c = np.array([e.x, e.y])
            half = np.array([e.hx, e.hy])
            if e.cylinder:
                if _segment_hits_circle(a, b, c, e.hx):
                    return True
            elif _segment_hits_box(a, b, c - half, c + half):
                return True
        return False

    def sight(self) -> Sight:
        w = self.world
        x, y, yaw = w.pose()
        me = np.array([x, y])
        t = w.time
        movers = [(np.asarray(mv.position_at(t), np.float64), float(mv.radius))
                  for mv in w.movers]
        visible = occluded = False
        if self._in_fov(x, y, yaw, self.goal, 0.0) and not self._blocked_by_walls(me, self.goal):
            hidden = self._clutter_blocks(me, self.goal) or any(
                _segment_hits_circle(me, self.goal, c, r) for c, r in movers)
            visible, occluded = not hidden, hidden
        in_view = frozenset(
            k for k, (c, r) in enumerate(movers)
            if self._in_fov(x, y, yaw, c, r) and not self._blocked_by_walls(me, c))
        return Sight(visible, occluded, in_view)


def onset_bits(prev: Sight | None, now: Sight) -> int:
    """DISCOVERY / OCCLUSION / APPEARANCE onsets between two consecutive sights."""
    bits = 0
    if now.goal_visible and (prev is None or not prev.goal_visible):
        bits |= Tag.DISCOVERY
    if now.goal_occluded and (prev is None or not prev.goal_occluded):
        bits |= Tag.OCCLUSION
    if now.movers_in_view - (prev.movers_in_view if prev is not None else frozenset()):
        bits |= Tag.APPEARANCE
    return bits


def window_tags(onsets: np.ndarray, before: int, after: int) -> np.ndarray:
    """(T,) uint8 raw onset bits of one episode → (T,) bits of the windows each step lies in."""
    n = len(onsets)
    out = np.zeros(n, np.uint8)
    for tag in ONSET_TAGS:
        idx = np.flatnonzero(onsets & int(tag))
        if idx.size == 0:
            continue
        # anchors t with e - before < t <= e + after, via a difference array
        diff = np.zeros(n + 1, np.int64)
        np.add.at(diff, np.clip(idx - before + 1, 0, n), 1)
        np.add.at(diff, np.clip(idx + after + 1, 0, n), -1)
        inside = np.cumsum(diff[:n]) > 0
        out[inside] |= np.uint8(int(tag))
    return out


def tag_weights(windows: np.ndarray, config: StratConfig) -> np.ndarray:
    """(A,) float32 weights: the largest factor among the windows an anchor lies in, else 1."""
    w = np.ones(len(windows), np.float32)
    for tag in TAGS:
        f = config.factor(tag)
        hit = (windows & int(tag)) != 0
        w[hit] = np.maximum(w[hit], f)
    return w


def homing_bits(node: np.ndarray, displacement: np.ndarray, displacement_valid: np.ndarray,
                homing_min: float) -> np.ndarray:
    """(A,) uint8: `Tag.HOMING` where the next node (``node``, (A, NODE_DIM) `encode_node`)
    is the goal and the true goal offset (``displacement[:, 2:]``, valid where
    ``displacement_valid[:, 1]``) is longer than ``homing_min`` metres."""
    last = np.asarray(node)[:, NODE_LAST] == 1
    far = np.hypot(displacement[:, 2], displacement[:, 3]) > homing_min
    hit = last & far & np.asarray(displacement_valid)[:, 1].astype(bool)
    return np.where(hit, np.uint8(int(Tag.HOMING)), np.uint8(0)).astype(np.uint8)
