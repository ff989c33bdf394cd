"""The ROS 2 plant on the wire: real zenoh sessions on 127.0.0.1 only (multicast scouting
off, explicit tcp endpoints on free ports), processes started and stopped here, every wait
bounded."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wavego.deploy import ros2_wire as wire
from wavego.deploy.ros2_node import Ros2Node, Ros2Topics
from wavego.deploy.ros2_plant import Ros2Plant
from wavego.deploy.zenoh_link import PlantUnavailable, ZenohLink
from wavego.errors import ConfigError
from wavego.executor import FixedK, MemoryAudit, RuntimeConfig
from wavego.executor.realtime import WallClockRuntime, run_ticks
from wavego.reasoner import initial_task_state
from wavego.types import Command, Observation, VetoCode


class _Forward:
    """TEST DEVICE predictor: H steps of one forward drive in the current mode."""

    def predict(self, context: Any) -> dict[str, Any]:
        h = 16
        return {"latent": np.zeros((h, 4), np.float32),
                "action": np.tile(np.array([0.4, 0.0, 0.0]), (h, 1)),
                "posture": np.full(h, context.observation.proprio.body_height),
                "mode": (context.mode,) * h, "action_entropy": np.full(h, 0.5),
                "disagreement": np.zeros(h)}


class _ZeroRisk:
    def step_risk(self, observation: object, prediction: object) -> np.ndarray:
        return np.full(16, 0.001)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _link() -> ZenohLink:
    return ZenohLink(f"tcp/127.0.0.1:{_free_port()}")


def test_config_stays_on_loopback_with_scouting_off() -> None:
    link = _link()
    for listen in (True, False):
        conf = json.loads(link.config(listen=listen).get_json("scouting"))
        assert conf["multicast"]["enabled"] is False and conf["gossip"]["enabled"] is False
    assert json.loads(link.config(listen=False).get_json("listen/endpoints")) == []
    assert json.loads(link.config(listen=True).get_json("listen/endpoints")) == [link.endpoint]
    with pytest.raises(ConfigError, match="endpoint"):
        ZenohLink("udp/224.0.0.224:7446")


def test_key_expression_and_cdr_round_trip() -> None:
    key = wire.key_expr(0, "/robot/cmd_vel", wire.TWIST)
    assert key.startswith("0/robot/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_")
    assert len(key.rsplit("RIHS01_", 1)[1]) == 64
    rgb = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    back = wire.decode(wire.encode(wire.image_rgb8(rgb, 12.25, "cam"), wire.IMAGE), wire.IMAGE)
    assert np.array_equal(wire.rgb_of(back), rgb) and wire.stamp_of(back) == 12.25
    odom = wire.odometry(3.0, "odom", "base_link", (1.0, 2.0, 0.5), 0.3, 0.02, -0.01,
                         (0.4, 0.0, 0.1))
    back = wire.decode(wire.encode(odom, wire.ODOMETRY), wire.ODOMETRY)
    assert np.allclose(wire.euler(back.pose.pose.orientation), (0.02, -0.01, 0.5))


def test_no_robot_answering_is_a_clear_error_within_seconds() -> None:
    t0 = time.monotonic()
    plant = Ros2Plant(_link())
    try:
        with pytest.raises(PlantUnavailable, match="/scan"):
            plant.wait_ready(1.5)
    finally:
        plant.close()
    assert time.monotonic() - t0 < 5.0


class _TestRobot:
    """A TEST DEVICE robot on the wire: publishes synthetic sensors at their rates from a
    thread (``silence`` names topics to stop), records the cmd_vel it receives."""

    def __init__(self, link: ZenohLink, topics: Ros2Topics) -> None:
        self.node = Ros2Node("test_robot", link, listen=True)
        self.t = topics
        self.silence: set[str] = set()
        self.received: list[tuple[float, tuple[float, float, float]]] = []
        self._stop = threading.Event()
        self.pub = {name: self.node.publisher(topic, kind) for name, topic, kind in (
            ("rgb", topics.rgb, wire.IMAGE), ("depth", topics.depth, wire.IMAGE),
            ("scan", topics.scan, wire.LASER), ("odom", topics.odom, wire.ODOMETRY),
            ("mode", topics.mode_state, wire.STRING))}
        self.node.subscribe(topics.cmd_vel, wire.TWIST, self._on_cmd, lambda _: None)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _on_cmd(self, msg: Any) -> None:
        self.received.append((time.time(), (msg.linear.x, msg.linear.y, msg.angular.z)))

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            now = time.time()
            if k % 5 == 0 and "rgb" not in self.silence:
                self.pub["rgb"](wire.image_rgb8(np.full((6, 8, 3), 100, np.uint8), now, "c"))
                self.pub["depth"](wire.image_depth(np.full((6, 8), 9.0, np.float32), now, "c"))
            if k % 2 == 0 and "scan" not in self.silence:
                beams = 2 if "bad_scan" in self.silence else 180  # 2 beams: a malformed scan
                self.pub["scan"](wire.laser(np.full(beams, 8.0, np.float32), 8.0, now, "l",
                                            0.05))
            self.pub["odom"](wire.odometry(now, "odom", "base_link", (0.0, 0.0, 0.0), 0.3, 0.0,
                                           0.0, (0.0, 0.0, 0.0)))
            self.pub["mode"](wire.string('{"mode": "walk", "transition_target": null}'))
            k += 1
            time.sleep(0.01)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.node.close()


@pytest.mark.parametrize("fault", ["scan", "bad_scan"])
def test_silent_or_malformed_scan_stops_the_robot_within_a_tick(fault: str) -> None:
    link, topics = _link(), Ros2Topics()
    robot = _TestRobot(link, topics)
    plant = Ros2Plant(link, topics)
    rows: list[tuple[Observation, Command]] = []
    try:
        plant.wait_ready(5.0)
        cfg = RuntimeConfig()
        rt = WallClockRuntime(predictor=_Forward(), risk=_ZeroRisk(), selector=FixedK(8),  # type: ignore[arg-type]
                              goal_image=np.full((6, 8, 3), 100, np.uint8),
                              task_state=initial_task_state(None), config=cfg,
                              audit=MemoryAudit())

        def on_tick(obs: Observation, cmd: Command) -> None:
            rows.append((obs, cmd))
            if len(rows) == 60:
                robot.silence.add(fault)
        with rt:
            run_ticks(rt, plant, period=0.02, stop=lambda o, c: False, max_ticks=100,
                      on_tick=on_tick)
    finally:
        plant.close()
        robot.close()
    assert any(c.moving for _, c in rows[:60]), "never drove before the silence"
    limit = cfg.freshness.max_lidar_age
    stale = [i for i, (o, _) in enumerate(rows) if i >= 60 and o.t - o.lidar_stamp > limit]
    assert stale, "the scan never went stale"
    assert not any(c.moving for _, c in rows[stale[0]:])  # zero from the first stale tick
    vetoes = [r.veto for r in rt.audit.records]  # type: ignore[attr-defined]
    assert VetoCode.STALE_SENSING in vetoes
    if fault == "bad_scan":
        assert plant.bad_messages > 0 and "lidar" in (plant.last_bad or "")
    last_rx = robot.received[-5:]
    assert last_rx and all(v == (0.0, 0.0, 0.0) for _, v in last_rx)


def _wavego(*args: str, log: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    exe = Path(sys.executable).with_name("wavego")
    return subprocess.Popen([str(exe), *args], env=env,
                            stdout=log.open("wb"), stderr=subprocess.STDOUT)


def test_kill_9_of_deploy_stops_the_served_robot_within_the_ttl(tmp_path: Path) -> None:
    link = _link()
    serve = _wavego("sim", "serve", "--suite", "id", "--episode", "0", "--endpoint",
                    link.endpoint, "--max-s", "60", "--out", str(tmp_path / "serve"),
                    log=tmp_path / "serve.log")
    deploy = None
    node = None
    states: list[tuple[float, dict[str, Any]]] = []
    try:
        time.sleep(1.0)
        node = Ros2Node("test_watch", link, listen=False)
        node.subscribe(Ros2Topics().sim_state, wire.STRING,
                       lambda m: states.append((time.time(), json.loads(m.data))),
                       lambda _: None)
        deploy = _wavego("deploy", "--plant", "ros2", "--suite", "id", "--episode", "0",
                         "--endpoint", link.endpoint, "--out", str(tmp_path / "deploy"),
                         log=tmp_path / "deploy.log")
        end = time.monotonic() + 60
        while time.monotonic() < end:  # wait until the robot drives
            if states and states[-1][1]["speed"] > 0.2:
                break
            assert deploy.poll() is None, (tmp_path / "deploy.log").read_text()
            time.sleep(0.05)
        else:
            pytest.fail("the served robot never drove")
        time.sleep(0.5)
        t_kill = time.time()
        deploy.send_signal(signal.SIGKILL)
        deploy.wait(timeout=10)
        time.sleep(1.5)
    finally:
        if deploy is not None and deploy.poll() is None:
            deploy.kill()
        if node is not None:
            node.close()
        serve.send_signal(signal.SIGTERM)
        serve.wait(timeout=20)
    after = [(t - t_kill, s) for t, s in states if t >= t_kill]
    stop_at = next(dt for dt, s in after if s["ttl_expired"])
    assert stop_at <= 0.2 + 0.05  # the TTL, plus one served tick and the wire
    assert all(s["setpoint"] == [0.0, 0.0, 0.0] for dt, s in after if dt > 1.2)
    print(f"kill -9 -> watchdog zero after {stop_at * 1e3:.0f} ms")
