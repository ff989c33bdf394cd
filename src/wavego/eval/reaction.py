"""Reaction latency (paper §Execution metrics), judged by the evaluator from ground truth.

"From the availability of an observation that invalidates pending commands to the publication
of a stop or replacement command." The runtime decides nothing here: at every controller tick
at which a new LiDAR scan or camera frame is delivered, the `ReactionMonitor` takes the drive
commands still pending in the prefix being executed (the current step's remaining hold, then
the later steps up to K_t or the prefix's first event), sweeps the true robot footprint along
them from the true pose, and asks the world's obstacle oracle whether it meets a true obstacle.
The first such tick opens an event; it closes at the first published command that is not a
moving drive of the same rollout (a stop, an event, or a replacement from a new rollout).

A runtime that interrupts often cancels before any reading makes the evaluator's exact check
fail (its own swept check is inflated by a margin): such a cancellation would open no event,
and its reaction would go unmeasured. So at every cancellation with no event open, the
commands it dropped are judged counterfactually against ground truth — swept from the true
pose with the movers on their true schedule, whatever ``Invalidation`` says — and when they
would have met an obstacle the cancellation is a *pre-empted* invalidation: an event answered
with latency 0 (the stop came before the reading that shows it), as the cancellation probes
count theirs (`wavego.eval.stopping`). Dropped commands that would have run clear count as
needless cancellations (``needless``, by the runtime's veto code: most are no obstacle
question at all — a task change when the route tracker moves on, an e-stop), not as events.

An event opened with the true footprint already on the obstacle (``at_contact``) is a
collision the runtime drove into, not a reading that invalidated pending commands: it is
recorded but kept out of the reaction latency (`reaction_latencies`), counted apart.

"Meets a true obstacle" is judged against the executor's own clearance specification
(``spec``, the run's `ClearanceConfig`): the footprint inflated by its margin, the pending
commands followed by its reaction time and braking distance — the same constraint the
runtime's swept check keeps, with ground truth (true pose, true geometry, true movers) in
place of what the robot senses, so runtime and evaluator differ only by perception. A robot
already closer than the margin to something is judged by the exact footprint and the commands
alone (the runtime, likewise, only stops motion that pushes deeper). ``spec=None`` judges the
exact footprint along the commands (no margin, no braking), the stricter reading that almost
never calls a cancelled prefix invalid: the runtime's inflated check cancels first.

What "invalidates" means in time is the evaluator's choice, kept explicit in ``Invalidation``:
``FROZEN`` (default) places the movers where they were at the delivered reading's capture —
what an ideal observation shows; ``SCHEDULED`` uses their true future schedule, as
`World.queued_commands_hit` does (invalid as soon as a future crossing is certain, even while
the mover is still out of sight).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from wavego.assembly.config import Invalidation
from wavego.executor.audit import ExecutionRecord
from wavego.executor.config import ClearanceConfig
from wavego.robot_spec import Mode
from wavego.sim.groundtruth import ObstacleOracle
from wavego.sim.world import World, mode_collision_mask
from wavego.types import Command, CommandKind, Drive, Observation


@dataclass(frozen=True)
class ReactionEvent:
    """One invalidation of pending commands and the runtime's response to it."""

    delivered_t: float  # availability of the invalidating reading (capture + latency)
    seen_t: float  # controller tick at which the runtime received it
    sensor: str  # "lidar" or "rgbd": which delivery triggered the check; "cancel": pre-empted
    prediction_id: int
    command_id: int
    hit_step: int  # index of the first pending command step that meets an obstacle
    pending_steps: int
    published_t: float | None  # publication of the stop or replacement (None: never)
    response: str | None  # "stop", "event" or "replacement"
    # the true footprint already met the obstacle at the robot's pose when the event opened:
    # a contact the runtime drove on into, not a new reading invalidating what was pending
    at_contact: bool = False
    # opened by the runtime's own cancellation: the dropped commands would have met an
    # obstacle (true schedule), no reading had yet shown it; answered at once (latency 0)
    preempted: bool = False

    @property
    def latency(self) -> float | None:
        return None if self.published_t is None else self.published_t - self.delivered_t

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["latency"] = self.latency
        return out


class CountingAudit:
    """An `AuditSink` tee that counts the dispatch and rejection records it forwards."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.dispatched = 0
        self.rejected = 0

    def write(self, record: ExecutionRecord) -> None:
        if record.rejected:
            self.rejected += 1
        else:
            self.dispatched += 1
        self.inner.write(record)


@dataclass
class _Open:
    event: ReactionEvent


class ReactionMonitor:
    """Opens and closes reaction events around each controller tick of a closed loop."""

    def __init__(self, world: World, invalidation: Invalidation = Invalidation.FROZEN,
                 spec: ClearanceConfig | None = None) -> None:
        self.world = world
        self._mode = invalidation
        self._spec = spec
        self._margin = 0.0 if spec is None else spec.margin
        self._inflated: ObstacleOracle | None = None  # movers on their schedule, built once
        self._masks: dict[Mode, np.ndarray] = {}
        self._lat = (world.cfg.sensors.lidar_latency_s, world.cfg.sensors.camera_latency_s)
        self._stamps = (-1.0, -1.0)
        self._open: _Open | None = None
        self.events: list[ReactionEvent] = []
        self.checks = 0
        # cancellations whose dropped commands would have run clear, by the runtime's veto
        self.needless: Counter[str] = Counter()
        self._tick: tuple[Command | None, tuple[tuple[Drive, float], ...]] = (None, ())

    def _mask(self, mode: Mode) -> np.ndarray:
        if mode not in self._masks:
            self._masks[mode] = mode_collision_mask(self.world.grid, mode)
        return self._masks[mode]

    # ------------------------------------------------------------------ per tick
    def observed(self, obs: Observation, last: Command | None,
                 pending: tuple[tuple[Drive, float], ...]) -> None:
        """After the plant delivered ``obs`` while ``last`` was the command being executed and
        ``pending`` (`Runtime.pending`, read before the runtime sees ``obs``) still to run."""
        self._tick = (last, pending)
        lidar_new = obs.lidar_stamp > self._stamps[0]
        rgbd_new = obs.rgbd_stamp > self._stamps[1]
        self._stamps = (obs.lidar_stamp, obs.rgbd_stamp)
        if self._open is not None or not (lidar_new or rgbd_new):
            return
        if last is None or not last.moving or not pending:
            return
        capture = max(obs.lidar_stamp if lidar_new else -1.0, obs.rgbd_stamp if rgbd_new else -1.0)
        sensor = "lidar" if lidar_new and obs.lidar_stamp >= capture else "rgbd"
        delivered = capture + (self._lat[0] if sensor == "lidar" else self._lat[1])
        self.checks += 1
        w = self.world
        hit = self._first_hit(self._oracle(capture, self._margin),
                              lambda: self._oracle(capture, 0.0), pending)
        if hit is None:
            return
        contact = w.oracle.pose_hits(w.pose(), w.mode, w.time)
        self._open = _Open(ReactionEvent(min(delivered, obs.t), obs.t, sensor,
                                         last.prediction_id, last.command_id, hit,
                                         len(pending), None, None, contact))

    def published(self, cmd: Command, cancel: str | None = None) -> None:
        """After the runtime published ``cmd`` in the same tick; ``cancel``: the veto code of
        the cancellation the runtime made in this tick, if it made one."""
        op = self._open
        if op is None:
            self._judge_cancel(cmd, cancel)
            return
        ev = op.event
        if cmd.kind is CommandKind.DRIVE and cmd.moving and cmd.prediction_id == ev.prediction_id:
            return
        self._close(cmd.stamp, _response(cmd))

    def _judge_cancel(self, cmd: Command, cancel: str | None) -> None:
        """With no event open: if ``cmd`` ended the moving rollout before its pending commands
        had run (a cancellation), judge what it dropped against the true schedule."""
        last, pending = self._tick
        if last is None or not last.moving or not pending:
            return
        if cmd.kind is CommandKind.DRIVE and cmd.prediction_id == last.prediction_id:
            return  # the prefix goes on
        if sum(seconds for _, seconds in pending) <= 1e-9:
            return  # the prefix ended by itself: nothing was dropped
        w = self.world
        hit = self._first_hit(self._scheduled(self._margin), lambda: w.oracle, pending)
        if hit is None:
            self.needless[cancel or "none"] += 1
            return
        contact = w.oracle.pose_hits(w.pose(), w.mode, w.time)
        self.events.append(ReactionEvent(cmd.stamp, cmd.stamp, "cancel", last.prediction_id,
                                         last.command_id, hit, len(pending), cmd.stamp,
                                         _response(cmd), contact, preempted=True))

    def finish(self) -> None:
        """At the end of the episode: an open event stays unanswered."""
        if self._open is not None:
            self._close(None, None)

    def _close(self, t: float | None, response: str | None) -> None:
        op = self._open
        if op is None:
            return
        ev = op.event
        self.events.append(dataclasses.replace(ev, published_t=t, response=response))
        self._open = None

    # ------------------------------------------------------------------ geometry
    def _first_hit(self, inflated: ObstacleOracle, exact: Callable[[], ObstacleOracle],
                   pending: tuple[tuple[Drive, float], ...]) -> int | None:
        """Index of the first pending command whose sweep breaks the specification (the
        braking tail counts as the last command); ``exact()`` gives the plain-footprint judge
        used when the robot already stands within the margin."""
        w = self.world
        pose, mode, t = w.pose(), w.mode, w.time
        if self._spec is None:
            return inflated.first_hit_timed(pose, mode, t, pending)
        if inflated.pose_hits(pose, mode, t):  # already closer than the margin
            return exact().first_hit_timed(pose, mode, t, pending)
        last = pending[-1][0]
        tail = self._spec.reaction_time + math.hypot(last[0], last[1]) / (
            2.0 * self._spec.braking_decel)
        hit = inflated.first_hit_timed(pose, mode, t, (*pending, (last, tail)))
        return None if hit is None else min(hit, len(pending) - 1)

    def _oracle(self, capture: float, margin: float) -> ObstacleOracle:
        """The judge of the pending commands: movers on their true schedule, or frozen where
        they were at ``capture``; the footprint inflated by ``margin`` on every side."""
        if self._mode is Invalidation.SCHEDULED:
            return self._scheduled(margin)
        w = self.world
        frozen = [(mv.radius, _Fixed(mv.position_at(capture))) for mv in w.movers]
        return self._build(frozen, margin)

    def _scheduled(self, margin: float) -> ObstacleOracle:
        w = self.world
        if margin == 0.0:
            return w.oracle
        if self._inflated is None:  # the margin is fixed for the monitor's life
            self._inflated = self._build([(mv.radius, mv.position_at) for mv in w.movers],
                                         margin)
        return self._inflated

    def _build(self, movers: list[Any], margin: float) -> ObstacleOracle:
        robot = self.world.cfg.controller.robot
        return ObstacleOracle(self.world.grid, self._mask, movers, robot.length + 2 * margin,
                              robot.width + 2 * margin)


def _response(cmd: Command) -> str:
    return ("stop" if cmd.kind is CommandKind.STOP else
            "event" if cmd.kind is not CommandKind.DRIVE else "replacement")


def reaction_latencies(events: list[dict[str, Any]]) -> list[float]:
    """The latencies the reaction metric pools: answered events not opened in contact
    (pre-empted ones at 0). Reads `ReactionEvent.to_dict` records; records written before
    ``at_contact`` existed count as not in contact."""
    return [float(e["latency"]) for e in events
            if e.get("latency") is not None and not e.get("at_contact", False)]


@dataclass(frozen=True)
class _Fixed:
    """A mover's position frozen at one instant (callable like `position_at`)."""

    xy: tuple[float, float]

    def __call__(self, t: float) -> tuple[float, float]:
        return self.xy


def p95(values: list[float]) -> float | None:
    """95th percentile (linear interpolation), None for no values."""
    if not values:
        return None
    return float(np.percentile(np.asarray(values, dtype=float), 95))
