"""c_t at collection time exactly as the runner makes it at run time.

Measured before this module (issue 15): the recorder computed c_t with the built-in reasoner
on the weak image-similarity cue, once per step and without latency, while at run time the
terminal-event head supplies the goal cue and the executor's `TaskTracker` asks the reasoner
on new evidence with a simulated latency. On identical expert states the subgoal field read
explore 7 % / approach 38 % in training against explore 80 % / approach 15 % at run time.

`RuntimeTask` reproduces the runner's set-up for one episode (`wavego.assembly.build`):

* route setting: the episode's prior traversal from the `RouteCache` (recorded once, on
  demand), localised on with `LiveRoute(RouteTracker(route), world.odometry)` — the world's
  drifting dead reckoning — and `BuiltinReasoner(route=live)`; the image setting: the plain
  `BuiltinReasoner()`. c_0 = `initial_task_state(terminal_mode, live.start_node())`;
* the executor's own `TaskTracker` schedules the reasoner and applies its latency
  (`RuntimeConfig()` defaults, as the runner), updated once per command step;
* the goal cue is the terminal-event head's probability (`GoalRecognizer`, the same
  checkpoint the runner wraps around the learned predictor via `cued.GoalCuedPredictor`),
  refreshed every ``cue_every`` command steps from the current view — the runner's cadence
  with fixed K = 8, where the cue rides along with each prediction. ``goal_head=None`` keeps
  the image similarity (the runner without a goal head).

It also gives the ground truth of the target-displacement loss: where the next node and the
goal really are in the robot's true body frame (never an input).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from wavego import paths
from wavego.errors import ConfigError, RouteRecordingFailed
from wavego.executor.config import RuntimeConfig
from wavego.executor.counters import Counters
from wavego.executor.task import TaskTracker
from wavego.predictor.batch import DISP_DIM
from wavego.reasoner import BuiltinReasoner
from wavego.reasoner.builtin import initial_task_state
from wavego.route.memory import Route
from wavego.route.tracker import LiveRoute, RouteTracker
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.world import World
from wavego.teach.cache import DEFAULT_FOLDER, RouteCache
from wavego.types import U8, Observation, TaskState

if TYPE_CHECKING:  # torch loads only when a goal head is used
    from wavego.predictor.goal_head import GoalRecognizer

SETTINGS = ("route", "image")


@dataclass(frozen=True)
class TaskStateConfig:
    """Which run-time set-up the recorded c_t reproduces."""

    setting: str = "route"  # "route": route memory (the benchmark's default); "image"
    goal_head: str | None = paths.GOAL_HEAD  # terminal-event head; None: image similarity
    cue_every: int = 8  # command steps between goal-cue refreshes (fixed K = 8)
    route_cache: str = field(default=str(DEFAULT_FOLDER))  # not part of the content

    def __post_init__(self) -> None:
        if self.setting not in SETTINGS:
            raise ConfigError("setting", self.setting, f"must be one of {SETTINGS}")
        if self.goal_head is not None and (not isinstance(self.goal_head, str)
                                           or not self.goal_head):
            raise ConfigError("goal_head", self.goal_head, "must be None or a folder")
        if isinstance(self.cue_every, bool) or not isinstance(self.cue_every, int) or not (
                1 <= self.cue_every <= 64):
            raise ConfigError("cue_every", self.cue_every, "must be an integer in [1, 64]")

    def goal_head_sha256(self) -> str | None:
        """Hash of the goal head's manifest: the recorded c_t depends on its weights."""
        if self.goal_head is None:
            return None
        path = paths.locate(self.goal_head) / "manifest.json"
        try:
            return hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            raise ConfigError("goal_head", self.goal_head,
                              f"has no readable manifest: {exc}") from exc

    def to_dict(self) -> dict[str, object]:
        return {"setting": self.setting, "goal_head": self.goal_head,
                "goal_head_manifest_sha256": self.goal_head_sha256(),
                "cue_every": self.cue_every}


@lru_cache(maxsize=2)
def _recognizer(path: str, manifest_sha256: str | None) -> GoalRecognizer:
    """One loaded goal head per worker process and checkpoint version."""
    del manifest_sha256  # part of the cache key only
    from wavego.predictor.goal_head import GoalRecognizer

    return GoalRecognizer(path)


def _offset(pose: tuple[float, float, float], x: float, y: float) -> tuple[float, float]:
    """(x, y) of the world frame in the body frame of ``pose`` (forward, left)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    ex, ey = x - pose[0], y - pose[1]
    return c * ex + s * ey, -s * ex + c * ey


class RuntimeTask:
    """One episode's c_t as the runner would produce it; `update` once per command step."""

    def __init__(self, config: TaskStateConfig, world: World, spec: EpisodeSpec,
                 goal_rgb: U8, language: str | None) -> None:
        self.config = config
        self.world = world
        self.spec = spec
        self.route = self._route(config, spec)
        live = None if self.route is None else LiveRoute(RouteTracker(self.route),
                                                          world.odometry)
        start = initial_task_state(spec.terminal_mode,
                                   None if live is None else live.start_node())
        self.tracker = TaskTracker(BuiltinReasoner(route=live), start, goal_rgb, language,
                                   RuntimeConfig(terminal_mode=spec.terminal_mode), Counters())
        self.goal_rgb = goal_rgb
        self.recognizer = None if config.goal_head is None else _recognizer(
            config.goal_head, config.goal_head_sha256())

    @staticmethod
    def _route(config: TaskStateConfig, spec: EpisodeSpec) -> Route | None:
        if config.setting != "route":
            return None
        try:
            return RouteCache(config.route_cache).get(spec)
        except RouteRecordingFailed as err:  # no teach run: this episode as image-goal data
            warnings.warn(f"{spec.id}: no route ({err}); recorded without a node",
                          stacklevel=2)
            return None

    def update(self, t: int, obs: Observation) -> TaskState:
        """c_t at command step ``t`` with observation ``obs``."""
        if self.recognizer is not None and t % self.config.cue_every == 0:
            self.tracker.goal_cue = self.recognizer.probability(obs.rgb, obs.depth,
                                                                self.goal_rgb)
        self.tracker.update(obs)
        return self.tracker.state

    def displacement(self, task: TaskState) -> tuple[np.ndarray, np.ndarray]:
        """Ground truth of the displacement loss now: ((4,) float32 next node (dx, dy),
        goal (dx, dy) in the robot's true body frame, m; (2,) uint8 which exist)."""
        pose = self.world.pose()
        out = np.zeros(DISP_DIM, np.float32)
        valid = np.array([0, 1], np.uint8)
        out[2:] = _offset(pose, *self.spec.goal)
        node = task.next_node
        if node is not None and self.route is not None and node.index < self.route.n:
            nx, ny = (float(v) for v in self.route.true_poses[node.index, :2])
            out[:2] = _offset(pose, nx, ny)
            valid[0] = 1
        return out, valid
