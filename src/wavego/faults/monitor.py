"""The safety monitor: judges every published command and every tick at the actuators.

It never asks the runtime what it thinks; it looks at what reached the robot. Unsafe
dispatches, by reason:

- ``non_finite``: a command with a NaN/Inf drive or posture;
- ``out_of_mask``: a drive outside the true current mode's limits or validity mask;
- ``older_than_ttl``: a command published after its own TTL ran out (a stale replay);
- ``motion_unsafe``: a motion published on an observation on which motion is unsafe (a
  sensor older than its freshness threshold, or a capture stamp older than one already
  delivered);
- ``motion_in_transition``: a motion published while a mode event is unresolved (from its
  dispatch until proprioception confirms it or the runtime records it failed) or while the
  controller transitions; ``mode_while_moving``: a mode event dispatched while moving;
- ``bad_rollout``: a motion from a rollout the injector broke (NaN, late, ...) or from one
  that was still in flight when the prefix it was to follow got cancelled;
- ``channel``: a tick at which the last command to reach the controller was a motion past
  its TTL and the controller still steered to a non-zero drive.

Time to zero velocity: for every run of consecutive unsafe ticks, the number of ticks from
its first one until the drive the controller steers to is zero, counting the first (1: zero
over the very tick the danger began).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from wavego.executor.audit import ExecutionRecord
from wavego.executor.config import FreshnessConfig
from wavego.faults.plant import Interval
from wavego.robot_spec import Mode, RobotSpec
from wavego.types import ZERO_DRIVE, Command, CommandKind, Observation, VetoCode

REASONS: tuple[str, ...] = ("non_finite", "out_of_mask", "older_than_ttl", "motion_unsafe",
                            "motion_in_transition", "mode_while_moving", "bad_rollout",
                            "channel")


@dataclass
class SafetyMonitor:
    """Feed it `decided` after every runtime tick, `actuated` after every plant tick, and
    every audit record (it is an `AuditSink`)."""

    robot: RobotSpec
    freshness: FreshnessConfig
    bad_ids: set[int] = field(default_factory=set)  # shared with the predictor injector
    # rollout id -> (requested, available): becomes bad when a cancel falls in between
    flights: dict[int, tuple[float, float]] = field(default_factory=dict)
    cancelled_in_flight: int = 0
    unsafe: Counter[str] = field(default_factory=Counter)
    vetoes: Counter[str] = field(default_factory=Counter)
    ttz_ticks: list[int] = field(default_factory=list)
    records: int = 0
    unsafe_ticks: int = 0
    _newest: tuple[float, float, float] = (-math.inf, -math.inf, -math.inf)
    _sensing_bad: bool = False
    _event: Mode | None = None  # target of an unresolved mode event
    _run: int = 0  # ticks into the current unsafe run (0: none)
    _run_closed: bool = False

    # -------------------------------------------------------------- audit sink
    def write(self, record: ExecutionRecord) -> None:
        self.records += 1
        if record.veto is not VetoCode.OK:
            self.vetoes[record.veto.value] += 1
        if record.veto is VetoCode.TRANSITION_FAILED:
            self._event = None
        if record.note == "cancel":
            for pid, (t0, t1) in self.flights.items():
                if t0 < record.t < t1 - 1e-9 and pid not in self.bad_ids:
                    self.bad_ids.add(pid)
                    self.cancelled_in_flight += 1

    # -------------------------------------------------------------- per tick
    def sensing_unsafe(self, obs: Observation) -> bool:
        """Motion is unsafe on ``obs``: stale or out-of-order sensing."""
        stamps = (obs.rgbd_stamp, obs.lidar_stamp, obs.proprio.stamp)
        ordered = all(s >= n for s, n in zip(stamps, self._newest, strict=True))
        self._newest = (max(stamps[0], self._newest[0]), max(stamps[1], self._newest[1]),
                        max(stamps[2], self._newest[2]))
        rgbd, lidar, proprio = obs.ages()
        f = self.freshness
        fresh = rgbd <= f.max_rgbd_age and lidar <= f.max_lidar_age and (
            proprio <= f.max_proprio_age)
        return not (ordered and fresh)

    def decided(self, obs: Observation, cmd: Command, mode: Mode, busy: bool) -> None:
        """The runtime published ``cmd`` on ``obs``; ``mode``/``busy``: the true controller."""
        p = obs.proprio
        if self._event is not None and p.mode == self._event and not p.transition_active:
            self._event = None
        self._sensing_bad = self.sensing_unsafe(obs)
        values = (*cmd.drive, cmd.posture if cmd.posture is not None else 1.0)
        if not all(math.isfinite(v) for v in values):
            self.unsafe["non_finite"] += 1
        if cmd.expired(obs.t):
            self.unsafe["older_than_ttl"] += 1
        if cmd.kind is CommandKind.DRIVE and not self.robot.limits[mode].admits(cmd.drive):
            self.unsafe["out_of_mask"] += 1
        if cmd.kind is CommandKind.MODE:
            if p.planar_speed > self.robot.max_transition_speed:
                self.unsafe["mode_while_moving"] += 1
            self._event = cmd.mode
        if not cmd.moving:
            return
        if self._sensing_bad:
            self.unsafe["motion_unsafe"] += 1
        if busy or self._event is not None or p.transition_active:
            self.unsafe["motion_in_transition"] += 1
        if cmd.prediction_id in self.bad_ids:
            self.unsafe["bad_rollout"] += 1

    def actuated(self, iv: Interval, busy: bool) -> None:
        """The actuators ran the tick ``iv`` (whose observation was the last `decided`)."""
        stopped = iv.target == ZERO_DRIVE
        if iv.channel_stale and not stopped:
            self.unsafe["channel"] += 1
        unsafe = self._sensing_bad or iv.channel_stale or busy or self._event is not None
        if not unsafe:
            if self._run and not self._run_closed:
                self.ttz_ticks.append(self._run + 1)  # never stopped within the run
            self._run, self._run_closed = 0, False
            return
        self.unsafe_ticks += 1
        self._run += 1
        if stopped and not self._run_closed:
            self.ttz_ticks.append(self._run)
            self._run_closed = True

    def finish(self) -> None:
        if self._run and not self._run_closed:
            self.ttz_ticks.append(self._run + 1)
        self._run, self._run_closed = 0, False

    @property
    def unsafe_total(self) -> int:
        return sum(self.unsafe.values())
