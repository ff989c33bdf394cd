"""`Ros2Plant`: the executor's wall-clock plant over ROS 2 topics (rmw_zenoh wire format).

It subscribes the robot's sensor topics (`Ros2Topics`), keeps the latest valid message of
each, and on `observe` assembles an `Observation` at the wall-clock time now, each sensor
stamped from its message's header (ROS time, i.e. the system clock; both sides of loopback
share it). It never invents freshness: a topic that goes silent keeps its last stamp, so
its age grows and the executor's freshness check stops the robot. A message that does not
decode, has the wrong encoding or shape is dropped and counted (``bad_messages``), and the
previous one is kept (which then goes stale).

`send` publishes every tick: a drive command as ``cmd_vel``, a stop as zero ``cmd_vel``,
a posture or mode event once per command on its topic (with zero ``cmd_vel``). The robot's
own TTL watchdog stops it when the stream ends.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.deploy import ros2_wire as wire
from wavego.deploy._observe import Body, LastGood, assemble, wait_ready
from wavego.deploy.ros2_node import Ros2Node, Ros2Topics
from wavego.deploy.zenoh_link import PlantUnavailable, ZenohLink
from wavego.errors import InvalidValue
from wavego.robot_spec import Mode
from wavego.types import Command, CommandKind, Observation


@dataclass(frozen=True)
class _Rgbd:
    stamp: float
    rgb: np.ndarray
    depth: np.ndarray | None


@dataclass(frozen=True)
class _Scan:
    stamp: float
    ranges: np.ndarray
    max_range: float


@dataclass(frozen=True)
class _Odom:
    stamp: float
    pose: tuple[float, float, float]  # odom frame x, y, yaw
    twist: tuple[float, float, float]  # base_link vx, vy, wz
    height: float
    roll: float
    pitch: float


@dataclass(frozen=True)
class _ModeState:
    mode: Mode
    target: Mode | None


class Ros2Plant:
    """The deploy side of the wire. ``origin``: the system time (s) that is t = 0."""

    def __init__(self, link: ZenohLink, topics: Ros2Topics | None = None, *,
                 origin: float | None = None, ground_truth: bool = False) -> None:
        self.topics = topics or Ros2Topics()
        self.link = link
        self.origin = time.time() if origin is None else origin
        self.bad_messages = 0
        self.last_bad: str | None = None
        self._lock = threading.Lock()
        self._rgb: tuple[float, np.ndarray] | None = None
        self._depth: tuple[float, np.ndarray] | None = None
        self._scan: _Scan | None = None
        self._odom: _Odom | None = None
        self._mode: _ModeState | None = None
        self.ground_truth: dict[str, Any] | None = None  # latest privileged truth (JSON)
        self._sent_event = -1
        self._last = LastGood(self._on_bad)
        self.node = Ros2Node("wavego_deploy", link, listen=False)
        t = self.topics
        n = self.node
        n.subscribe(t.rgb, wire.IMAGE, self._on_rgb, self._on_bad)
        n.subscribe(t.depth, wire.IMAGE, self._on_depth, self._on_bad)
        n.subscribe(t.scan, wire.LASER, self._on_scan, self._on_bad)
        n.subscribe(t.odom, wire.ODOMETRY, self._on_odom, self._on_bad)
        n.subscribe(t.mode_state, wire.STRING, self._on_mode, self._on_bad)
        if ground_truth:
            n.subscribe(t.ground_truth, wire.STRING, self._on_truth, self._on_bad)
        self._cmd = n.publisher(t.cmd_vel, t.cmd_type)
        self._mode_cmd = n.publisher(t.mode_cmd, wire.STRING)
        self._posture_cmd = n.publisher(t.posture_cmd, wire.FLOAT64)
        self._done = n.publisher(t.done, wire.STRING)

    @property
    def ground_truth_topic(self) -> str:
        return self.topics.ground_truth

    # ------------------------------------------------------------------ time
    def now(self) -> float:
        """Seconds since ``origin`` on the system clock (the clock of ROS header stamps)."""
        return time.time() - self.origin

    def _rel(self, stamp: float) -> float:
        return stamp - self.origin

    # ------------------------------------------------------------------ subscriptions
    def _on_bad(self, reason: str) -> None:
        with self._lock:
            self.bad_messages += 1
            self.last_bad = reason

    def _on_rgb(self, msg: Any) -> None:
        try:
            rgb = wire.rgb_of(msg).copy()
        except (InvalidValue, ValueError) as err:
            self._on_bad(f"{self.topics.rgb}: {err}")
            return
        with self._lock:
            self._rgb = (self._rel(wire.stamp_of(msg)), rgb)

    def _on_depth(self, msg: Any) -> None:
        try:
            depth = wire.depth_of(msg).copy()
        except (InvalidValue, ValueError) as err:
            self._on_bad(f"{self.topics.depth}: {err}")
            return
        with self._lock:
            self._depth = (self._rel(wire.stamp_of(msg)), depth)

    def _on_scan(self, msg: Any) -> None:
        ranges = np.nan_to_num(np.asarray(msg.ranges, np.float32), nan=float(msg.range_max),
                               posinf=float(msg.range_max))
        with self._lock:
            self._scan = _Scan(self._rel(wire.stamp_of(msg)),
                               np.clip(ranges, 0.0, float(msg.range_max)), float(msg.range_max))

    def _on_odom(self, msg: Any) -> None:
        p = msg.pose.pose
        roll, pitch, yaw = wire.euler(p.orientation)
        tw = msg.twist.twist
        with self._lock:
            self._odom = _Odom(self._rel(wire.stamp_of(msg)),
                               (float(p.position.x), float(p.position.y), yaw),
                               (float(tw.linear.x), float(tw.linear.y), float(tw.angular.z)),
                               float(p.position.z), roll, pitch)

    def _on_mode(self, msg: Any) -> None:
        try:
            body = json.loads(msg.data)
            mode = Mode(body["mode"])
            target = None if body.get("transition_target") is None else Mode(
                body["transition_target"])
        except (ValueError, KeyError, TypeError) as err:
            self._on_bad(f"{self.topics.mode_state}: {err!r}")
            return
        with self._lock:
            self._mode = _ModeState(mode, target)

    def _on_truth(self, msg: Any) -> None:
        try:
            body = json.loads(msg.data)
        except ValueError as err:
            self._on_bad(f"{self.topics.ground_truth}: {err!r}")
            return
        with self._lock:
            self.ground_truth = body

    # ------------------------------------------------------------------ the plant
    def missing(self) -> list[str]:
        """The sensor topics that have delivered nothing yet."""
        t = self.topics
        with self._lock:
            have = {t.rgb: self._rgb, t.depth: self._depth, t.scan: self._scan,
                    t.odom: self._odom, t.mode_state: self._mode}
        return [name for name, v in have.items() if v is None]

    def wait_ready(self, timeout: float) -> None:
        """Block until every sensor topic has delivered, or raise `PlantUnavailable`."""
        wait_ready(self.missing, timeout,
                   f"{self.link.endpoint} (ROS domain {self.link.domain})")

    @property
    def odometry(self) -> tuple[float, float, float]:
        """The latest odom-frame pose (x, y, yaw) (REP 105)."""
        with self._lock:
            odom = self._odom
        if odom is None:
            raise PlantUnavailable(f"nothing arrived on {self.topics.odom} yet")
        return odom.pose

    def observe(self) -> Observation:
        """The latest delivered readings at the wall-clock time now."""
        with self._lock:
            rgb, depth, scan, odom, mode = self._rgb, self._depth, self._scan, self._odom, (
                self._mode)
        if rgb is None or depth is None or scan is None or odom is None or mode is None:
            raise PlantUnavailable(f"sensor topics silent since start: {self.missing()}")
        t = self.now()
        body = Body(odom.stamp, odom.twist, odom.height, odom.roll, odom.pitch, mode.mode,
                    mode.target)
        return self._last.observe(t, lambda: assemble(
            t, rgb, depth, (scan.stamp, scan.ranges), scan.max_range, body))

    def send(self, command: Command) -> None:
        """Publish ``command`` (every tick: the robot's watchdog needs the stream)."""
        vx, vy, wz = command.drive if command.kind is CommandKind.DRIVE else (0.0, 0.0, 0.0)
        t = self.topics
        if t.stamped_cmd:
            self._cmd(wire.twist_stamped(vx, vy, wz, self.origin + command.stamp, t.base_frame))
        else:
            self._cmd(wire.twist(vx, vy, wz))
        if command.command_id != self._sent_event:
            if command.kind is CommandKind.MODE and command.mode is not None:
                self._mode_cmd(wire.string(command.mode.value))
            elif command.kind is CommandKind.POSTURE and command.posture is not None:
                self._posture_cmd(wire.float64(command.posture))
            self._sent_event = command.command_id

    def declare_done(self) -> None:
        """Tell the served simulator the task is done (it scores the episode)."""
        self._done(wire.string("done"))

    def close(self) -> None:
        self.node.close()
