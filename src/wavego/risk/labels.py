"""Failure events F_{t+j} (eq:step-risk) from the simulator's ground truth.

A failure event follows command j of the prefix started at replanning time t (j = 1..H,
command step j covers controller ticks ``(i, i + 5j]`` after the tick ``i`` of t):

* **collision** — a new contact starts during step j (the world's tally counts each
  continuous contact once until separation);
* **invalid mode transition** — a dispatched transition fails during step j (instability,
  head strike) or the controller refuses a mode event that is not an edge of the graph;
* **sustained lack of goal progress** — for j >= ``stall_window``: over the last
  ``stall_window`` command steps of the prefix (steps ``j − W + 1 .. j``) the robot's
  goal cost-to-go (the mode-aware planner's cost field from the goal, metres weighted by the
  clearance cost) fell by less than ``min_progress``.

The thresholds live in `FailureConfig`, frozen before any calibration and printed by the
calibration report. Outcomes are read on the world timeline: when the e-stop cuts a prefix,
the executor keeps running (stop, re-sense, replan) and what happens in the following
command steps is still the outcome of having started this prefix at t. Steps past the end of
the episode are unobserved (censored).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

from wavego.errors import ConfigError, InfeasibleEpisode
from wavego.robot_spec import MODES
from wavego.sim.planner import DEFAULT_PLANNER, ModeAwarePlanner
from wavego.sim.scene import Scene
from wavego.types import F64, HORIZON

CAUSE_COLLISION = 1
CAUSE_STALL = 2
CAUSE_TRANSITION = 4
CAUSES = {"collision": CAUSE_COLLISION, "stall": CAUSE_STALL, "transition": CAUSE_TRANSITION}


@dataclass(frozen=True)
class FailureConfig:
    """Thresholds of the failure events, fixed before calibration (see the module doc)."""

    stall_window: int = 8  # command steps (0.8 s)
    min_progress: float = 0.05  # m of goal cost-to-go over the window
    ticks_per_step: int = 5  # controller ticks per command step (0.1 s / 0.02 s)
    collisions: bool = True
    transitions: bool = True

    def __post_init__(self) -> None:
        for name in ("stall_window", "ticks_per_step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 64:
                raise ConfigError(name, value, "must be an integer in 1..64")
        if not (math.isfinite(self.min_progress) and self.min_progress >= 0):
            raise ConfigError("min_progress", self.min_progress, "must be finite and >= 0")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> FailureConfig:
        try:
            return FailureConfig(**d)
        except TypeError as exc:
            raise ConfigError("failure", d, f"not a FailureConfig: {exc}") from exc


class GoalCost:
    """Cost-to-go to the goal at any point: the planner's cost field from the goal (any mode),
    extended into obstacles and their inflation by the nearest reachable cell plus the
    straight distance to it (a robot pressed against a wall still has a finite distance)."""

    def __init__(self, scene: Scene, goal: tuple[float, float]) -> None:
        grid = scene.rasterize(DEFAULT_PLANNER.res)
        planner = ModeAwarePlanner(grid)
        field = None
        for mode in MODES:
            try:
                field = planner.cost_field(goal, mode)
                break
            except InfeasibleEpisode:
                continue
        self._res = grid.res
        self._origin = grid.origin
        ny, nx = grid.shape
        if field is None or not bool(np.isfinite(field).any()):
            self._field: F64 | None = None
            self._goal = goal
            return
        finite = np.isfinite(field)
        dist, (iy, ix) = distance_transform_edt(~finite, return_indices=True)
        self._field = np.asarray(field[iy, ix] + dist * grid.res, dtype=np.float64)
        self._shape = (ny, nx)
        self._goal = goal

    def __call__(self, x: float, y: float) -> float:
        if self._field is None:
            return math.dist((x, y), self._goal)
        ny, nx = self._shape
        ix = min(max(int((x - self._origin[0]) / self._res), 0), nx - 1)
        iy = min(max(int((y - self._origin[1]) / self._res), 0), ny - 1)
        return float(self._field[iy, ix])


@dataclass(frozen=True, eq=False)
class Timeline:
    """Per-tick ground truth of one episode: index n is the world after loop iteration n.

    ``collisions`` and ``transition_faults`` are cumulative counts; ``goal_cost`` the
    cost-to-go of the true pose."""

    collisions: np.ndarray  # (T,) int64
    transition_faults: np.ndarray  # (T,) int64
    goal_cost: np.ndarray  # (T,) float64


def prefix_outcome(timeline: Timeline, tick: int, cfg: FailureConfig,
                   horizon: int = HORIZON) -> tuple[np.ndarray, np.ndarray]:
    """(cause bits (H,) uint8, observed (H,) bool) of the prefix decided at loop iteration
    ``tick``: bit set at j−1 when F_{t+j} holds for that cause; unobserved past the end."""
    n = len(timeline.goal_cost)
    tps = cfg.ticks_per_step
    causes = np.zeros(horizon, np.uint8)
    observed = np.zeros(horizon, bool)
    for j in range(1, horizon + 1):
        end, start = tick + tps * j, tick + tps * (j - 1)
        if end >= n:
            break
        observed[j - 1] = True
        bits = 0
        if cfg.collisions and timeline.collisions[end] > timeline.collisions[start]:
            bits |= CAUSE_COLLISION
        if cfg.transitions and timeline.transition_faults[end] > (
                timeline.transition_faults[start]):
            bits |= CAUSE_TRANSITION
        if j >= cfg.stall_window:
            before = timeline.goal_cost[tick + tps * (j - cfg.stall_window)]
            if before - timeline.goal_cost[end] < cfg.min_progress:
                bits |= CAUSE_STALL
        causes[j - 1] = bits
    return causes, observed


def first_failure(causes: np.ndarray, observed: np.ndarray) -> tuple[int, int]:
    """(j of the first failure or 0 when none was observed, number of observed steps)."""
    hits = np.flatnonzero((causes != 0) & observed)
    return (int(hits[0]) + 1 if hits.size else 0), int(observed.sum())


def failed_within(fail_j: np.ndarray, n_obs: np.ndarray, k: int) -> tuple[np.ndarray,
                                                                        np.ndarray]:
    """Observed failure-within-k and whether it is known: a failure at j <= k is known; no
    failure is known only when the first k steps were all observed."""
    y = (fail_j >= 1) & (fail_j <= k)
    known = y | (n_obs >= k)
    return y, known
