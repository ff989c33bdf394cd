"""The simulator on the wire: one episode's MuJoCo world in real time as a stand-in robot.

`serve_ros2` runs the world one controller tick (20 ms) per period of the system clock and
speaks the ROS 2 topics of `Ros2Topics` over Zenoh: it publishes each new sensor reading
stamped with its capture time (``origin`` + world time), and obeys ``cmd_vel``: a tick in
which a new Twist arrived passes it to the world's low-level controller, a tick without one
passes nothing, so the controller's own TTL watchdog (`RobotSpec.command_ttl`, 0.2 s) stops
the robot when the stream ends. Mode and posture events are applied once each. On ``done``
the episode is scored as the runner scores it (`done_action`) and the server stops; it also
stops at the episode's timeout or when ``stop`` is set. A world tick that takes longer than
the period makes the world fall behind the clock; its readings then carry old stamps (the
deploy side sees them as stale) and the lag is reported, never hidden.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from wavego.deploy import ros2_wire as wire
from wavego.deploy.ros2_node import Ros2Node, Ros2Topics
from wavego.deploy.zenoh_link import ZenohLink
from wavego.eval.closed_loop import done_action
from wavego.robot_spec import Mode
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.world import World
from wavego.types import ZERO_DRIVE, Drive


@dataclass
class ServeStats:
    """What the server did; `to_dict` is its summary JSON."""

    ticks: int = 0
    commands: int = 0  # cmd_vel messages applied
    bad_commands: int = 0  # non-finite cmd_vel replaced by zero
    bad_messages: int = 0  # samples that did not decode
    events: int = 0  # mode and posture events applied
    ttl_stops: int = 0  # times the command stream ended and the watchdog stopped the robot
    max_lag: float = 0.0  # s the world fell behind the clock at worst
    done: bool = False
    metrics: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))


class Inbox:
    """The latest command of each kind, written by the middleware's threads."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.twist: Drive | None = None
        self.mode: Mode | None = None
        self.posture: float | None = None
        self.done = False
        self.bad = 0
        self.bad_msgs = 0


def episode_world(episode: EpisodeSpec, seed: int = 0) -> tuple[ImageNavEnv, World, Any]:
    """The env of ``episode`` reset as the runner resets it (``seed``): env, world, first
    observation dict."""
    env = ImageNavEnv()
    first, _ = env.reset(seed=seed, options={"episode": episode})
    if env.world is None:  # reset always builds one; keeps the type checker honest
        raise RuntimeError("env.reset() built no world")
    return env, env.world, first


def serve_ros2(episode: EpisodeSpec, link: ZenohLink, topics: Ros2Topics | None = None, *,
               stop: threading.Event | None = None, seed: int = 0,
               max_s: float | None = None) -> ServeStats:
    """Serve ``episode`` until done, timeout, ``max_s`` seconds or ``stop``."""
    t = topics or Ros2Topics()
    env, world, _ = episode_world(episode, seed)
    stop = stop or threading.Event()
    stats = ServeStats()
    inbox = Inbox()
    node = Ros2Node("wavego_sim", link, listen=True)
    try:
        _wire_inbox(node, t, inbox)
        pubs = {name: node.publisher(topic, kind) for name, topic, kind in (
            ("rgb", t.rgb, wire.IMAGE), ("depth", t.depth, wire.IMAGE),
            ("scan", t.scan, wire.LASER), ("odom", t.odom, wire.ODOMETRY),
            ("mode", t.mode_state, wire.STRING), ("truth", t.ground_truth, wire.STRING),
            ("state", t.sim_state, wire.STRING))}
        last: dict[str, float] = {}

        def publish(w: World, offset: float, expired: bool) -> None:
            _publish(w, t, pubs, last, offset, expired)
        run_world(env, world, episode, publish, inbox, stats, stop, max_s)
    finally:
        node.close()
    stats.metrics = env.metrics().as_dict()
    return stats


def _wire_inbox(node: Ros2Node, t: Ros2Topics, inbox: Inbox) -> None:
    def bad(_: str) -> None:
        with inbox.lock:
            inbox.bad_msgs += 1

    def on_twist(msg: Any) -> None:
        tw = msg.twist if t.stamped_cmd else msg
        drive = (float(tw.linear.x), float(tw.linear.y), float(tw.angular.z))
        with inbox.lock:
            if all(math.isfinite(v) for v in drive):
                inbox.twist = drive
            else:
                inbox.bad += 1
                inbox.twist = ZERO_DRIVE

    def on_mode(msg: Any) -> None:
        try:
            mode = Mode(msg.data)
        except ValueError:
            bad(msg.data)
            return
        with inbox.lock:
            inbox.mode = mode

    def on_posture(msg: Any) -> None:
        value = float(msg.data)
        if not (math.isfinite(value) and value > 0):
            bad(str(value))
            return
        with inbox.lock:
            inbox.posture = value

    def on_done(_: Any) -> None:
        with inbox.lock:
            inbox.done = True

    node.subscribe(t.cmd_vel, t.cmd_type, on_twist, bad)
    node.subscribe(t.mode_cmd, wire.STRING, on_mode, bad)
    node.subscribe(t.posture_cmd, wire.FLOAT64, on_posture, bad)
    node.subscribe(t.done, wire.STRING, on_done, bad)


def run_world(env: ImageNavEnv, world: World, episode: EpisodeSpec,
              publish: Callable[[World, float, bool], None], inbox: Inbox, stats: ServeStats,
              stop: threading.Event, max_s: float | None) -> None:
    """Tick ``world`` one controller period per period of the clock, obeying ``inbox``
    (a tick without a new drive passes none: the controller's TTL watchdog stops the
    robot); after each tick ``publish(world, offset, ttl_expired)``, with ``offset`` the
    system time of world time 0."""
    ttl = world.cfg.controller.robot.command_ttl
    w0 = world.time
    origin = time.time()
    mono0 = time.monotonic()
    last_drive_t = -math.inf
    stopped = True
    end_s = episode.timeout_s if max_s is None else min(episode.timeout_s, w0 + max_s)
    while world.time < end_s - 1e-9 and not stop.is_set():
        due = mono0 + (world.time - w0)  # the world keeps to the clock, one tick a period
        now = time.monotonic()
        if now < due:
            time.sleep(due - now)
        else:
            stats.max_lag = max(stats.max_lag, now - due)
        with inbox.lock:
            drive, inbox.twist = inbox.twist, None
            mode, inbox.mode = inbox.mode, None
            posture, inbox.posture = inbox.posture, None
            done = inbox.done
            stats.bad_commands, stats.bad_messages = inbox.bad, inbox.bad_msgs
        if done:
            env.step(done_action(world))
            stats.done = True
            return
        if drive is not None:
            stats.commands += 1
            last_drive_t = world.time
            stopped = False
        if mode is not None or posture is not None:
            stats.events += 1
            drive = drive if drive is not None else ZERO_DRIVE
        world.tick(drive, posture, mode)
        stats.ticks += 1
        expired = world.time - last_drive_t > ttl + 1e-9
        if expired and not stopped:
            stopped = True
            stats.ttl_stops += 1
        publish(world, origin - w0, expired)


def _publish(world: World, t: Ros2Topics, pubs: dict[str, Any], last: dict[str, float],
             offset: float, expired: bool) -> None:
    """Publish every reading delivered since the last tick, stamped ``offset`` + capture."""
    snap = world.snapshot()
    if snap.rgbd is not None and last.get("rgbd") != snap.rgbd.stamp:
        last["rgbd"] = snap.rgbd.stamp
        stamp = offset + snap.rgbd.stamp
        rgb, depth = snap.rgbd.payload
        pubs["rgb"](wire.image_rgb8(rgb, stamp, t.camera_frame))
        pubs["depth"](wire.image_depth(depth, stamp, t.camera_frame))
    if snap.lidar is not None and last.get("lidar") != snap.lidar.stamp:
        last["lidar"] = snap.lidar.stamp
        period = 1.0 / world.cfg.sensors.lidar_rate_hz
        pubs["scan"](wire.laser(snap.lidar.payload, world.cfg.sensors.lidar_max_range,
                                offset + snap.lidar.stamp, t.laser_frame, period))
    if snap.proprio is not None and last.get("proprio") != snap.proprio.stamp:
        last["proprio"] = snap.proprio.stamp
        p = snap.proprio.payload
        stamp = offset + snap.proprio.stamp
        pubs["odom"](wire.odometry(stamp, t.odom_frame, t.base_frame, world.odometry(),
                                   p.body_height, p.roll, p.pitch, (p.vx, p.vy, p.wz)))
        target = p.transition_target.value if p.transition_target is not None else None
        pubs["mode"](wire.string(json.dumps({"mode": p.mode.value,
                                             "transition_target": target})))
    now = offset + world.time
    pubs["truth"](wire.string(truth_json(world, now)))
    pubs["state"](wire.string(state_json(world, now, expired)))


def truth_json(world: World, now: float) -> str:
    """The privileged ground truth at system time ``now``: true pose, mode, movers."""
    movers = []
    for mv in world.movers:
        x0, y0 = mv.position_at(world.time)
        x1, y1 = mv.position_at(world.time + 0.1)
        movers.append([x0, y0, (x1 - x0) / 0.1, (y1 - y0) / 0.1, float(mv.radius)])
    return json.dumps({"stamp": now, "pose": list(world.pose()), "mode": world.mode.value,
                       "movers": movers})


def state_json(world: World, now: float, expired: bool) -> str:
    """The served robot's TTL watchdog and velocity set-point (what the tests watch)."""
    return json.dumps({"stamp": now, "ttl_expired": expired,
                       "setpoint": list(world.controller.setpoint), "speed": world.speed()})
