"""`Route`: one episode's prior traversal as a chain of nodes, the route memory's data.

A node is what a teach run keeps of a place: the RGB-D image taken there, its pose in the
traversal's own odometry frame (origin: the episode's start pose, so a robot starting there
shares the frame up to both runs' drift) and the mode the route requires from that node on.
Nodes come every `RouteConfig.spacing` metres of travelled path and at every mode switch; the
last node is the goal (its image is the episode's goal image). The arrays are read-only:
a route is recorded once and shared by every run of its episode.

``true_poses`` is privileged (where each image was really taken, world frame): for plots and
drift measurements only, never for an agent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.errors import ConfigError, InvalidValue, ShapeError
from wavego.robot_spec import MODES, Mode
from wavego.types import F32, F64, U8, frozen_array

FORMAT_VERSION = 1  # of the stored route (arrays + sidecar); bump on any change of content


def _positive(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise ConfigError(name, value, "must be a finite number > 0")


@dataclass(frozen=True)
class RouteConfig:
    """How a prior traversal is recorded. Every field is part of the cache key."""

    spacing: float = 0.5  # m of travelled (odometry) path between nodes
    goal_gap: float = 0.15  # m: a node this close to the goal node is dropped (a duplicate)
    noise_scale: float = 0.5  # the expert's executed-command noise, as a share of the
    #                           predictor data's OU noise (no bursts, no premature events)
    attempts: int = 3  # traversals tried (each with its own draw) before giving up
    # s the teach run may take, whatever the evaluated episode's timeout (a smoke run that
    # caps it still gets the same route)
    timeout_s: float = 120.0

    def __post_init__(self) -> None:
        _positive("spacing", self.spacing)
        _positive("goal_gap", self.goal_gap)
        _positive("timeout_s", self.timeout_s)
        if self.goal_gap >= self.spacing:
            raise ConfigError("goal_gap", self.goal_gap,
                              f"must stay below spacing {self.spacing}")
        if isinstance(self.noise_scale, bool) or not isinstance(self.noise_scale, int | float) \
                or not (math.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise ConfigError("noise_scale", self.noise_scale, "must be a finite number >= 0")
        if isinstance(self.attempts, bool) or not isinstance(self.attempts, int) or not (
                1 <= self.attempts <= 20):
            raise ConfigError("attempts", self.attempts, "must be an integer in [1, 20]")

    def to_dict(self) -> dict[str, Any]:
        return {"spacing": self.spacing, "goal_gap": self.goal_gap,
                "noise_scale": self.noise_scale, "attempts": self.attempts,
                "timeout_s": self.timeout_s}


DEFAULT_ROUTE = RouteConfig()


@dataclass(frozen=True)
class RouteStats:
    """How the traversal went (recorded with the route; figures, not inputs)."""

    attempt: int  # 0-based: which draw succeeded
    sim_s: float  # simulated duration of the traversal
    true_length: float  # m driven (ground truth)
    drift_m: float  # |odometry − truth| of the end pose (world frame, m)
    drift_yaw: float  # |odometry − truth| of the end heading (rad)
    goal_drift_m: float  # the goal node's position, odometry vs truth (world frame, m)
    end_gap_m: float  # |odometry end position − true goal| (m): drift plus stopping error
    odometry_errors: tuple[float, float, float]  # drawn scale, heading (rad/m), bias (rad/s)

    def to_dict(self) -> dict[str, Any]:
        return {"attempt": self.attempt, "sim_s": self.sim_s, "true_length": self.true_length,
                "drift_m": self.drift_m, "drift_yaw": self.drift_yaw,
                "goal_drift_m": self.goal_drift_m, "end_gap_m": self.end_gap_m,
                "odometry_errors": list(self.odometry_errors)}

    @staticmethod
    def from_dict(d: Any) -> RouteStats:
        if not isinstance(d, dict):
            raise InvalidValue("stats", d, "must be an object")
        try:
            errs = [float(v) for v in d["odometry_errors"]]
            if len(errs) != 3:
                raise InvalidValue("stats.odometry_errors", errs, "need 3 numbers")
            return RouteStats(int(d["attempt"]), float(d["sim_s"]), float(d["true_length"]),
                              float(d["drift_m"]), float(d["drift_yaw"]),
                              float(d["goal_drift_m"]), float(d["end_gap_m"]),
                              (errs[0], errs[1], errs[2]))
        except (KeyError, TypeError, ValueError) as err:
            raise InvalidValue("stats", d, f"malformed ({err!r})") from None


@dataclass(frozen=True)
class RouteNode:
    """One node, as a reader needs it (views of the route's arrays)."""

    index: int
    rgb: U8  # (H, W, 3)
    depth: F32  # (H, W)
    pose: tuple[float, float, float]  # traversal's odometry frame
    mode: Mode  # required from this node on
    last: bool


@dataclass(frozen=True, eq=False)
class Route:
    """The nodes of one episode's prior traversal, oldest first; ``route.node(i)`` reads one."""

    episode_id: str
    rgb: U8  # (N, H, W, 3) uint8
    depth: F32  # (N, H, W) float32
    poses: F64  # (N, 3) x, y, yaw in the traversal's odometry frame
    modes: tuple[Mode, ...]  # (N,) mode required from each node on
    true_poses: F64  # (N, 3) world frame, privileged (plots, measurements)
    stats: RouteStats

    def __post_init__(self) -> None:
        object.__setattr__(self, "rgb", frozen_array("rgb", self.rgb, np.uint8, 4))
        object.__setattr__(self, "depth", frozen_array("depth", self.depth, np.float32, 3))
        object.__setattr__(self, "poses", frozen_array("poses", self.poses, np.float64, 2))
        object.__setattr__(self, "true_poses",
                           frozen_array("true_poses", self.true_poses, np.float64, 2))
        n = len(self.modes)
        if n < 1:
            raise InvalidValue("modes", self.modes, "a route has at least one node")
        if not all(m in MODES for m in self.modes):
            raise InvalidValue("modes", self.modes, "must be Mode values")
        if self.rgb.shape[0] != n or self.rgb.shape[3] != 3:
            raise ShapeError("rgb", self.rgb.shape, f"must be ({n}, H, W, 3)")
        if self.depth.shape != self.rgb.shape[:3]:
            raise ShapeError("depth", self.depth.shape, f"must be {self.rgb.shape[:3]}")
        for name in ("poses", "true_poses"):
            if getattr(self, name).shape != (n, 3):
                raise ShapeError(name, getattr(self, name).shape, f"must be ({n}, 3)")
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.poses[:, :2], axis=0).T))])
        arc.flags.writeable = False
        object.__setattr__(self, "_arc", arc)

    @property
    def n(self) -> int:
        return len(self.modes)

    @property
    def arc(self) -> F64:
        """(N,) arc length of each node along the route (odometry frame, m)."""
        out: F64 = object.__getattribute__(self, "_arc")
        return out

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    def node(self, i: int) -> RouteNode:
        if not 0 <= i < self.n:
            raise InvalidValue("index", i, f"must lie in [0, {self.n})")
        x, y, yaw = (float(v) for v in self.poses[i])
        return RouteNode(i, self.rgb[i], self.depth[i], (x, y, yaw), self.modes[i],
                         i == self.n - 1)

    def same_as(self, other: Route) -> bool:
        """Identical content (arrays bit for bit), the recording stats included."""
        return (self.episode_id == other.episode_id and self.modes == other.modes
                and self.stats == other.stats
                and all(np.array_equal(getattr(self, k), getattr(other, k))
                        for k in ("rgb", "depth", "poses", "true_poses")))

    def arrays(self) -> dict[str, np.ndarray]:
        """What the cache stores (modes as int8 indices into `MODES`)."""
        return {"rgb": self.rgb, "depth": self.depth, "poses": self.poses,
                "true_poses": self.true_poses,
                "modes": np.array([m.index for m in self.modes], np.int8)}

    @staticmethod
    def from_arrays(episode_id: str, arrays: dict[str, np.ndarray], stats: RouteStats) -> Route:
        """The inverse of `arrays`; raises `InvalidValue` on anything that does not fit."""
        modes_raw = arrays["modes"]
        if modes_raw.ndim != 1 or modes_raw.dtype.kind not in "iu" or (
                modes_raw.size and not (modes_raw.min() >= 0 and modes_raw.max() < len(MODES))):
            raise InvalidValue("modes", modes_raw.dtype, "must be indices into MODES")
        return Route(episode_id, arrays["rgb"], arrays["depth"], arrays["poses"],
                     tuple(MODES[int(i)] for i in modes_raw), arrays["true_poses"], stats)
