"""Record an episode's prior traversal: the run the route memory remembers.

Not the evaluated run: the privileged expert (`wavego.sim.expert.Expert`) drives the episode's
scene *without its movers* from the episode's start to its goal, with mild executed-command
noise (`wavego.sim.noise`, OU only, no bursts or premature events), so the traversal is
a plausible teach run, not the planner's path. Its own odometry (its own drift draw) gives
the node poses, exactly what a robot that taught the route would have stored.

Nodes: the first camera frame (the start), then a frame whenever the odometry has travelled
`RouteConfig.spacing` since the last node or the settled mode differs from the last node's.
Each node's image is a delivered camera frame and its pose the odometry *at that frame's
capture stamp*, so image and pose agree. Frames stop once the expert is at the goal (turning
to the goal heading and the terminal posture make no new places). The last node is the goal:
its image is the episode's goal image (the one every method is given, so the route setting
adds no second, different picture of the goal and the terminal-event head sees what it was
trained on), its pose that of the goal-image pose in the traversal's odometry frame (the end
pose's odometry composed with the short true offset from the end pose to the goal-image
pose), its mode the terminal mode if the episode asks for one, else the last stretch's.

Deterministic from the episode alone: the generator is keyed by a sha256 of the episode's
static fields (`route_basis`) and the attempt number; never by Python's ``hash()``.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego._angles import wrap
from wavego.errors import RouteRecordingFailed
from wavego.robot_spec import Mode
from wavego.route.memory import DEFAULT_ROUTE, Route, RouteConfig, RouteStats
from wavego.sim.config import SimConfig
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.expert import Expert, Phase
from wavego.sim.noise import CommandNoise, NoiseConfig
from wavego.sim.odometry import in_frame
from wavego.sim.rollout import to_env_action
from wavego.sim.world import World

Pose = tuple[float, float, float]
_STAMP_EPS = 1e-6


def route_basis(episode: EpisodeSpec) -> dict[str, Any]:
    """The fields a traversal depends on: the episode without its id, suite and movers
    (recorded without movers, ``id`` and ``dynamic_ood`` episodes on one layout share it) and
    without its timeout (the teach run has its own, `RouteConfig.timeout_s`)."""
    d = episode.to_dict()
    for key in ("id", "suite", "obstacles", "timeout_s"):
        d.pop(key)
    return d


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def route_seed(episode: EpisodeSpec) -> int:
    """A stable 63-bit seed from the episode's static fields (the same on every machine)."""
    digest = hashlib.sha256(canonical_json(route_basis(episode)).encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def compose(a: Pose, b: Pose) -> Pose:
    """``b`` (in the frame of pose ``a``) in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


@dataclass
class _Sample:
    """What the world was at the end of one command step."""

    t: float
    odom: Pose
    true: Pose
    mode: Mode
    settled: bool  # no transition running


@dataclass
class _Node:
    rgb: np.ndarray
    depth: np.ndarray
    odom: Pose
    true: Pose
    mode: Mode


class _Recorder:
    """Turns delivered frames into nodes (see the module docstring)."""

    def __init__(self, spacing: float, start: _Sample) -> None:
        self.spacing = spacing
        self.samples: list[_Sample] = [start]
        self._times: list[float] = [start.t]
        self.nodes: list[_Node] = []
        self._last_stamp = -math.inf
        self._since = 0.0
        self._prev: Pose | None = None

    def sample(self, world: World) -> None:
        tr = world.controller.transition
        self.samples.append(_Sample(world.time, world.odometry(), world.pose(), world.mode,
                                    tr is None))
        self._times.append(world.time)

    def _at(self, stamp: float) -> _Sample:
        """The sample at ``stamp`` (the latest one not after it)."""
        k = bisect.bisect_right(self._times, stamp + _STAMP_EPS) - 1
        return self.samples[max(k, 0)]

    def frame(self, obs: dict[str, Any]) -> None:
        stamp = float(obs["stamps"][0])
        if stamp <= self._last_stamp + _STAMP_EPS:
            return  # no new frame
        self._last_stamp = stamp
        s = self._at(stamp)
        if self._prev is not None:
            self._since += math.dist(self._prev[:2], s.odom[:2])
        self._prev = s.odom
        if not s.settled:
            return
        if (not self.nodes or self._since >= self.spacing
                or s.mode is not self.nodes[-1].mode):
            self.nodes.append(_Node(obs["rgb"].copy(), obs["depth"].copy(), s.odom, s.true,
                                    s.mode))
            self._since = 0.0


def _noise(config: RouteConfig) -> NoiseConfig:
    return NoiseConfig(scale=config.noise_scale, burst_prob=0.0, clean_episode_prob=0.0,
                       premature_prob=0.0, stand_under_barrier_prob=0.0)


def _traverse(episode: EpisodeSpec, config: RouteConfig, sim_config: SimConfig | None,
              attempt: int) -> Route | str:
    """One traversal; the route, or why it failed."""
    rng = np.random.default_rng([route_seed(episode), attempt])
    spec = dataclasses.replace(episode, obstacles=(), timeout_s=config.timeout_s)
    env = ImageNavEnv(config=sim_config)
    obs, _ = env.reset(seed=int(rng.integers(2**31)), options={"episode": spec})
    world = env.world
    if world is None:  # reset always builds one; keeps the type checker honest
        raise RuntimeError("env.reset() built no world")
    goal_rgb = obs["goal_rgb"].copy()  # rendered before the robot moved: the episode's image
    goal_depth = world.render_view(spec.goal_image_pose)[1].copy()
    expert = Expert(world, spec)
    noise = CommandNoise(_noise(config), rng)
    # the warm-up frame was captured at t = 0, before the odometry moved: the start
    rec = _Recorder(config.spacing, _Sample(0.0, (0.0, 0.0, 0.0), spec.start, spec.start_mode,
                                            True))
    rec.sample(world)
    rec.frame(obs)
    while True:
        act = expert.act()
        lim = world.cfg.controller.robot.limits[world.mode]
        driving = act.phase is Phase.DRIVE and not world.controller.busy
        drive, _ = noise.perturb(act.drive, lim, driving)
        obs, _, terminated, truncated, _ = env.step(
            to_env_action(dataclasses.replace(act, drive=drive), lim.nominal_height))
        if terminated or truncated:
            break
        rec.sample(world)
        if act.phase is not Phase.TERMINAL:
            rec.frame(obs)
    metrics = env.metrics()
    if not metrics.success:
        return (f"attempt {attempt}: expert {'timed out' if truncated else 'failed'} "
                f"{metrics.final_goal_distance:.2f} m from the goal")
    return _assemble(episode, world, rec, goal_rgb, goal_depth, config, attempt,
                     metrics.path_length)


def _assemble(episode: EpisodeSpec, world: World, rec: _Recorder, goal_rgb: np.ndarray,
              goal_depth: np.ndarray, config: RouteConfig, attempt: int,
              true_length: float) -> Route:
    """Nodes plus the goal node, and the traversal's figures."""
    end_true, end_odom = world.pose(), world.odometry()
    goal_pose = episode.goal_image_pose
    goal_odom = compose(end_odom, in_frame(end_true, goal_pose))
    # the start stays even if it were next to the goal: a robot starts on node 0
    nodes = rec.nodes[:1] + [n for n in rec.nodes[1:]
                             if math.dist(n.odom[:2], goal_odom[:2]) >= config.goal_gap]
    last_mode = episode.terminal_mode or nodes[-1].mode
    nodes.append(_Node(goal_rgb, goal_depth, goal_odom, goal_pose, last_mode))
    odom_world = compose(episode.start, end_odom)
    errs = world.odom.errors
    stats = RouteStats(
        attempt=attempt, sim_s=round(world.time, 6), true_length=true_length,
        drift_m=math.dist(odom_world[:2], end_true[:2]),
        drift_yaw=abs(wrap(odom_world[2] - end_true[2])),
        goal_drift_m=math.dist(compose(episode.start, goal_odom)[:2], episode.goal),
        end_gap_m=math.dist(odom_world[:2], episode.goal),
        odometry_errors=(errs.scale, errs.heading_per_m, errs.gyro_bias))
    return Route(
        episode.id, np.stack([n.rgb for n in nodes]),
        np.stack([n.depth for n in nodes]).astype(np.float32),
        np.array([n.odom for n in nodes], np.float64), tuple(n.mode for n in nodes),
        np.array([n.true for n in nodes], np.float64), stats)


def record_route(episode: EpisodeSpec, config: RouteConfig = DEFAULT_ROUTE,
                 sim_config: SimConfig | None = None) -> Route:
    """The prior traversal of ``episode`` (see the module docstring); tries
    ``config.attempts`` draws and raises `RouteRecordingFailed` naming the episode when the
    expert reaches the goal in none of them."""
    reasons = []
    for attempt in range(config.attempts):
        out = _traverse(episode, config, sim_config, attempt)
        if isinstance(out, Route):
            return out
        reasons.append(out)
    raise RouteRecordingFailed(episode.id, "; ".join(reasons))
