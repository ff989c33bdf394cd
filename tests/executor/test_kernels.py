"""The compiled clearance kernels answer exactly as the numpy reference, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wavego.executor import ClearanceChecker, ClearanceConfig
from wavego.executor import _kernels as kernels
from wavego.executor.clearance import _sweep_poses
from wavego.executor.depth_points import DepthConfig, DepthObstacles
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.types import Observation, Proprio

needs_numba = pytest.mark.skipif(kernels.KERNEL != "numba", reason="numba is not installed")


def _points(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    n_pts, n_samples = int(rng.integers(1, 40)), int(rng.integers(1, 30))
    th = np.cumsum(rng.normal(0.0, 0.1, n_samples))
    return (rng.normal(0.0, 3.0, n_pts), rng.normal(0.0, 3.0, n_pts),
            np.cumsum(rng.normal(0.0, 0.05, n_samples)),
            np.cumsum(rng.normal(0.0, 0.05, n_samples)), np.cos(th), np.sin(th))


@needs_numba
def test_the_compiled_sweep_test_answers_as_the_numpy_reference() -> None:
    rng = np.random.default_rng(0)
    answers = []
    for _ in range(400):
        px, py, xs, ys, c, s = _points(rng)
        hl, hw = 0.35 + rng.uniform(0.0, 0.1), 0.155 + rng.uniform(0.0, 0.1)
        ref = kernels.blocked_numpy(px, py, xs, ys, c, s, hl, hw)
        assert kernels.blocked(px, py, xs, ys, c, s, hl, hw) == ref
        answers.append(ref)
    assert 50 < sum(answers) < 350  # both outcomes well represented


@needs_numba
def test_a_point_at_the_footprint_edge_is_judged_alike() -> None:
    # exactly on the edge (depth 0) at sample 1, outside at sample 0: not inside (> 0 fails)
    px, py = np.array([0.4]), np.array([0.0])
    xs, ys = np.array([-0.1, 0.0]), np.zeros(2)
    c, s = np.ones(2), np.zeros(2)
    for hl in (0.4, math.nextafter(0.4, 1.0)):
        assert kernels.blocked(px, py, xs, ys, c, s, hl, 0.2) == kernels.blocked_numpy(
            px, py, xs, ys, c, s, hl, 0.2)
    assert not kernels.blocked(px, py, xs, ys, c, s, 0.4, 0.2)
    assert kernels.blocked(px, py, xs, ys, c, s, math.nextafter(0.4, 1.0) + 1e-3, 0.2)


@pytest.mark.parametrize("fn", [kernels.blocked, kernels.blocked_numpy])
def test_a_point_already_inside_blocks_only_when_pushed_a_millimetre_deeper(fn: object) -> None:
    # the point sits 2 cm inside the front edge at sample 0; sample 1 moves towards it
    px, py, c, s = np.array([0.38]), np.array([0.0]), np.ones(2), np.zeros(2)
    ys = np.zeros(2)
    for push, want in ((0.0005, False), (0.002, True), (-0.01, False)):
        xs = np.array([0.0, push])
        assert fn(px, py, xs, ys, c, s, 0.4, 0.2) is want  # type: ignore[operator]


def _depth_obs(depth: np.ndarray, mode: Mode, pitch: float, roll: float) -> Observation:
    prop = Proprio(vx=0.0, vy=0.0, wz=0.0, body_height=0.3, roll=roll, pitch=pitch,
                   mode=mode, stamp=1.0)
    return Observation(t=1.0, rgb=np.zeros((*depth.shape, 3), np.uint8), depth=depth,
                       rgbd_stamp=1.0, lidar=np.full(8, 8.0, np.float32), lidar_stamp=1.0,
                       lidar_max_range=8.0, proprio=prop)


@needs_numba
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), stride=st.integers(1, 3),
       mode=st.sampled_from([Mode.WHEEL, Mode.WALK, Mode.CROUCH]),
       max_range=st.sampled_from([2.5, 2.3, 1.7]))
def test_compiled_depth_points_are_the_numpy_points(seed: int, stride: int, mode: Mode,
                                                    max_range: float) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.2, 4.0, (16, 20)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = np.float32(max_range)  # on the range limit
    obs = _depth_obs(depth, mode, float(rng.normal(0, 0.05)), float(rng.normal(0, 0.05)))
    obstacles = DepthObstacles(DEFAULT_ROBOT, DepthConfig(max_range=max_range, stride=stride))
    fast, ref = obstacles._compute(obs), obstacles._compute_numpy(obs)
    assert fast.px.tobytes() == ref.px.tobytes() and fast.py.tobytes() == ref.py.tobytes()


def _vectorised_poses(drive: tuple[float, float, float], first: float,
                      queue: tuple[tuple[float, float, float], ...], step_s: float,
                      tail: float) -> tuple[np.ndarray, ...]:
    """The composition as numpy did it before the sweep went to plain floats."""
    from wavego.executor.clearance import _compose

    head = [(0.0, 0.0, 0.0)]
    _compose(head, ((drive, first),), 0.1, 0.05, 0.1)
    rest_poses = [(0.0, 0.0, 0.0)]
    rest = (*((d, step_s) for d in queue), (queue[-1] if queue else drive, tail))
    _compose(rest_poses, rest, 0.1, 0.05, 0.1)
    arr = np.array(rest_poses[1:], dtype=float).reshape(-1, 3)
    tx, ty, tth = arr[:, 0], arr[:, 1], arr[:, 2]
    x0, y0, th0 = head[-1]
    c, s = math.cos(th0), math.sin(th0)
    h = np.array(head)
    return (np.concatenate([h[:, 0], x0 + c * tx - s * ty]),
            np.concatenate([h[:, 1], y0 + s * tx + c * ty]),
            np.concatenate([h[:, 2], th0 + tth]))


@settings(max_examples=60, deadline=None)
@given(v=st.tuples(st.floats(-1, 1), st.floats(-0.3, 0.3), st.floats(-1.5, 1.5)),
       first=st.floats(0.0, 0.3), n_queue=st.integers(0, 8), tail=st.floats(0.0, 0.5))
def test_sweep_samples_are_the_vectorised_samples(v: tuple[float, float, float], first: float,
                                                  n_queue: int, tail: float) -> None:
    queue = tuple((v[0] * 0.9 ** i, v[1], v[2] * 1.1 ** i) for i in range(n_queue))
    got = _sweep_poses(v, first, queue, 0.1, tail, 0.1, 0.05)
    want = _vectorised_poses(v, first, queue, 0.1, tail)
    for g, w in zip(got, want, strict=True):
        assert g.tobytes() == w.tobytes()


def test_the_checker_sweeps_with_whichever_kernel_is_installed() -> None:
    ranges = np.full(360, 8.0, np.float32)
    ranges[0] = 1.0  # a return 1 m ahead
    obs = _depth_obs(np.full((8, 8), 9.0, np.float32), Mode.WALK, 0.0, 0.0)
    obs = Observation(t=1.0, rgb=obs.rgb, depth=obs.depth, rgbd_stamp=1.0, lidar=ranges,
                      lidar_stamp=1.0, lidar_max_range=8.0, proprio=obs.proprio)
    checker = ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig())
    assert not checker.swept_clear(obs, (0.5, 0.0, 0.0), 0.1, queue=((0.5, 0.0, 0.0),) * 8)
    assert checker.swept_clear(obs, (-0.5, 0.0, 0.0), 0.1, queue=((-0.5, 0.0, 0.0),) * 8)
