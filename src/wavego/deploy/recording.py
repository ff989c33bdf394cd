"""`McapRecorder`: one deploy as an MCAP file that Foxglove (or ``mcap``) opens.

Sensors and commands are ROS 2 messages (schema encoding ``ros2msg``, the message
definitions from rosbags' Jazzy typestore; CDR as on the wire): ``/cmd_vel``
(geometry_msgs/Twist, every tick), ``/camera/color/image_raw`` and
``/camera/depth/image_raw`` (sensor_msgs/Image, rgb8 and 32FC1, each new frame),
``/scan`` (sensor_msgs/LaserScan, each new scan), ``/odom`` (nav_msgs/Odometry, each new
proprioceptive reading; pose from the plant's odometry). The executor's decisions are JSON
with a JSON Schema derived from the record types: ``/wavego/audit`` (every
`ExecutionRecord`, dispatch or rejection, as in audit.jsonl), ``/wavego/command`` (the
command published each tick) and ``/wavego/overrun`` (every tick overrun). Log times are
the system clock (``origin`` + executor time), as the plant's stamps are.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from wavego.deploy import ros2_wire as wire
from wavego.executor.audit import ExecutionRecord
from wavego.executor.realtime import Overrun
from wavego.types import Command, CommandKind, Observation

AUDIT = "/wavego/audit"
COMMAND = "/wavego/command"
OVERRUN = "/wavego/overrun"
CMD_VEL = "/cmd_vel"
RGB = "/camera/color/image_raw"
DEPTH = "/camera/depth/image_raw"
SCAN = "/scan"
ODOM = "/odom"
_ROS = {CMD_VEL: wire.TWIST, RGB: wire.IMAGE, DEPTH: wire.IMAGE, SCAN: wire.LASER,
        ODOM: wire.ODOMETRY}


def json_schema(kind: Any) -> dict[str, Any]:
    """A JSON Schema of ``kind`` (a dataclass, enum, primitive, tuple, optional, dict)."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [json_schema(a) for a in args]}
    if kind is type(None):
        return {"type": "null"}
    if origin is tuple:
        item = args[0] if args else Any
        return {"type": "array", "items": json_schema(item)}
    if origin is dict:
        return {"type": "object", "additionalProperties": json_schema(args[1])}
    if isinstance(kind, type) and issubclass(kind, enum.Enum):
        return {"type": "string", "enum": [m.value for m in kind]}
    if dataclasses.is_dataclass(kind) and isinstance(kind, type):
        hints = typing.get_type_hints(kind)
        props = {f.name: json_schema(hints[f.name]) for f in dataclasses.fields(kind)}
        return {"type": "object", "title": kind.__name__, "properties": props,
                "required": list(props)}
    simple = {bool: "boolean", int: "integer", float: "number", str: "string"}
    return {"type": simple[kind]} if kind in simple else {}


def _audit_schema() -> dict[str, Any]:
    schema = json_schema(ExecutionRecord)
    schema["properties"]["version"] = {"type": "integer"}
    return schema


_COMMAND_SCHEMA = {"type": "object", "title": "Command", "properties": {
    "kind": {"type": "string", "enum": [k.value for k in CommandKind]},
    "drive": {"type": "array", "items": {"type": "number"}},
    "posture": {"type": ["number", "null"]}, "mode": {"type": ["string", "null"]},
    "stamp": {"type": "number"}, "ttl": {"type": "number"}, "offset": {"type": "integer"},
    "prediction_id": {"type": "integer"}, "command_id": {"type": "integer"}}}


class McapRecorder:
    """Writes the MCAP file at ``path``; ``origin`` is the system time (s) of t = 0 and
    ``odometry`` gives the plant's current odometry pose (x, y, yaw) for ``/odom``."""

    def __init__(self, path: Path, origin: float,
                 odometry: Callable[[], tuple[float, float, float]]) -> None:
        from mcap.writer import Writer

        self.path = path
        self.origin = origin
        self._odometry = odometry
        self._fh: IO[bytes] = path.open("wb")
        self._w = Writer(self._fh)
        self._w.start(profile="ros2", library="wavego")
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}
        schemas: dict[str, int] = {}
        for topic, kind in _ROS.items():
            if kind not in schemas:
                text = wire.typestore().generate_msgdef(kind, ros_version=2)[0]
                schemas[kind] = self._w.register_schema(kind, "ros2msg", text.encode())
            self._channels[topic] = self._w.register_channel(topic, "cdr", schemas[kind])
        for topic, name, schema in ((AUDIT, "wavego/ExecutionRecord", _audit_schema()),
                                    (COMMAND, "wavego/Command", _COMMAND_SCHEMA),
                                    (OVERRUN, "wavego/Overrun", json_schema(Overrun))):
            sid = self._w.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._w.register_channel(topic, "json", sid)
        self._closed = False

    def _put(self, topic: str, data: bytes, t: float) -> None:
        ns = max(int((self.origin + t) * 1e9), 0)
        self._w.add_message(self._channels[topic], log_time=ns, data=data, publish_time=ns,
                            sequence=self.counts.get(topic, 0))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _ros(self, topic: str, msg: Any, t: float) -> None:
        self._put(topic, wire.encode(msg, _ROS[topic]), t)

    def _new(self, key: str, stamp: float) -> bool:
        if self._last.get(key) == stamp:
            return False
        self._last[key] = stamp
        return True

    def tick(self, obs: Observation, cmd: Command, t_pub: float) -> None:
        """Record this tick: the command at ``t_pub`` and each reading new since the last."""
        vx, vy, wz = cmd.drive
        self._ros(CMD_VEL, wire.twist(vx, vy, wz), t_pub)
        self._put(COMMAND, json.dumps({
            "kind": cmd.kind.value, "drive": list(cmd.drive), "posture": cmd.posture,
            "mode": cmd.mode.value if cmd.mode is not None else None, "stamp": cmd.stamp,
            "ttl": cmd.ttl, "offset": cmd.offset, "prediction_id": cmd.prediction_id,
            "command_id": cmd.command_id}).encode(), t_pub)
        abs_ = self.origin
        if np.isfinite(obs.rgbd_stamp) and self._new("rgbd", obs.rgbd_stamp):
            self._ros(RGB, wire.image_rgb8(obs.rgb, abs_ + obs.rgbd_stamp, "camera_link"),
                      obs.rgbd_stamp)
            self._ros(DEPTH, wire.image_depth(obs.depth, abs_ + obs.rgbd_stamp, "camera_link"),
                      obs.rgbd_stamp)
        if self._new("lidar", obs.lidar_stamp):
            self._ros(SCAN, wire.laser(obs.lidar, obs.lidar_max_range, abs_ + obs.lidar_stamp,
                                       "laser", 0.05), obs.lidar_stamp)
        p = obs.proprio
        if self._new("proprio", p.stamp):
            self._ros(ODOM, wire.odometry(abs_ + p.stamp, "odom", "base_link",
                                          self._odometry(), p.body_height, p.roll, p.pitch,
                                          (p.vx, p.vy, p.wz)), p.stamp)

    def audit(self, record: ExecutionRecord) -> None:
        self._put(AUDIT, record.to_json().encode(), record.t)

    def overrun(self, o: Overrun, t: float) -> None:
        self._put(OVERRUN, json.dumps(dataclasses.asdict(o)).encode(), t)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._w.finish()  # type: ignore[no-untyped-call]
        self._fh.close()


class TeeAudit:
    """An audit sink that writes each record to ``sink`` and to the recorder."""

    def __init__(self, sink: Any, recorder: McapRecorder) -> None:
        self.sink = sink
        self.recorder = recorder

    def write(self, record: ExecutionRecord) -> None:
        self.sink.write(record)
        self.recorder.audit(record)
