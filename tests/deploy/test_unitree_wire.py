"""The Unitree SDK2 plant on the wire: real CycloneDDS on the loopback interface only
(AllowMulticast false, 127.0.0.1 the only peer), a fresh DDS domain id per test, processes
started and stopped here, every wait bounded."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wavego.deploy import unitree_wire as uw
from wavego.deploy.dds_link import DdsLink, DdsNode
from wavego.deploy.serve import Inbox
from wavego.deploy.unitree_plant import UnitreePlant
from wavego.deploy.unitree_serve import UnitreeTopics, _SportService
from wavego.deploy.zenoh_link import PlantUnavailable
from wavego.errors import ConfigError, InvalidValue
from wavego.executor import FixedK, MemoryAudit, RuntimeConfig
from wavego.executor.realtime import WallClockRuntime, run_ticks
from wavego.reasoner import initial_task_state
from wavego.robot_spec import Mode
from wavego.types import Command, Observation, VetoCode

# domain ids apart from other test processes on this host (one per test in this process)
_DOMAINS = itertools.count(100 + (os.getpid() % 12) * 10)


def _link(**kw: Any) -> DdsLink:
    return DdsLink(domain=next(_DOMAINS), **kw)


def _until(cond: Any, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


def test_config_binds_loopback_only_with_multicast_off(tmp_path: Path) -> None:
    link = _link(trace=str(tmp_path / "cdds.log"))
    root = ET.fromstring(link.xml())
    ifaces = [e.get("name") for e in root.iter("NetworkInterface")]
    assert ifaces == ["lo"]
    assert [e.text for e in root.iter("AllowMulticast")] == ["false"]
    assert [e.get("Address") for e in root.iter("Peer")] == ["127.0.0.1"]
    node = DdsNode(link)  # a real participant: CycloneDDS says what it bound
    node.close()
    log = (tmp_path / "cdds.log").read_text()
    assert "selected interfaces: lo " in log and "ownip: udp/127.0.0.1" in log
    with pytest.raises(ConfigError, match="peers"):
        DdsLink(peers=("10.0.0.2",))
    with pytest.raises(ConfigError, match="iface"):
        DdsLink(iface="eth0; rm")
    robot = DdsLink(iface="eth0", peers=("192.168.123.161",))  # only when named explicitly
    assert "<AllowMulticast>true" in robot.xml() and 'name="eth0"' in robot.xml()


def test_idl_round_trip_and_sport_requests() -> None:
    req = uw.Request_.deserialize(uw.move(0.4, -0.1, 0.2, 7).serialize())
    assert req.header.identity.api_id == uw.API_MOVE and req.header.policy.noreply
    assert uw.parameter(req) == {"x": 0.4, "y": -0.1, "z": 0.2}
    rgb = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    back = uw.Image_.deserialize(uw.image_rgb8(rgb, 12.25, "cam").serialize())
    assert np.array_equal(uw.rgb_of(back), rgb) and uw.seconds(back.header.stamp) == 12.25
    scan = uw.LaserScan_.deserialize(uw.laser(np.full(8, 3.0), 8.0, 1.0, "l", 0.05)
                                     .serialize())
    assert scan.ranges == [3.0] * 8 and scan.range_max == 8.0
    with pytest.raises(InvalidValue, match="gait_type"):
        uw.mode_of_gait(9)


def test_sport_service_answers_and_rejects(tmp_path: Path) -> None:
    link, t = _link(), UnitreeTopics()
    server, client = DdsNode(link), DdsNode(link)
    inbox = Inbox()
    answers: list[tuple[int, int]] = []
    try:
        _SportService(server, t, inbox)
        client.reader(t.sport_response, uw.Response_, lambda m: answers.append(
            (int(m.header.identity.api_id), int(m.header.status.code))), lambda _: None)
        send = client.writer(t.sport_request, uw.Request_)
        assert _until(lambda: (send(uw.request(uw.API_SWITCH_GAIT, {"data": 2}, 1,
                                               noreply=False)), bool(answers))[1], 5.0)
        send(uw.move(0.3, 0.0, 0.1, 2))
        send(uw.request(uw.API_SWITCH_GAIT, {"data": 9}, 3, noreply=False))
        send(uw.request(2044, {}, 4, noreply=False))
        assert _until(lambda: {(uw.API_SWITCH_GAIT, uw.RPC_ERR_SERVER_API_PARAMETER),
                               (2044, uw.RPC_ERR_SERVER_API_NOT_IMPL)} <= set(answers), 5.0)
    finally:
        client.close()
        server.close()
    assert (uw.API_SWITCH_GAIT, uw.RPC_OK) in answers
    assert inbox.mode is Mode.CROUCH and inbox.twist == (0.3, 0.0, 0.1)


def test_no_robot_answering_is_a_clear_error_within_seconds() -> None:
    t0 = time.monotonic()
    plant = UnitreePlant(_link())
    try:
        with pytest.raises(PlantUnavailable, match="rt/sportmodestate"):
            plant.wait_ready(1.5)
    finally:
        plant.close()
    assert time.monotonic() - t0 < 5.0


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


class _TestRobot:
    """A TEST DEVICE Go2-W on the wire: synthetic sport state and sensors from a thread
    (``silence`` names topics to stop), records the Move requests it receives."""

    def __init__(self, link: DdsLink, t: UnitreeTopics) -> None:
        self.node = DdsNode(link)
        self.silence: set[str] = set()
        self.moves: list[tuple[float, tuple[float, float, float]]] = []
        self._stop = threading.Event()
        n = self.node
        self.pub = {"state": n.writer(t.sport_state, uw.SportModeState_),
                    "rgb": n.writer(t.rgb, uw.Image_), "depth": n.writer(t.depth, uw.Image_),
                    "scan": n.writer(t.scan, uw.LaserScan_)}
        n.reader(t.sport_request, uw.Request_, self._on_request, lambda _: None)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _on_request(self, req: uw.Request_) -> None:
        if req.header.identity.api_id == uw.API_MOVE:
            p = uw.parameter(req)
            self.moves.append((time.time(), (p["x"], p["y"], p["z"])))

    def _state(self, now: float) -> uw.SportModeState_:
        return uw.SportModeState_(
            uw.timespec(now), 0, uw.IMUState_([1.0, 0, 0, 0], [0.0] * 3, [0.0] * 3,
                                              [0.0] * 3, 30),
            0, 0.0, uw.GAITS[Mode.WALK], 0.0, [0.0, 0.0, 0.3], 0.3, [0.0] * 3, 0.0,
            [0.0] * 4, [0] * 4, [0.0] * 12, [0.0] * 12,
            [uw.PathPoint_(0, 0, 0, 0, 0, 0, 0) for _ in range(10)])

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            now = time.time()
            if k % 5 == 0:
                self.pub["rgb"](uw.image_rgb8(np.full((6, 8, 3), 100, np.uint8), now, "c"))
                self.pub["depth"](uw.image_depth(np.full((6, 8), 9.0, np.float32), now, "c"))
            if k % 2 == 0 and "scan" not in self.silence:
                beams = 2 if "bad_scan" in self.silence else 180  # 2 beams: a malformed scan
                self.pub["scan"](uw.laser(np.full(beams, 8.0, np.float32), 8.0, now, "l", 0.05))
            self.pub["state"](self._state(now))
            k += 1
            time.sleep(0.01)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.node.close()


@pytest.mark.parametrize("fault", ["scan", "bad_scan"])
def test_silent_or_malformed_scan_stops_the_robot_within_a_tick(fault: str) -> None:
    link, t = _link(), UnitreeTopics()
    robot = _TestRobot(link, t)
    plant = UnitreePlant(link, t)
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
        time.sleep(0.2)
    finally:
        plant.close()
        robot.close()
    assert any(c.moving for _, c in rows[:60]), "never drove before the silence"
    limit = cfg.freshness.max_lidar_age
    stale = [i for i, (o, _) in enumerate(rows) if i >= 60 and o.t - o.lidar_stamp > limit]
    assert stale, "the scan never went stale"
    assert not any(c.moving for _, c in rows[stale[0]:])  # zero from the first stale tick
    assert VetoCode.STALE_SENSING in [r.veto for r in rt.audit.records]  # type: ignore[attr-defined]
    if fault == "bad_scan":
        assert plant.bad_messages > 0 and "lidar" in (plant.last_bad or "")
    assert any(v != (0.0, 0.0, 0.0) for _, v in robot.moves[:50])
    assert robot.moves[-5:] and all(v == (0.0, 0.0, 0.0) for _, v in robot.moves[-5:])


def _wavego(*args: str, log: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    exe = Path(sys.executable).with_name("wavego")
    return subprocess.Popen([str(exe), *args], env=env,
                            stdout=log.open("wb"), stderr=subprocess.STDOUT)


def test_kill_9_of_deploy_stops_the_served_robot_within_the_ttl(tmp_path: Path) -> None:
    link = _link()
    dom = str(link.domain)
    serve = _wavego("sim", "serve", "--plant", "unitree", "--suite", "id", "--episode", "0",
                    "--dds-domain", dom, "--max-s", "60", "--out", str(tmp_path / "serve"),
                    log=tmp_path / "serve.log")
    deploy = None
    node = DdsNode(link)
    states: list[tuple[float, dict[str, Any]]] = []
    try:
        node.reader(UnitreeTopics().sim_state, uw.String_,
                    lambda m: states.append((time.time(), json.loads(m.data))), lambda _: None)
        deploy = _wavego("deploy", "--plant", "unitree", "--suite", "id", "--episode", "0",
                         "--dds-domain", dom, "--out", str(tmp_path / "deploy"),
                         log=tmp_path / "deploy.log")
        end = time.monotonic() + 60
        while time.monotonic() < end:  # wait until the robot drives
            if states and states[-1][1]["speed"] > 0.2:
                break
            assert deploy.poll() is None, (tmp_path / "deploy.log").read_text()
            assert serve.poll() is None, (tmp_path / "serve.log").read_text()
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
        node.close()
        serve.send_signal(signal.SIGTERM)
        serve.wait(timeout=20)
    after = [(t - t_kill, s) for t, s in states if t >= t_kill]
    stop_at = next(dt for dt, s in after if s["ttl_expired"])
    assert stop_at <= 0.2 + 0.05  # the TTL, plus one served tick and the wire
    assert all(s["setpoint"] == [0.0, 0.0, 0.0] for dt, s in after if dt > 1.2)
    print(f"kill -9 -> watchdog zero after {stop_at * 1e3:.0f} ms")
