"""The Unitree SDK2 wire format, spoken with `cyclonedds` (Python) directly.

Why not ``unitree_sdk2py``: its 1.0.1 release pins ``cyclonedds==0.10.2``, which has no
wheel for Python 3.11 and fails to build from source here; ``cyclonedds`` 11.0.1 installs
from a wheel. The SDK is a thin layer over DDS, so we declare its message types ourselves
(`cyclonedds.idl`), with the type names, field order and field types of unitree_sdk2's
IDL (``unitree_api::msg::dds_`` and ``unitree_go::msg::dds_``, final structs, sequential
ids), as read from unitreerobotics/unitree_sdk2_python. What the SDK puts on the wire:

- the sport service is RPC over two topics: requests on ``rt/api/sport/request``
  (``Request_``: header.identity {id, api_id}, header.lease, header.policy {priority,
  noreply}, ``parameter`` a JSON string, ``binary``), answers on ``rt/api/sport/response``
  (``Response_``: the request's identity, status.code, ``data``);
- ``Move`` is api 1008 with ``{"x": vx, "y": vy, "z": vyaw}`` and no reply, ``StopMove``
  1003, ``BalanceStand`` 1002, ``StandUp`` 1004, ``StandDown`` 1005; the A2/B2 sport APIs
  of the same SDK add ``SwitchGait`` 1011 (``{"data": n}``, also called by its Go2-W
  example) and ``BodyHeight`` 1013 (``{"data": h}``);
- the robot's state is ``SportModeState_`` on ``rt/sportmodestate`` (the low-rate copy is
  ``rt/lf/sportmodestate``).

The camera and the LiDAR are not sport-service topics: on the same DDS domain we read them
as ROS 2 topics the way rmw_cyclonedds names them (``rt/<topic>``, type
``sensor_msgs::msg::dds_::Image_``), so a ROS 2 driver on the robot computer publishing with
rmw_cyclonedds is read as it is. The WAVE-Go mode events have no sport API of their own: a
mode event is ``SwitchGait`` with the gait index of `GAITS`, a posture command is
``BodyHeight``; both are our mapping, not checked on a Go2-W.
"""

# no `from __future__ import annotations`: cyclonedds.idl reads the field types at run time
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import annotations as annotate
from cyclonedds.idl import types as t

from wavego.errors import InvalidValue
from wavego.robot_spec import Mode

SPORT_REQUEST = "rt/api/sport/request"
SPORT_RESPONSE = "rt/api/sport/response"
SPORT_STATE = "rt/sportmodestate"

API_BALANCE_STAND = 1002
API_STOP_MOVE = 1003
API_STAND_UP = 1004
API_STAND_DOWN = 1005
API_MOVE = 1008
API_SWITCH_GAIT = 1011
API_BODY_HEIGHT = 1013
RPC_OK = 0
RPC_ERR_SERVER_API_NOT_IMPL = 3203
RPC_ERR_SERVER_API_PARAMETER = 3204

GAITS: dict[Mode, int] = {Mode.WHEEL: 0, Mode.WALK: 1, Mode.CROUCH: 2}
_MODE_OF_GAIT = {v: k for k, v in GAITS.items()}


# ---------------------------------------------------------------- unitree_api
@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestIdentity_(IdlStruct, typename="unitree_api.msg.dds_.RequestIdentity_"):
    id: t.int64
    api_id: t.int64


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestLease_(IdlStruct, typename="unitree_api.msg.dds_.RequestLease_"):
    id: t.int64


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestPolicy_(IdlStruct, typename="unitree_api.msg.dds_.RequestPolicy_"):
    priority: t.int32
    noreply: bool


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestHeader_(IdlStruct, typename="unitree_api.msg.dds_.RequestHeader_"):
    identity: RequestIdentity_
    lease: RequestLease_
    policy: RequestPolicy_


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Request_(IdlStruct, typename="unitree_api.msg.dds_.Request_"):
    header: RequestHeader_
    parameter: str
    binary: Annotated[Sequence[int], t.sequence(t.uint8)]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class ResponseStatus_(IdlStruct, typename="unitree_api.msg.dds_.ResponseStatus_"):
    code: t.int32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class ResponseHeader_(IdlStruct, typename="unitree_api.msg.dds_.ResponseHeader_"):
    identity: RequestIdentity_
    status: ResponseStatus_


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Response_(IdlStruct, typename="unitree_api.msg.dds_.Response_"):
    header: ResponseHeader_
    data: str
    binary: Annotated[Sequence[int], t.sequence(t.uint8)]


# ---------------------------------------------------------------- unitree_go
@dataclass
@annotate.final
@annotate.autoid("sequential")
class TimeSpec_(IdlStruct, typename="unitree_go.msg.dds_.TimeSpec_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class IMUState_(IdlStruct, typename="unitree_go.msg.dds_.IMUState_"):
    quaternion: Annotated[Sequence[float], t.array(t.float32, 4)]
    gyroscope: Annotated[Sequence[float], t.array(t.float32, 3)]
    accelerometer: Annotated[Sequence[float], t.array(t.float32, 3)]
    rpy: Annotated[Sequence[float], t.array(t.float32, 3)]
    temperature: t.uint8


@dataclass
@annotate.final
@annotate.autoid("sequential")
class PathPoint_(IdlStruct, typename="unitree_go.msg.dds_.PathPoint_"):
    t_from_start: t.float32
    x: t.float32
    y: t.float32
    yaw: t.float32
    vx: t.float32
    vy: t.float32
    vyaw: t.float32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class SportModeState_(IdlStruct, typename="unitree_go.msg.dds_.SportModeState_"):
    stamp: TimeSpec_
    error_code: t.uint32
    imu_state: IMUState_
    mode: t.uint8
    progress: t.float32
    gait_type: t.uint8
    foot_raise_height: t.float32
    position: Annotated[Sequence[float], t.array(t.float32, 3)]
    body_height: t.float32
    velocity: Annotated[Sequence[float], t.array(t.float32, 3)]
    yaw_speed: t.float32
    range_obstacle: Annotated[Sequence[float], t.array(t.float32, 4)]
    foot_force: Annotated[Sequence[int], t.array(t.int16, 4)]
    foot_position_body: Annotated[Sequence[float], t.array(t.float32, 12)]
    foot_speed_body: Annotated[Sequence[float], t.array(t.float32, 12)]
    path_point: Annotated[Sequence[PathPoint_], t.array(PathPoint_, 10)]


# ---------------------------------------------------------------- ROS 2 types (rmw_cyclonedds)
@dataclass
@annotate.final
@annotate.autoid("sequential")
class Time_(IdlStruct, typename="builtin_interfaces.msg.dds_.Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Header_(IdlStruct, typename="std_msgs.msg.dds_.Header_"):
    stamp: Time_
    frame_id: str


@dataclass
@annotate.final
@annotate.autoid("sequential")
class String_(IdlStruct, typename="std_msgs.msg.dds_.String_"):
    data: str


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Image_(IdlStruct, typename="sensor_msgs.msg.dds_.Image_"):
    header: Header_
    height: t.uint32
    width: t.uint32
    encoding: str
    is_bigendian: t.uint8
    step: t.uint32
    data: Annotated[Sequence[int], t.sequence(t.uint8)]  # bytes are accepted on write


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LaserScan_(IdlStruct, typename="sensor_msgs.msg.dds_.LaserScan_"):
    header: Header_
    angle_min: t.float32
    angle_max: t.float32
    angle_increment: t.float32
    time_increment: t.float32
    scan_time: t.float32
    range_min: t.float32
    range_max: t.float32
    ranges: Annotated[Sequence[float], t.sequence(t.float32)]
    intensities: Annotated[Sequence[float], t.sequence(t.float32)] = field(default_factory=list)


# ---------------------------------------------------------------- helpers
def _split(stamp: float) -> tuple[int, int]:
    sec = math.floor(stamp)
    return int(sec), min(round((stamp - sec) * 1e9), 999_999_999)


def time_of(stamp: float) -> Time_:
    sec, ns = _split(stamp)
    return Time_(sec, ns)


def timespec(stamp: float) -> TimeSpec_:
    sec, ns = _split(stamp)
    return TimeSpec_(sec, ns)


def seconds(stamp: Time_ | TimeSpec_) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def request(api_id: int, parameter: dict[str, Any], req_id: int, *, noreply: bool
            ) -> Request_:
    """A sport-service request as the SDK builds it (lease 0, priority 0)."""
    return Request_(RequestHeader_(RequestIdentity_(req_id, api_id), RequestLease_(0),
                                   RequestPolicy_(0, noreply)), json.dumps(parameter), [])


def move(vx: float, vy: float, vyaw: float, req_id: int) -> Request_:
    return request(API_MOVE, {"x": vx, "y": vy, "z": vyaw}, req_id, noreply=True)


def response(req: Request_, code: int, data: str = "") -> Response_:
    ident = req.header.identity
    return Response_(ResponseHeader_(RequestIdentity_(ident.id, ident.api_id),
                                     ResponseStatus_(code)), data, [])


def parameter(req: Request_) -> dict[str, Any]:
    """The request's JSON parameter, or InvalidValue naming it."""
    try:
        body = json.loads(req.parameter) if req.parameter else {}
    except ValueError as err:
        raise InvalidValue("parameter", req.parameter[:80], f"is not JSON: {err}") from err
    if not isinstance(body, dict):
        raise InvalidValue("parameter", req.parameter[:80], "must be a JSON object")
    return body


def mode_of_gait(gait: int) -> Mode:
    if gait not in _MODE_OF_GAIT:
        raise InvalidValue("gait_type", gait, f"must be one of {sorted(_MODE_OF_GAIT)}")
    return _MODE_OF_GAIT[gait]


def image_rgb8(rgb: np.ndarray, stamp: float, frame: str) -> Image_:
    h, w, _ = rgb.shape
    return Image_(Header_(time_of(stamp), frame), h, w, "rgb8", 0, w * 3,
                  np.ascontiguousarray(rgb, np.uint8).tobytes())


def image_depth(depth: np.ndarray, stamp: float, frame: str) -> Image_:
    h, w = depth.shape
    return Image_(Header_(time_of(stamp), frame), h, w, "32FC1", 0, w * 4,
                  np.ascontiguousarray(depth, "<f4").tobytes())


def _pixels(msg: Image_, encoding: str, dtype: str, channels: int) -> np.ndarray:
    if msg.encoding != encoding:
        raise InvalidValue("encoding", msg.encoding, f"must be {encoding}")
    raw = np.asarray(msg.data, np.uint8)  # decoded as a list of ints
    size = np.dtype(dtype).itemsize * channels
    if msg.step != msg.width * size or raw.size != msg.height * msg.step:
        raise InvalidValue("data", raw.size, f"does not fit {msg.height}x{msg.width} "
                           f"{encoding} with step {msg.step}")
    shape = (msg.height, msg.width, channels) if channels > 1 else (msg.height, msg.width)
    return raw.view(dtype).reshape(shape)


def rgb_of(msg: Image_) -> np.ndarray:
    return _pixels(msg, "rgb8", "u1", 3)


def depth_of(msg: Image_) -> np.ndarray:
    return _pixels(msg, "32FC1", "<f4", 1).astype(np.float32)


def laser(ranges: np.ndarray, max_range: float, stamp: float, frame: str,
          period: float) -> LaserScan_:
    """A full-circle scan, beam i at 2πi/N from +x (REP 103)."""
    n = len(ranges)
    inc = 2.0 * math.pi / n
    return LaserScan_(Header_(time_of(stamp), frame), 0.0, inc * (n - 1), inc, period / n,
                      period, 0.0, float(max_range),
                      [float(r) for r in np.asarray(ranges, np.float32)])
