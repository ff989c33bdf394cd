"""Moving obstacles: continuous, seeded, obstacle-free schedules that keep episodes solvable."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from wavego.errors import InfeasibleEpisode, InvalidValue
from wavego.sim.planner import ModeAwarePlanner, ReferencePath
from wavego.sim.scene import FAMILY_A, Scene, SceneGrid, generate_scene
from wavego.sim.schedule import MovingObstacle, dynamic_ood_schedule, id_schedule

RGBA = (0.5, 0.5, 0.5, 1.0)


def test_waits_then_moves_at_constant_speed() -> None:
    m = MovingObstacle(0.2, 1.5, RGBA, ((0.0, 0.0), (2.0, 0.0)), speed=0.5, start_time=1.0)
    assert m.position_at(0.0) == (0.0, 0.0)
    assert m.position_at(1.0) == (0.0, 0.0)
    assert m.position_at(3.0) == pytest.approx((1.0, 0.0))
    assert m.position_at(5.0) == pytest.approx((2.0, 0.0))  # turns
    assert m.position_at(7.0) == pytest.approx((1.0, 0.0))  # on its way back
    assert m.velocity_at(0.5) == (0.0, 0.0)
    assert m.velocity_at(2.0) == pytest.approx((0.5, 0.0))
    assert m.velocity_at(6.0) == pytest.approx((-0.5, 0.0))
    assert m.period == pytest.approx(8.0)


def test_loop_closes_the_polygon() -> None:
    m = MovingObstacle(0.2, 1.5, RGBA, ((0.0, 0.0), (3.0, 0.0), (3.0, 4.0)), speed=1.0,
                       ping_pong=False)
    assert m.path_length == pytest.approx(12.0)
    assert m.position_at(9.5) == pytest.approx((1.5, 2.0))  # on the closing leg
    assert m.position_at(12.0) == pytest.approx((0.0, 0.0))


@settings(max_examples=60, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=5),
       speed=st.floats(0.1, 2.0), start=st.floats(0.0, 3.0), ping_pong=st.booleans(),
       times=st.lists(st.floats(0.0, 60.0), min_size=1, max_size=20))
def test_the_scalar_velocity_is_the_vectorised_one_bit_for_bit(
        pts: list[tuple[float, float]], speed: float, start: float, ping_pong: bool,
        times: list[float]) -> None:
    if sum(math.dist(a, b) for a, b in itertools.pairwise(pts)) < 0.1:
        return
    m = MovingObstacle(0.2, 1.0, RGBA, tuple(pts), speed, start, ping_pong)
    for t in [*times, start, start + m.period / 2.0, start + m.period]:
        v = m.velocities(t)
        assert m.velocity_at(t) == (float(v[0]), float(v[1])), t


@settings(max_examples=40, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=5),
       speed=st.floats(0.1, 2.0), start=st.floats(0.0, 3.0), ping_pong=st.booleans())
def test_positions_are_continuous_and_vectorised(pts: list[tuple[float, float]], speed: float,
                                                 start: float, ping_pong: bool) -> None:
    if sum(math.dist(a, b) for a, b in itertools.pairwise(pts)) < 0.1:
        return
    m = MovingObstacle(0.2, 1.0, RGBA, tuple(pts), speed, start, ping_pong)
    dt = 0.01
    t = np.arange(0.0, start + 2 * m.period, dt)
    p = m.positions(t)
    assert p.shape == (len(t), 2)
    assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= speed * dt + 1e-6
    np.testing.assert_allclose(p[::37], [m.position_at(float(x)) for x in t[::37]])
    v = np.linalg.norm(m.velocities(t[t > start + 1e-9]), axis=1)
    np.testing.assert_allclose(v, speed, rtol=1e-9)


@pytest.mark.parametrize("kwargs", [
    {"speed": 0.0}, {"radius": -0.1}, {"start_time": math.nan},
    {"waypoints": ((1.0, 1.0),)}, {"waypoints": ((1.0, 1.0), (1.0, 1.0))},
    {"rgba": (1.0, 0.0, 0.0)},
])
def test_rejects_bad_values(kwargs: dict[str, object]) -> None:
    base: dict[str, object] = {"radius": 0.2, "height": 1.0, "rgba": RGBA,
                               "waypoints": ((0.0, 0.0), (1.0, 0.0)), "speed": 1.0}
    base.update(kwargs)
    with pytest.raises(InvalidValue):
        MovingObstacle(**base)  # type: ignore[arg-type]


def _episode(seed: int) -> tuple[Scene, SceneGrid, ReferencePath]:
    scene = generate_scene(FAMILY_A, seed)
    grid = scene.rasterize(0.1)
    planner = ModeAwarePlanner(grid)
    ok = np.argwhere(planner.masks.neutral & (planner.masks.clearance > 0.5))
    rng = np.random.default_rng(seed)
    while True:
        a = grid.centre(*map(int, ok[rng.integers(len(ok))]))
        b = grid.centre(*map(int, ok[rng.integers(len(ok))]))
        if math.dist(a, b) > 4.0:
            try:
                return scene, grid, planner.plan(a, b)
            except InfeasibleEpisode:
                continue


@pytest.mark.parametrize("seed", [3, 11, 40])
def test_generated_movers_avoid_walls_start_and_goal(seed: int) -> None:
    scene, grid, ref = _episode(seed)
    hard = grid.blocked | grid.barrier | grid.step
    dist = ndimage.distance_transform_edt(~hard) * 0.1
    start, goal = ref.waypoints[0], ref.waypoints[-1]
    for gen, (lo, hi), (vlo, vhi) in ((id_schedule, (0, 2), (0.3, 0.6)),
                                      (dynamic_ood_schedule, (2, 5), (0.7, 1.2))):
        rng = np.random.default_rng(seed)
        movers = gen(rng, scene, ref, grid=grid)
        assert lo <= len(movers) <= hi
        t = np.arange(0.0, 90.0, 0.05)
        for m in movers:
            assert vlo <= m.speed <= vhi or (gen is dynamic_ood_schedule and m.speed >= 0.3)
            p = m.positions(t)
            iy, ix = zip(*(grid.cell(x, y) for x, y in p[::4]), strict=True)
            assert dist[list(iy), list(ix)].min() >= m.radius - 0.05
            for pose in (start, goal):
                assert np.linalg.norm(p - pose, axis=1).min() > m.radius + 0.35
        for i, a in enumerate(movers):
            for b in movers[i + 1:]:
                gap = np.linalg.norm(a.positions(t) - b.positions(t), axis=1).min()
                assert gap >= a.radius + b.radius


def test_generators_are_seeded() -> None:
    scene, grid, ref = _episode(5)
    a = dynamic_ood_schedule(np.random.default_rng(1), scene, ref, grid=grid)
    b = dynamic_ood_schedule(np.random.default_rng(1), scene, ref, grid=grid)
    assert a == b
    assert len(a) >= 3


def test_emerging_mover_waits_hidden_then_crosses() -> None:
    """At least one dynamic_ood mover starts late (the occluded pattern) somewhere."""
    delayed = 0
    for seed in (3, 11, 40, 5):
        scene, grid, ref = _episode(seed)
        movers = dynamic_ood_schedule(np.random.default_rng(seed), scene, ref, grid=grid)
        delayed += sum(m.start_time > 2.0 for m in movers)
    assert delayed >= 1
