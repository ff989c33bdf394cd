"""Dead-reckoning odometry: drift of the configured size, repeatable, apart from every other
random stream of the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wavego.errors import ConfigError
from wavego.sim.config import SimConfig
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import make_suite
from wavego.sim.odometry import Odometry, OdometryConfig, OdometryErrors, in_frame
from wavego.sim.scene import Room, Scene
from wavego.sim.world import World


def _straight(odo: Odometry, metres: float, step: float = 0.02, dt: float = 0.02) -> None:
    """Feed a straight drive along +x from the origin, ``step`` m per tick."""
    for k in range(1, round(metres / step) + 1):
        odo.update((k * step, 0.0, 0.0), dt)


def test_error_draw_is_repeatable_and_inside_the_configured_ranges() -> None:
    cfg = OdometryConfig()
    a = [OdometryErrors.draw(cfg, np.random.default_rng(s)) for s in range(50)]
    b = [OdometryErrors.draw(cfg, np.random.default_rng(s)) for s in range(50)]
    assert a == b
    assert all(0.01 <= abs(e.scale) <= 0.03 for e in a)
    assert all(math.radians(0.5) <= abs(e.heading_per_m) <= math.radians(1.0) for e in a)
    assert all(abs(e.gyro_bias) <= 0.001 for e in a)
    assert {math.copysign(1, e.scale) for e in a} == {-1.0, 1.0}  # both signs occur


def test_scale_error_stretches_distance_by_the_drawn_factor() -> None:
    cfg = OdometryConfig(scale_error=(0.02, 0.02), heading_drift_deg_per_m=(0.0, 0.0),
                         gyro_bias_radps=(0.0, 0.0), translation_noise=0.0, heading_noise=0.0)
    odo = Odometry((0.0, 0.0, 0.0), cfg, np.random.default_rng(1))
    _straight(odo, 10.0)
    x, y, yaw = odo.pose()
    assert x == pytest.approx(10.0 * (1 + odo.errors.scale), abs=1e-9)
    assert abs(x - 10.0) == pytest.approx(0.2, abs=1e-9)
    assert y == pytest.approx(0.0, abs=1e-12) and yaw == pytest.approx(0.0, abs=1e-12)


def test_heading_drift_turns_the_estimate_per_metre_travelled() -> None:
    cfg = OdometryConfig(scale_error=(0.0, 0.0), heading_drift_deg_per_m=(1.0, 1.0),
                         gyro_bias_radps=(0.0, 0.0), translation_noise=0.0, heading_noise=0.0)
    odo = Odometry((0.0, 0.0, 0.0), cfg, np.random.default_rng(2))
    _straight(odo, 5.0)
    _, y, yaw = odo.pose()
    assert abs(yaw) == pytest.approx(math.radians(5.0), rel=1e-6)
    # lateral error of a constant curvature h: ≈ h · d² / 2
    assert abs(y) == pytest.approx(math.radians(1.0) * 25.0 / 2, rel=0.02)


def test_gyro_bias_drifts_the_heading_while_standing_still() -> None:
    cfg = OdometryConfig(scale_error=(0.0, 0.0), heading_drift_deg_per_m=(0.0, 0.0),
                         gyro_bias_radps=(0.001, 0.001), translation_noise=0.0,
                         heading_noise=0.0)
    odo = Odometry((1.0, 2.0, 0.5), cfg, np.random.default_rng(3))
    for _ in range(500):  # 10 s still
        odo.update((1.0, 2.0, 0.5), 0.02)
    x, y, yaw = odo.pose()
    assert (x, y) == (0.0, 0.0)
    assert abs(yaw) == pytest.approx(0.01, rel=1e-6)


def test_exact_odometry_is_the_true_pose_in_the_start_frame() -> None:
    start = (1.0, -2.0, 0.7)
    odo = Odometry(start, OdometryConfig.exact(), np.random.default_rng(0))
    pose = start
    for k in range(200):  # an arc: forward, sideways and turning
        x, y, yaw = pose
        pose = (x + 0.02 * math.cos(yaw) - 0.005 * math.sin(yaw),
                y + 0.02 * math.sin(yaw) + 0.005 * math.cos(yaw), yaw + 0.01 * (k % 7 - 3))
        odo.update(pose, 0.02)
    assert odo.pose() == pytest.approx(in_frame(start, pose), abs=1e-9)


def test_bad_config_is_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match="scale_error"):
        OdometryConfig(scale_error=(0.03, 0.01))
    with pytest.raises(ConfigError, match="heading_noise"):
        OdometryConfig(heading_noise=-1.0)


def test_world_odometry_starts_at_zero_and_tracks_motion() -> None:
    scene = Scene("T", 0, (-1.0, -2.0, 6.0, 2.0), (Room(-1.0, -2.0, 6.0, 2.0),), (), (),
                  (0.5, 0.5, 0.5))
    start = (0.0, 0.0, 0.3)
    worlds = [World(scene, start, [], SimConfig(), np.random.default_rng(0),
                    odometry_rng=np.random.default_rng(9)) for _ in range(2)]
    assert worlds[0].odometry() == (0.0, 0.0, 0.0)
    for w in worlds:
        for _ in range(150):
            w.tick((0.8, 0.0, 0.0))
    a, b = worlds[0].odometry(), worlds[1].odometry()
    assert a == b
    truth = in_frame(start, worlds[0].pose())
    assert truth[0] > 1.5
    assert math.dist(a[:2], truth[:2]) < 0.05 * truth[0] + 0.05  # a few % of the distance


def test_env_odometry_is_repeatable_and_leaves_every_other_stream_alone() -> None:
    ep = make_suite("id", 1, 0)[0]
    exact = SimConfig(odometry=OdometryConfig.exact())
    runs = []
    for cfg in (SimConfig(), SimConfig(), exact):
        env = ImageNavEnv(config=cfg)
        obs, _ = env.reset(seed=4, options={"episode": ep})
        assert env.world is not None
        trace = [env.world.odometry()]
        for _ in range(20):
            obs, *_ = env.step({"drive": np.array([0.6, 0.0, 0.3], np.float32),
                                "posture": np.array([0.34], np.float32),
                                "mode_event": 0, "done": 0})
            trace.append(env.world.odometry())
        runs.append((trace, obs, env.world.pose()))
    (t1, o1, p1), (t2, _, p2), (t3, o3, p3) = runs
    assert t1 == t2 and p1 == p2
    assert t1 != t3  # the drift is there ...
    assert p1 == p3  # ... and the true motion, images and LiDAR do not depend on it
    for key in ("rgb", "depth", "lidar", "proprio"):
        assert np.array_equal(o1[key], o3[key])
