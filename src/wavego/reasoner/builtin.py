"""The built-in semantic reasoner: c_t from goal evidence, no VLM needed.

Goal evidence is the predictor's learned goal cue when the rollout carries one (the paper's
terminal-event annotation: "reaching a visually similar location" is not "completing the
task"), else the similarity of the current view to the goal image. The similarity alone is
weak on our scenes (rooms share palettes; measured: views far from the goal often score as
high as views at it), so it is the fallback, not the method.

It advances the next subgoal along the ordered dependencies of the task:
explore → approach → stop → (lower_posture, when the episode requires a terminal mode) → done.
Evidence s accumulates while the view matches the goal and decays otherwise; confidence κ
combines the current similarity with the accumulated evidence. It never jumps backwards
except approach → explore when the evidence has decayed away (the goal was lost).

Route setting (``route=``, a `wavego.route.tracker.LiveRoute` or anything with its
``locate``): the reasoner localises on the route memory at every update (the context has no
odometry, so it reads it through the route source) and c_t carries the next node
(`TaskState.next_node`); p is route progress; goal evidence counts only once the next node is
the route's last (the goal) or less than ``route_goal_window`` of route is left (odometry
drift) or, the goal registered, it lies that close in a straight line (a robot whose tracker
fell behind on the route), so a look-alike room on the way cannot stop the robot; once the
tracker has registered the goal node on a LiDAR scan (`RouteFix.registered`) the evidence is
the measured distance instead (within ``registered_radius``: 1, else 0); before that, an
odometry goal distance that has stayed within ``unmeasured_radius`` for
``unmeasured_dwell_s`` counts as 1 too (a robot on the goal whose view never registers). Then:
explore (following the route) → approach as soon as the goal is near (as above) → stop on the
goal evidence as above (the terminal-event head's cue, when the predictor has one) → as
above. There is no approach → explore: the route, not the view, says where the goal is.
Without a route the behaviour is exactly the image-goal one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wavego.errors import ConfigError
from wavego.executor.protocols import ReasonerContext
from wavego.reasoner.similarity import image_similarity
from wavego.robot_spec import Mode
from wavego.route.tracker import RouteFix, RouteSource
from wavego.types import NodeRef, Subgoal, TaskState


def task_chain(terminal_mode: Mode | None) -> tuple[Subgoal, ...]:
    """The ordered dependencies b of an image-goal episode."""
    if terminal_mode is None:
        return (Subgoal.EXPLORE, Subgoal.APPROACH, Subgoal.STOP, Subgoal.DONE)
    return (Subgoal.EXPLORE, Subgoal.APPROACH, Subgoal.STOP, Subgoal.LOWER_POSTURE, Subgoal.DONE)


def initial_task_state(terminal_mode: Mode | None, next_node: NodeRef | None = None
                       ) -> TaskState:
    """c_0: nothing seen yet, exploring; in the route setting pass the route's first next
    node (`LiveRoute.start_node`), so the first answer is not a task change."""
    return TaskState(0.0, 0.0, Subgoal.EXPLORE, 0.0, task_chain(terminal_mode), next_node)


@dataclass(frozen=True)
class BuiltinReasonerConfig:
    """Thresholds of the built-in reasoner (hand-set, documented, not learned)."""

    approach_similarity: float = 0.6  # view resembles the goal: start approaching
    goal_similarity: float = 0.85  # view matches the goal: goal region reached
    evidence_decay: float = 0.8  # per update while the view does not match
    min_evidence: float = 2.0  # s needed before stopping at the goal
    lost_evidence: float = 0.05  # below this while approaching: the goal is lost
    stop_speed: float = 0.05  # m/s: the robot counts as stopped
    # route setting: m of route left within which goal evidence counts even before the
    # tracker's next node is the last. The route and the robot each drift 0.3-0.8 m by the
    # goal (docs/route.md), so a robot standing on the goal can still be "one node short":
    # the reference predictor stood 2-4 cm from 5 id goals for the whole timeout
    route_goal_window: float = 1.5
    # route setting, once the tracker has matched the goal node to a LiDAR scan
    # (`RouteFix.registered`): the goal region is reached when the goal node is this close —
    # a measured distance (registration errs by ~1-2 cm, docs/route.md) replaces the cue.
    # The goal region's 0.5 m less a margin, as the reference predictor's privileged cue:
    # at 0.3 the reference stood 0.37-0.41 m from 3 of 12 id goals (clutter) for the timeout
    registered_radius: float = 0.45
    # route setting, the goal node not registered: the odometry's goal distance (dead
    # reckoning since the last correction) counts as goal evidence once it has stayed within
    # `unmeasured_radius` for `unmeasured_dwell_s` — a robot standing on the goal whose view
    # never registers and whose cue stays low otherwise waits for the timeout (calib-0072:
    # 0.00-0.07 m by odometry, 0.02 m true, for 22 s). Chosen on the 200 calib episodes: it
    # fires in 4, at 0.02-0.16 m true, 2 of them gained (docs/evaluation.md). None: no rule
    unmeasured_radius: float | None = 0.3
    unmeasured_dwell_s: float = 5.0

    def __post_init__(self) -> None:
        if not 0.0 < self.approach_similarity <= self.goal_similarity <= 1.0:
            raise ConfigError("approach_similarity/goal_similarity",
                              (self.approach_similarity, self.goal_similarity),
                              "need 0 < approach <= goal <= 1")
        if not 0.0 <= self.evidence_decay < 1.0:
            raise ConfigError("evidence_decay", self.evidence_decay, "must lie in [0, 1)")
        names = ["min_evidence", "lost_evidence", "stop_speed", "route_goal_window",
                 "registered_radius", "unmeasured_dwell_s"]
        if self.unmeasured_radius is not None:  # None: no dwell rule
            names.append("unmeasured_radius")
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not (math.isfinite(value) and value > 0):
                raise ConfigError(name, value, "must be positive")


class BuiltinReasoner:
    """Implements the `Reasoner` protocol from goal-image similarity and proprioception."""

    def __init__(self, config: BuiltinReasonerConfig | None = None, *,
                 route: RouteSource | None = None) -> None:
        self.config = config or BuiltinReasonerConfig()
        self.route = route
        self._dwell_since: float | None = None  # unregistered, odometry at the goal, since

    def update(self, context: ReasonerContext) -> TaskState:
        if self.route is not None:
            return self._update_on_route(context, self.route.locate(context.observation))
        cfg = self.config
        obs, prev = context.observation, context.previous
        chain = task_chain(context.terminal_mode)
        subgoal = prev.subgoal if prev.dependencies == chain else Subgoal.EXPLORE
        # goal evidence: the predictor's learned goal cue when it offers one, else the
        # (weak, hand-made) similarity of the current view to the goal image
        cue = context.goal_cue
        sim = (min(max(cue, 0.0), 1.0) if cue is not None and math.isfinite(cue)
               else image_similarity(obs.rgb, context.goal_image))
        if sim >= cfg.approach_similarity:
            evidence = prev.evidence + sim
        else:
            evidence = prev.evidence * cfg.evidence_decay
        subgoal = self._advance(subgoal, sim, evidence, context)
        index = chain.index(subgoal)
        progress = index / (len(chain) - 1)
        confidence = sim * (1.0 - math.exp(-evidence))
        if subgoal in (Subgoal.LOWER_POSTURE, Subgoal.DONE):
            confidence = max(confidence, prev.confidence)
        return TaskState(progress, evidence, subgoal, min(max(confidence, 0.0), 1.0), chain)

    def _update_on_route(self, context: ReasonerContext, fix: RouteFix) -> TaskState:
        cfg = self.config
        prev = context.previous
        chain = task_chain(context.terminal_mode)
        subgoal = prev.subgoal if prev.dependencies == chain else Subgoal.EXPLORE
        near = fix.last or fix.remaining <= cfg.route_goal_window or (
            fix.registered and fix.goal_distance <= cfg.route_goal_window)
        if fix.registered:  # the goal's position is measured
            sim = 1.0 if fix.goal_distance <= cfg.registered_radius else 0.0
        elif self._dwelt(near, fix, context.observation.t):
            sim = 1.0  # the odometry has said "at the goal" for unmeasured_dwell_s
        else:
            sim = self._goal_evidence(context) if near else 0.0
        if sim >= cfg.approach_similarity:
            evidence = prev.evidence + sim
        else:
            evidence = prev.evidence * cfg.evidence_decay
        if subgoal is Subgoal.EXPLORE and near:
            subgoal = Subgoal.APPROACH
        elif subgoal is not Subgoal.EXPLORE:
            subgoal = self._advance(subgoal, sim, evidence, context)
            if subgoal is Subgoal.EXPLORE:  # the evidence decayed: the route still says here
                subgoal = Subgoal.APPROACH
        confidence = sim * (1.0 - math.exp(-evidence))
        if subgoal in (Subgoal.LOWER_POSTURE, Subgoal.DONE):
            confidence = max(confidence, prev.confidence)
        progress = 1.0 if subgoal is Subgoal.DONE else fix.progress
        return TaskState(progress, evidence, subgoal, min(max(confidence, 0.0), 1.0), chain,
                         fix.node_ref())

    def _dwelt(self, near: bool, fix: RouteFix, t: float) -> bool:
        """Whether the unregistered goal distance has stayed within `unmeasured_radius`
        for `unmeasured_dwell_s` up to time ``t`` (the clock restarts when it leaves)."""
        r = self.config.unmeasured_radius
        if r is None or not (near and fix.goal_distance <= r):
            self._dwell_since = None
            return False
        if self._dwell_since is None:
            self._dwell_since = t
        return t - self._dwell_since >= self.config.unmeasured_dwell_s

    @staticmethod
    def _goal_evidence(context: ReasonerContext) -> float:
        cue = context.goal_cue
        return (min(max(cue, 0.0), 1.0) if cue is not None and math.isfinite(cue)
                else image_similarity(context.observation.rgb, context.goal_image))

    def _advance(self, u: Subgoal, sim: float, evidence: float, ctx: ReasonerContext) -> Subgoal:
        cfg = self.config
        p = ctx.observation.proprio
        if u is Subgoal.EXPLORE and sim >= cfg.approach_similarity:
            return Subgoal.APPROACH
        if u is Subgoal.APPROACH:
            if sim >= cfg.goal_similarity and evidence >= cfg.min_evidence:
                return Subgoal.STOP
            if evidence < cfg.lost_evidence:
                return Subgoal.EXPLORE
        if u is Subgoal.STOP and p.planar_speed <= cfg.stop_speed:
            return Subgoal.DONE if ctx.terminal_mode is None else Subgoal.LOWER_POSTURE
        if u is Subgoal.LOWER_POSTURE and not p.transition_active and p.mode == ctx.terminal_mode:
            return Subgoal.DONE
        return u
