"""The ROS 2 wire format over Zenoh (rmw_zenoh), without a ROS installation.

What a ROS 2 node on ``rmw_zenoh_cpp`` puts on the wire, as read from ros2/rmw_zenoh
(``docs/design.md``, ``liveliness_utils.cpp``):

- a message is one Zenoh ``put`` of its CDR bytes (little-endian, with the 4-byte
  encapsulation header) on the key expression
  ``<domain_id>/<topic without its leading and trailing '/'>/<dds type name>/<type hash>``,
  e.g. ``0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_<sha256 hex>``;
- every publisher and subscription holds a liveliness token
  ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/MP|MS/%/<namespace or %>/<node>/
  <topic with '/' as '%'>/<dds type name>/<type hash>/<qos>`` so that ``ros2 topic list``
  sees it;
- a sample carries an attachment (sequence number, source timestamp, 16-byte gid). We send
  it as rmw_zenoh 0.2+ (zenoh 1.x) serialises it — int64, int64, then the gid as a
  length-prefixed byte sequence (zenoh-ext) — and never read it back: staleness is judged
  from the messages' header stamps. That layout was not in the stored rmw_zenoh snapshot
  we read (it predates zenoh 1.x) and is not checked against a ROS install here.

CDR and the type hashes (RIHS01) come from ``rosbags``' typestore (ROS 2 Jazzy types).
"""

from __future__ import annotations

import functools
import math
import struct
from typing import Any

import numpy as np

from wavego.errors import InvalidValue

TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
IMAGE = "sensor_msgs/msg/Image"
LASER = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
STRING = "std_msgs/msg/String"
FLOAT64 = "std_msgs/msg/Float64"


@functools.cache
def typestore() -> Any:
    """rosbags' typestore of the ROS 2 Jazzy message types (loaded once)."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError as err:  # pragma: no cover - the extra is not installed
        raise ImportError("the ROS 2 plant needs the ros2 extra: pip install -e '.[ros2]'") \
            from err
    return get_typestore(Stores.ROS2_JAZZY)


def dds_type(name: str) -> str:
    """``geometry_msgs/msg/Twist`` → ``geometry_msgs::msg::dds_::Twist_`` (the DDS name)."""
    pkg, sub, msg = name.split("/")
    return f"{pkg}::{sub}::dds_::{msg}_"


@functools.cache
def type_hash(name: str) -> str:
    """The message type's RIHS01 hash, as rmw_zenoh puts it in key expressions."""
    value: str = typestore().hash_rihs01(name)
    return value


def check_topic(field: str, topic: str) -> str:
    """A ROS topic name (absolute or relative, no empty tokens), or InvalidValue."""
    body = topic.strip("/")
    if not body or "//" in topic or any(c in topic for c in " *$?#"):
        raise InvalidValue(field, topic, "must be a ROS topic name like /cmd_vel")
    return topic


def key_expr(domain: int, topic: str, msg_type: str) -> str:
    """The Zenoh key expression of ``topic`` (type ``msg_type``) in ROS domain ``domain``."""
    return f"{domain}/{topic.strip('/')}/{dds_type(msg_type)}/{type_hash(msg_type)}"


def liveliness_key(domain: int, zid: str, entity: int, kind: str, node: str, topic: str,
                   msg_type: str) -> str:
    """The liveliness token of a publisher (``kind="MP"``) or subscription (``"MS"``)."""
    mangled = "%" + topic.strip("/").replace("/", "%")
    qos = "::,10:,:,:,,"  # defaults: reliable, volatile, keep last 10
    return (f"@ros2_lv/{domain}/{zid}/0/{entity}/{kind}/%/%/{node}/{mangled}/"
            f"{dds_type(msg_type)}/{type_hash(msg_type)}/{qos}")


def attachment(seq: int, stamp_ns: int, gid: bytes) -> bytes:
    """The sample attachment: sequence number, source timestamp (ns), gid (16 bytes)."""
    return struct.pack("<qqB", seq, stamp_ns, len(gid)) + gid


# ---------------------------------------------------------------- messages


def encode(msg: Any, msg_type: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, msg_type))


def decode(data: bytes, msg_type: str) -> Any:
    return typestore().deserialize_cdr(data, msg_type)


def _types() -> Any:
    return typestore().types


def header(stamp: float, frame: str) -> Any:
    t = _types()
    sec = math.floor(stamp)
    nsec = min(round((stamp - sec) * 1e9), 999_999_999)
    return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
        sec=int(sec), nanosec=int(nsec)), frame_id=frame)


def stamp_of(msg: Any) -> float:
    """The header stamp of ``msg`` in seconds."""
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def twist(vx: float, vy: float, wz: float) -> Any:
    t = _types()
    v3 = t["geometry_msgs/msg/Vector3"]
    return t[TWIST](linear=v3(x=vx, y=vy, z=0.0), angular=v3(x=0.0, y=0.0, z=wz))


def twist_stamped(vx: float, vy: float, wz: float, stamp: float, frame: str) -> Any:
    return _types()[TWIST_STAMPED](header=header(stamp, frame), twist=twist(vx, vy, wz))


def image_rgb8(rgb: np.ndarray, stamp: float, frame: str) -> Any:
    h, w, _ = rgb.shape
    return _types()[IMAGE](header=header(stamp, frame), height=h, width=w, encoding="rgb8",
                           is_bigendian=0, step=3 * w,
                           data=np.ascontiguousarray(rgb, np.uint8).reshape(-1))


def image_depth(depth: np.ndarray, stamp: float, frame: str) -> Any:
    """REP 118: 32FC1, metres."""
    h, w = depth.shape
    raw = np.ascontiguousarray(depth, np.float32).view(np.uint8).reshape(-1)
    return _types()[IMAGE](header=header(stamp, frame), height=h, width=w, encoding="32FC1",
                           is_bigendian=0, step=4 * w, data=raw)


def rgb_of(msg: Any) -> np.ndarray:
    if msg.encoding != "rgb8":
        raise InvalidValue("image.encoding", msg.encoding, "the RGB topic must be rgb8")
    return np.asarray(msg.data, np.uint8).reshape(msg.height, msg.width, 3)


def depth_of(msg: Any) -> np.ndarray:
    if msg.encoding != "32FC1":
        raise InvalidValue("image.encoding", msg.encoding, "the depth topic must be 32FC1")
    return np.asarray(msg.data, np.uint8).view(np.float32).reshape(msg.height, msg.width)


def laser(ranges: np.ndarray, max_range: float, stamp: float, frame: str,
          period: float) -> Any:
    """Beam i at ``2*pi*i/N`` counter-clockwise from +x (REP 103), no hit = range_max."""
    n = int(ranges.shape[0])
    return _types()[LASER](header=header(stamp, frame), angle_min=0.0,
                           angle_max=float(2 * math.pi * (n - 1) / n),
                           angle_increment=float(2 * math.pi / n), time_increment=0.0,
                           scan_time=float(period), range_min=0.0, range_max=float(max_range),
                           ranges=np.asarray(ranges, np.float32),
                           intensities=np.zeros(0, np.float32))


def odometry(stamp: float, frame: str, child: str, pose: tuple[float, float, float],
             height: float, roll: float, pitch: float, vel: tuple[float, float, float]) -> Any:
    """REP 105: pose in ``frame`` (odom), twist in ``child`` (base_link); z = body height."""
    t = _types()
    x, y, yaw = pose
    qw, qx, qy, qz = quaternion(roll, pitch, yaw)
    cov = np.zeros(36, np.float64)
    pose_msg = t["geometry_msgs/msg/PoseWithCovariance"](
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=x, y=y, z=height),
            orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)),
        covariance=cov)
    tw = t["geometry_msgs/msg/TwistWithCovariance"](twist=twist(*vel), covariance=cov.copy())
    return t[ODOMETRY](header=header(stamp, frame), child_frame_id=child, pose=pose_msg,
                       twist=tw)


def string(text: str) -> Any:
    return _types()[STRING](data=text)


def float64(value: float) -> Any:
    return _types()[FLOAT64](data=float(value))


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX Euler angles."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler(q: Any) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a geometry_msgs/Quaternion."""
    w, x, y, z = float(q.w), float(q.x), float(q.y), float(q.z)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw
