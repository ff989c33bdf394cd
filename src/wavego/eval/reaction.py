"""Reaction latency (paper §Execution metrics), judged by the evaluator from ground truth.

"From the availability of an observation that invalidates pending commands to the publication
of a stop or replacement command." The runtime decides nothing here: at every controller tick
at which a new LiDAR scan or camera frame is delivered, the `ReactionMonitor` takes the drive
commands still pending in the prefix being executed (the current step's remaining hold, then
the later steps up to K_t or the prefix's first event), sweeps the true robot footprint along
them from the true pose, and asks the world's obstacle oracle whether it meets a true obstacle.
The first such tick opens an event; it closes at the first published command that is not a
moving drive of the same rollout (a stop, an event, or a replacement from a new rollout).

What "invalidates" means is the evaluator's choice, kept explicit in ``Invalidation``:
``FROZEN`` (default) places the movers where they were at the delivered reading's capture —
what an ideal observation shows; ``SCHEDULED`` uses their true future schedule, as
`World.queued_commands_hit` does (invalid as soon as a future crossing is certain, even while
the mover is still out of sight).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from wavego.assembly.config import Invalidation
from wavego.executor.audit import ExecutionRecord
from wavego.robot_spec import Mode
from wavego.sim.groundtruth import ObstacleOracle
from wavego.sim.world import World, mode_collision_mask
from wavego.types import Command, CommandKind, Drive, Observation


@dataclass(frozen=True)
class ReactionEvent:
    """One invalidation of pending commands and the runtime's response to it."""

    delivered_t: float  # availability of the invalidating reading (capture + latency)
    seen_t: float  # controller tick at which the runtime received it
    sensor: str  # "lidar" or "rgbd": which delivery triggered the check
    prediction_id: int
    command_id: int
    hit_step: int  # index of the first pending command step that meets an obstacle
    pending_steps: int
    published_t: float | None  # publication of the stop or replacement (None: never)
    response: str | None  # "stop", "event" or "replacement"
    # the true footprint already met the obstacle at the robot's pose when the event opened:
    # a contact the runtime drove on into, not a new reading invalidating what was pending
    at_contact: bool = False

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

    def __init__(self, world: World, invalidation: Invalidation = Invalidation.FROZEN) -> None:
        self.world = world
        self._mode = invalidation
        self._masks: dict[Mode, np.ndarray] = {}
        self._lat = (world.cfg.sensors.lidar_latency_s, world.cfg.sensors.camera_latency_s)
        self._stamps = (-1.0, -1.0)
        self._open: _Open | None = None
        self.events: list[ReactionEvent] = []
        self.checks = 0

    def _mask(self, mode: Mode) -> np.ndarray:
        if mode not in self._masks:
            self._masks[mode] = mode_collision_mask(self.world.grid, mode)
        return self._masks[mode]

    # ------------------------------------------------------------------ per tick
    def observed(self, obs: Observation, last: Command | None,
                 pending: tuple[tuple[Drive, float], ...]) -> None:
        """After the plant delivered ``obs`` while ``last`` was the command being executed and
        ``pending`` (`Runtime.pending`, read before the runtime sees ``obs``) still to run."""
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
        oracle = self._oracle(capture)
        w = self.world
        hit = oracle.first_hit_timed(w.pose(), w.mode, w.time, pending)
        if hit is None:
            return
        contact = oracle.pose_hits(w.pose(), w.mode, w.time)
        self._open = _Open(ReactionEvent(min(delivered, obs.t), obs.t, sensor,
                                         last.prediction_id, last.command_id, hit,
                                         len(pending), None, None, contact))

    def published(self, cmd: Command) -> None:
        """After the runtime published ``cmd`` in the same tick."""
        op = self._open
        if op is None:
            return
        ev = op.event
        if cmd.kind is CommandKind.DRIVE and cmd.moving and cmd.prediction_id == ev.prediction_id:
            return
        response = ("stop" if cmd.kind is CommandKind.STOP else
                    "event" if cmd.kind is not CommandKind.DRIVE else "replacement")
        self._close(cmd.stamp, response)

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
    def _oracle(self, capture: float) -> ObstacleOracle:
        """The judge of the pending commands: the world's own (true schedule) or one with the
        movers frozen where they were at ``capture``."""
        w = self.world
        if self._mode is Invalidation.SCHEDULED:
            return w.oracle
        frozen = [(mv.radius, _Fixed(mv.position_at(capture))) for mv in w.movers]
        return ObstacleOracle(w.grid, self._mask, frozen, w.cfg.controller.robot.length,
                              w.cfg.controller.robot.width)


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
