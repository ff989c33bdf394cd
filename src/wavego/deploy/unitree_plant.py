"""`UnitreePlant`: the executor's wall-clock plant on the Unitree SDK2 wire (CycloneDDS).

It reads ``SportModeState_`` (odometry: ``position`` x, y and ``imu_state.rpy``; twist:
``velocity`` rotated into the body frame, ``yaw_speed``; body height; the mode from
``gait_type``/``progress``, see `unitree_wire`) and the camera and LiDAR topics, and on
`observe` assembles an `Observation` at the wall-clock time now, each reading stamped from
its message (system clock). A topic that goes silent keeps its last stamp, so its age grows
and the executor's freshness check stops the robot; a message that does not decode or
validate is dropped and counted (``bad_messages``) and the last good one kept, aging.

`send` writes every tick: a drive command as ``Move(vx, vy, vyaw)`` (api 1008, no reply);
anything else as ``Move(0, 0, 0)``, plus ``StopMove`` once when the drive stops, and a mode
event (``SwitchGait``) or posture command (``BodyHeight``) once per command. Answers on the
response topic that carry an error code are counted in ``rejected`` (api id and code kept
in ``last_rejected``). The robot's own watchdog stops it when the stream of Moves ends.
"""

from __future__ import annotations

import itertools
import json
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.deploy import unitree_wire as uw
from wavego.deploy._observe import Body, LastGood, assemble, wait_ready
from wavego.deploy.dds_link import DdsLink, DdsNode
from wavego.deploy.unitree_serve import UnitreeTopics
from wavego.deploy.zenoh_link import PlantUnavailable
from wavego.robot_spec import Mode
from wavego.types import Command, CommandKind, Observation


@dataclass(frozen=True)
class _State:
    stamp: float
    pose: tuple[float, float, float]
    twist: tuple[float, float, float]  # body frame vx, vy, wz
    height: float
    roll: float
    pitch: float
    mode: Mode
    target: Mode | None


class UnitreePlant:
    """The deploy side of the Unitree wire. ``origin``: the system time (s) that is t = 0."""

    def __init__(self, link: DdsLink, topics: UnitreeTopics | None = None, *,
                 origin: float | None = None, ground_truth: bool = False) -> None:
        self.topics = topics or UnitreeTopics()
        self.link = link
        self.origin = time.time() if origin is None else origin
        self.bad_messages = 0
        self.last_bad: str | None = None
        self.rejected = 0
        self.last_rejected: tuple[int, int] | None = None  # (api id, code)
        self._lock = threading.Lock()
        self._rgb: tuple[float, np.ndarray] | None = None
        self._depth: tuple[float, np.ndarray] | None = None
        self._scan: tuple[float, np.ndarray, float] | None = None
        self._state: _State | None = None
        self._settled: Mode | None = None  # the mode last seen with no transition under way
        self.ground_truth: dict[str, Any] | None = None
        self._sent_event = -1
        self._moving = False
        self._ids = itertools.count(int(time.monotonic_ns()))
        self._last = LastGood(self._on_bad)
        self.node = DdsNode(link)
        t, n = self.topics, self.node
        n.reader(t.rgb, uw.Image_, self._on_rgb, self._on_bad)
        n.reader(t.depth, uw.Image_, self._on_depth, self._on_bad)
        n.reader(t.scan, uw.LaserScan_, self._on_scan, self._on_bad)
        n.reader(t.sport_state, uw.SportModeState_, self._on_state, self._on_bad)
        n.reader(t.sport_response, uw.Response_, self._on_response, self._on_bad)
        if ground_truth:
            n.reader(t.ground_truth, uw.String_, self._on_truth, self._on_bad)
        self._request = n.writer(t.sport_request, uw.Request_)
        self._done = n.writer(t.done, uw.String_)

    @property
    def ground_truth_topic(self) -> str:
        return self.topics.ground_truth

    def describe(self) -> str:
        return f"interface {self.link.iface} (DDS domain {self.link.domain})"

    def now(self) -> float:
        """Seconds since ``origin`` on the system clock (the clock of the stamps)."""
        return time.time() - self.origin

    # ------------------------------------------------------------------ readers
    def _on_bad(self, reason: str) -> None:
        with self._lock:
            self.bad_messages += 1
            self.last_bad = reason

    def _on_rgb(self, msg: uw.Image_) -> None:
        rgb = uw.rgb_of(msg).copy()  # InvalidValue is counted by the reader
        with self._lock:
            self._rgb = (uw.seconds(msg.header.stamp) - self.origin, rgb)

    def _on_depth(self, msg: uw.Image_) -> None:
        depth = uw.depth_of(msg).copy()
        with self._lock:
            self._depth = (uw.seconds(msg.header.stamp) - self.origin, depth)

    def _on_scan(self, msg: uw.LaserScan_) -> None:
        top = float(msg.range_max)
        ranges = np.nan_to_num(np.asarray(msg.ranges, np.float32), nan=top, posinf=top)
        with self._lock:
            self._scan = (uw.seconds(msg.header.stamp) - self.origin,
                          np.clip(ranges, 0.0, top), top)

    def _on_state(self, msg: uw.SportModeState_) -> None:
        roll, pitch, yaw = (float(v) for v in msg.imu_state.rpy)
        c, s = math.cos(yaw), math.sin(yaw)
        vx_w, vy_w = float(msg.velocity[0]), float(msg.velocity[1])
        gait = uw.mode_of_gait(int(msg.gait_type))
        with self._lock:
            if msg.progress == 0.0:
                self._settled = gait
            mode = self._settled if self._settled is not None else gait
            target = gait if msg.progress != 0.0 and gait is not mode else None
            self._state = _State(uw.seconds(msg.stamp) - self.origin,
                                 (float(msg.position[0]), float(msg.position[1]), yaw),
                                 (c * vx_w + s * vy_w, -s * vx_w + c * vy_w,
                                  float(msg.yaw_speed)),
                                 float(msg.body_height), roll, pitch, mode, target)

    def _on_response(self, msg: uw.Response_) -> None:
        code = int(msg.header.status.code)
        if code != uw.RPC_OK:
            with self._lock:
                self.rejected += 1
                self.last_rejected = (int(msg.header.identity.api_id), code)

    def _on_truth(self, msg: uw.String_) -> None:
        body = json.loads(msg.data)
        with self._lock:
            self.ground_truth = body

    # ------------------------------------------------------------------ the plant
    def missing(self) -> list[str]:
        """The topics that have delivered nothing yet."""
        t = self.topics
        with self._lock:
            have = {t.rgb: self._rgb, t.depth: self._depth, t.scan: self._scan,
                    t.sport_state: self._state}
        return [name for name, v in have.items() if v is None]

    def wait_ready(self, timeout: float) -> None:
        """Block until every topic has delivered, or raise `PlantUnavailable`."""
        wait_ready(self.missing, timeout, self.describe())

    @property
    def odometry(self) -> tuple[float, float, float]:
        """The latest odometry pose (x, y, yaw) from the sport state."""
        with self._lock:
            state = self._state
        if state is None:
            raise PlantUnavailable(f"nothing arrived on {self.topics.sport_state} yet")
        return state.pose

    def observe(self) -> Observation:
        """The latest delivered readings at the wall-clock time now."""
        with self._lock:
            rgb, depth, scan, st = self._rgb, self._depth, self._scan, self._state
        if rgb is None or depth is None or scan is None or st is None:
            raise PlantUnavailable(f"topics silent since start: {self.missing()}")
        t = self.now()
        body = Body(st.stamp, st.twist, st.height, st.roll, st.pitch, st.mode, st.target)
        return self._last.observe(t, lambda: assemble(
            t, rgb, depth, (scan[0], scan[1]), scan[2], body))

    def send(self, command: Command) -> None:
        """Write ``command`` (every tick: the robot's watchdog needs the stream of Moves)."""
        drive = command.drive if command.kind is CommandKind.DRIVE else (0.0, 0.0, 0.0)
        self._request(uw.move(*drive, next(self._ids)))
        moving = drive != (0.0, 0.0, 0.0)
        if self._moving and not moving:
            self._request(uw.request(uw.API_STOP_MOVE, {}, next(self._ids), noreply=False))
        self._moving = moving
        if command.command_id != self._sent_event:
            if command.kind is CommandKind.MODE and command.mode is not None:
                self._request(uw.request(uw.API_SWITCH_GAIT, {"data": uw.GAITS[command.mode]},
                                         next(self._ids), noreply=False))
            elif command.kind is CommandKind.POSTURE and command.posture is not None:
                self._request(uw.request(uw.API_BODY_HEIGHT, {"data": command.posture},
                                         next(self._ids), noreply=False))
            self._sent_event = command.command_id

    def declare_done(self) -> None:
        """Tell the served simulator the task is done (it scores the episode)."""
        self._done(uw.String_("done"))

    def close(self) -> None:
        self.node.close()
