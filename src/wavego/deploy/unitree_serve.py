"""The simulator as a Go2-W on the Unitree SDK2 wire (CycloneDDS, `unitree_wire`).

`serve_unitree` runs the episode's world in real time (`serve.run_world`, as the ROS 2
server does) and answers the sport service: ``Move`` (api 1008) sets the drive for the
next tick only, so the low-level controller's own TTL watchdog (0.2 s) stops the robot
when the requests stop; ``StopMove`` is an explicit zero; ``SwitchGait`` (1011) with a
gait index of `unitree_wire.GAITS` is a mode event and ``BodyHeight`` (1013) a posture
command, each answered on ``rt/api/sport/response`` (code 0, or 3204 for a bad parameter,
3203 for an api it does not serve). It publishes ``SportModeState_`` on
``rt/sportmodestate`` at the proprioception rate (position and ``imu_state.rpy[2]`` the
drifting odometry, ``velocity`` in that frame, ``gait_type`` the current mode's gait or,
with ``progress`` 1, the target of a transition under way), the camera and the LiDAR as
ROS 2 topics on the same domain, and the simulator's own ``rt/wavego/ground_truth`` (read
only by the reference predictor, a test device), ``rt/wavego/sim_state`` and
``rt/wavego/done``.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, fields
from typing import Any

from wavego.deploy import unitree_wire as uw
from wavego.deploy.dds_link import DdsLink, DdsNode
from wavego.deploy.serve import (
    Inbox,
    ServeStats,
    episode_world,
    run_world,
    state_json,
    truth_json,
)
from wavego.errors import InvalidValue
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.world import World
from wavego.types import ZERO_DRIVE


@dataclass(frozen=True)
class UnitreeTopics:
    """DDS topic names (the ``rt/`` prefix is ROS 2's, as the SDK uses it) and frame ids."""

    sport_request: str = uw.SPORT_REQUEST
    sport_response: str = uw.SPORT_RESPONSE
    sport_state: str = uw.SPORT_STATE
    rgb: str = "rt/camera/color/image_raw"
    depth: str = "rt/camera/depth/image_raw"
    scan: str = "rt/scan"
    ground_truth: str = "rt/wavego/ground_truth"
    sim_state: str = "rt/wavego/sim_state"
    done: str = "rt/wavego/done"
    camera_frame: str = "camera_link"
    laser_frame: str = "laser"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not f.name.endswith("_frame") and (
                    not value or " " in value or value.startswith("/")):
                raise InvalidValue(f.name, value, "must be a DDS topic name like rt/scan")


def sport_state(world: World, stamp: float) -> uw.SportModeState_ | None:
    """The world's latest proprioception as ``SportModeState_`` (None before the first)."""
    snap = world.snapshot()
    if snap.proprio is None:
        return None
    p = snap.proprio.payload
    x, y, yaw = world.odometry()
    c, s = math.cos(yaw), math.sin(yaw)
    target = p.transition_target
    gait = uw.GAITS[target if target is not None else p.mode]
    cr, sr, cp, sp = (math.cos(p.roll / 2), math.sin(p.roll / 2), math.cos(p.pitch / 2),
                      math.sin(p.pitch / 2))
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    quat = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]  # w, x, y, z
    return uw.SportModeState_(
        stamp=uw.timespec(stamp), error_code=0,
        imu_state=uw.IMUState_(quat, [0.0, 0.0, p.wz], [0.0, 0.0, 9.81],
                               [p.roll, p.pitch, yaw], 30),
        mode=0, progress=1.0 if target is not None else 0.0, gait_type=gait,
        foot_raise_height=0.0, position=[x, y, p.body_height], body_height=p.body_height,
        velocity=[c * p.vx - s * p.vy, s * p.vx + c * p.vy, 0.0], yaw_speed=p.wz,
        range_obstacle=[0.0] * 4, foot_force=[0] * 4, foot_position_body=[0.0] * 12,
        foot_speed_body=[0.0] * 12,
        path_point=[uw.PathPoint_(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) for _ in range(10)])


class _SportService:
    """Answers the sport requests into ``inbox`` (on CycloneDDS's threads)."""

    def __init__(self, node: DdsNode, t: UnitreeTopics, inbox: Inbox) -> None:
        self.inbox = inbox
        self._respond = node.writer(t.sport_response, uw.Response_)
        node.reader(t.sport_request, uw.Request_, self._on_request, self._bad)
        node.reader(t.done, uw.String_, self._on_done, self._bad)

    def _bad(self, _: str) -> None:
        with self.inbox.lock:
            self.inbox.bad_msgs += 1

    def _on_done(self, _: Any) -> None:
        with self.inbox.lock:
            self.inbox.done = True

    def _on_request(self, req: uw.Request_) -> None:
        api = int(req.header.identity.api_id)
        code = uw.RPC_OK
        try:
            body = uw.parameter(req)
            if api == uw.API_MOVE:
                drive = (float(body["x"]), float(body["y"]), float(body["z"]))
                with self.inbox.lock:
                    if all(math.isfinite(v) for v in drive):
                        self.inbox.twist = drive
                    else:
                        self.inbox.bad += 1
                        self.inbox.twist = ZERO_DRIVE
            elif api == uw.API_STOP_MOVE:
                with self.inbox.lock:
                    self.inbox.twist = ZERO_DRIVE
            elif api == uw.API_SWITCH_GAIT:
                mode = uw.mode_of_gait(int(body["data"]))
                with self.inbox.lock:
                    self.inbox.mode = mode
            elif api == uw.API_BODY_HEIGHT:
                h = float(body["data"])
                if not (math.isfinite(h) and h > 0):
                    raise InvalidValue("data", h, "body height must be a positive number")
                with self.inbox.lock:
                    self.inbox.posture = h
            else:
                code = uw.RPC_ERR_SERVER_API_NOT_IMPL
        except (InvalidValue, KeyError, TypeError, ValueError):
            self._bad("parameter")
            code = uw.RPC_ERR_SERVER_API_PARAMETER
        if not req.header.policy.noreply:
            self._respond(uw.response(req, code))


def serve_unitree(episode: EpisodeSpec, link: DdsLink, topics: UnitreeTopics | None = None,
                  *, stop: threading.Event | None = None, seed: int = 0,
                  max_s: float | None = None) -> ServeStats:
    """Serve ``episode`` on the Unitree wire until done, timeout, ``max_s`` or ``stop``."""
    t = topics or UnitreeTopics()
    env, world, _ = episode_world(episode, seed)
    stop = stop or threading.Event()
    stats = ServeStats()
    inbox = Inbox()
    node = DdsNode(link)
    try:
        _SportService(node, t, inbox)
        pub = {"state": node.writer(t.sport_state, uw.SportModeState_),
               "rgb": node.writer(t.rgb, uw.Image_), "depth": node.writer(t.depth, uw.Image_),
               "scan": node.writer(t.scan, uw.LaserScan_),
               "truth": node.writer(t.ground_truth, uw.String_),
               "sim": node.writer(t.sim_state, uw.String_)}
        last: dict[str, float] = {}

        def publish(w: World, offset: float, expired: bool) -> None:
            snap = w.snapshot()
            if snap.rgbd is not None and last.get("rgbd") != snap.rgbd.stamp:
                last["rgbd"] = snap.rgbd.stamp
                rgb, depth = snap.rgbd.payload
                pub["rgb"](uw.image_rgb8(rgb, offset + snap.rgbd.stamp, t.camera_frame))
                pub["depth"](uw.image_depth(depth, offset + snap.rgbd.stamp, t.camera_frame))
            if snap.lidar is not None and last.get("lidar") != snap.lidar.stamp:
                last["lidar"] = snap.lidar.stamp
                pub["scan"](uw.laser(snap.lidar.payload, w.cfg.sensors.lidar_max_range,
                                     offset + snap.lidar.stamp, t.laser_frame,
                                     1.0 / w.cfg.sensors.lidar_rate_hz))
            if snap.proprio is not None and last.get("proprio") != snap.proprio.stamp:
                last["proprio"] = snap.proprio.stamp
                state = sport_state(w, offset + snap.proprio.stamp)
                if state is not None:
                    pub["state"](state)
            now = offset + w.time
            pub["truth"](uw.String_(truth_json(w, now)))
            pub["sim"](uw.String_(state_json(w, now, expired)))
        run_world(env, world, episode, publish, inbox, stats, stop, max_s)
    finally:
        node.close()
    stats.metrics = env.metrics().as_dict()
    return stats
