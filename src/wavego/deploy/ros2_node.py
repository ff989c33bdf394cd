"""A minimal ROS 2 node over Zenoh: typed publishers and subscriptions, liveliness tokens,
and the topic names and frames both sides of the wire agree on.

Topics (all configurable, `Ros2Topics`): the robot publishes ``rgb`` and ``depth``
(sensor_msgs/Image, rgb8 and 32FC1), ``scan`` (sensor_msgs/LaserScan), ``odom``
(nav_msgs/Odometry, REP 105: odom → base_link, twist in base_link, z = body height) and
``mode_state`` (std_msgs/String, JSON ``{"mode": "walk", "transition_target": null}``);
it obeys ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with ``stamped_cmd``),
``mode_cmd`` (std_msgs/String: ``wheel``, ``walk`` or ``crouch``) and ``posture_cmd``
(std_msgs/Float64: body height target, m). The simulator also publishes ``ground_truth``
(std_msgs/String JSON: true pose, mode and movers), read only by the privileged reference
predictor, and ``sim_state`` (its TTL watchdog and velocity set-point), and takes ``done``
(std_msgs/String) to score the episode.
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from wavego.deploy import ros2_wire as wire
from wavego.deploy.zenoh_link import ZenohLink


@dataclass(frozen=True)
class Ros2Topics:
    """Topic names and frame ids (REP 103/105)."""

    cmd_vel: str = "/cmd_vel"
    rgb: str = "/camera/color/image_raw"
    depth: str = "/camera/depth/image_raw"
    scan: str = "/scan"
    odom: str = "/odom"
    mode_state: str = "/wavego/mode_state"
    mode_cmd: str = "/wavego/mode_cmd"
    posture_cmd: str = "/wavego/posture_cmd"
    ground_truth: str = "/wavego/ground_truth"
    sim_state: str = "/wavego/sim_state"
    done: str = "/wavego/done"
    stamped_cmd: bool = False  # cmd_vel as TwistStamped instead of Twist
    odom_frame: str = "odom"
    base_frame: str = "base_link"
    camera_frame: str = "camera_link"
    laser_frame: str = "laser"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, str) and not f.name.endswith("_frame"):
                wire.check_topic(f.name, value)

    @property
    def cmd_type(self) -> str:
        return wire.TWIST_STAMPED if self.stamped_cmd else wire.TWIST


class Ros2Node:
    """One Zenoh session acting as a ROS 2 node named ``name``."""

    def __init__(self, name: str, link: ZenohLink, *, listen: bool) -> None:
        self.name = name
        self.link = link
        self.session = link.open(listen=listen)
        self._zid = str(self.session.zid())
        self._ids = itertools.count(1)
        self._keep: list[Any] = []  # publishers, subscribers, tokens: alive with the node
        self._lock = threading.Lock()
        self._closed = False

    def publisher(self, topic: str, msg_type: str) -> Callable[[Any], None]:
        """A function that publishes a message of ``msg_type`` on ``topic``."""
        pub = self.session.declare_publisher(wire.key_expr(self.link.domain, topic, msg_type))
        eid = next(self._ids)
        self._token("MP", eid, topic, msg_type)
        self._keep.append(pub)
        gid = eid.to_bytes(16, "little")
        seq = itertools.count(1)

        def put(msg: Any) -> None:
            import time

            pub.put(wire.encode(msg, msg_type),
                    attachment=wire.attachment(next(seq), time.time_ns(), gid))
        return put

    def subscribe(self, topic: str, msg_type: str, on_msg: Callable[[Any], None],
                  on_bad: Callable[[str], None]) -> None:
        """Call ``on_msg`` with each decoded message (``on_bad`` with the reason when a
        sample does not decode as ``msg_type``); runs on zenoh's threads."""
        def cb(sample: Any) -> None:
            try:
                msg = wire.decode(sample.payload.to_bytes(), msg_type)
            except Exception as err:  # a malformed sample is counted, never raised
                on_bad(f"{topic}: {err!r}"[:200])
                return
            on_msg(msg)
        sub = self.session.declare_subscriber(
            wire.key_expr(self.link.domain, topic, msg_type), cb)
        self._token("MS", next(self._ids), topic, msg_type)
        self._keep.append(sub)

    def _token(self, kind: str, eid: int, topic: str, msg_type: str) -> None:
        key = wire.liveliness_key(self.link.domain, self._zid, eid, kind, self.name, topic,
                                  msg_type)
        self._keep.append(self.session.liveliness().declare_token(key))

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
        for obj in reversed(self._keep):
            with contextlib.suppress(Exception):  # already gone with the session
                obj.undeclare()
        self.session.close()
