"""The mode-aware reference planner: mode rules, l* accuracy, infeasibility, speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wavego.errors import InfeasibleEpisode
from wavego.robot_spec import Mode, RobotSpec
from wavego.sim.planner import (
    Masks,
    ModeAwarePlanner,
    line_of_sight,
    plan_path,
    traversable,
)
from wavego.sim.scene import FAMILY_A, FAMILY_B, SceneGrid, generate_scene

RES = 0.1


def _room(w: float, h: float) -> SceneGrid:
    """An empty w × h m room with 0.1 m outer walls."""
    nx, ny = round(w / RES), round(h / RES)
    blocked = np.zeros((ny, nx), dtype=bool)
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    z = np.zeros_like(blocked)
    return SceneGrid(RES, (0.0, 0.0), blocked, z.copy(), z.copy())


def _two_rooms(fixture: str) -> SceneGrid:
    """Two rooms split by a wall at x = 4 m whose only gap (y 2.4–3.6) holds ``fixture``:
    "step" (a 0.9 m slab through the gap), "barrier" (a thin bar across it) or "wall"."""
    g = _room(8.0, 6.0)
    ix = round(4.0 / RES)
    g.blocked[:, ix - 1: ix + 1] = True
    gap = slice(round(2.4 / RES), round(3.6 / RES))
    g.blocked[gap, ix - 1: ix + 1] = fixture == "wall"
    if fixture == "step":
        g.step[gap, ix - 5: ix + 5] = True
    elif fixture == "barrier":
        g.barrier[gap, ix - 1: ix + 1] = True
    return g


START, GOAL = (1.5, 3.0), (6.5, 3.0)


def test_empty_room_length_is_euclidean() -> None:
    g = _room(10.0, 8.0)
    pairs = [((1.0, 1.0), (9.0, 7.0)), ((1.2, 4.0), (8.7, 4.3)), ((2.0, 6.5), (7.5, 1.5))]
    for start, goal in pairs:
        ref = plan_path(g, start, goal)
        euclid = math.dist(start, goal)
        assert euclid - 1e-9 <= ref.length <= 1.03 * euclid
        assert ref.required_modes == (Mode.WHEEL,)
        assert not ref.switches


def test_wheel_refuses_step_zone_walk_crosses() -> None:
    g = _two_rooms("step")
    on_step = g.cell(4.0, 3.0)
    assert not traversable(g, Mode.WHEEL)[on_step]
    assert traversable(g, Mode.WALK)[on_step]
    assert not traversable(g, Mode.CROUCH)[on_step]
    ref = plan_path(g, START, GOAL)
    assert Mode.WALK in ref.required_modes
    assert [(s.src, s.dst) for s in ref.switches] == [(Mode.WHEEL, Mode.WALK),
                                                      (Mode.WALK, Mode.WHEEL)]
    assert ref.final_mode is Mode.WHEEL
    # Without any transition, a wheel robot cannot get through; a walking one can.
    stuck = RobotSpec(transitions=())
    with pytest.raises(InfeasibleEpisode):
        plan_path(g, START, GOAL, Mode.WHEEL, robot=stuck)
    walker = plan_path(g, START, GOAL, Mode.WALK, robot=stuck)
    assert walker.required_modes == (Mode.WALK,)


def test_crouch_passes_under_barrier_that_blocks_wheel_and_walk() -> None:
    g = _two_rooms("barrier")
    under = g.cell(4.0, 3.0)
    masks = Masks.of(g)
    assert not masks.traversable(Mode.WHEEL)[under]
    assert not masks.traversable(Mode.WALK)[under]
    assert masks.traversable(Mode.CROUCH)[under]
    ref = plan_path(g, START, GOAL)
    assert Mode.CROUCH in ref.required_modes
    assert Mode.WALK not in ref.required_modes
    stuck = RobotSpec(transitions=())
    with pytest.raises(InfeasibleEpisode):
        plan_path(g, START, GOAL, Mode.WALK, robot=stuck)


def test_switches_happen_out_of_zones_and_segments_stay_on_their_mask() -> None:
    for fixture in ("step", "barrier"):
        g = _two_rooms(fixture)
        masks = Masks.of(g)
        ref = plan_path(g, START, GOAL)
        for s in ref.switches:
            assert masks.neutral[g.cell(*ref.waypoints[s.index])]
        for i in range(len(ref.waypoints) - 1):
            mask = masks.traversable(ref.modes[i])
            assert line_of_sight(g, mask, tuple(ref.waypoints[i]), tuple(ref.waypoints[i + 1]))
        assert np.isclose(ref.arc_lengths()[-1], ref.length)


def test_terminal_mode_switches_at_the_goal() -> None:
    g = _room(6.0, 4.0)
    ref = plan_path(g, (1.0, 2.0), (5.0, 2.0), goal_mode=Mode.CROUCH)
    assert ref.final_mode is Mode.CROUCH
    assert ref.switches[-1].index == len(ref.waypoints) - 1
    assert ref.length == pytest.approx(4.0, rel=0.02)


def test_infeasible_raises_with_start_and_goal() -> None:
    g = _two_rooms("wall")
    with pytest.raises(InfeasibleEpisode, match=r"start \(1\.5, 3\.0\).*goal \(6\.5, 3\.0\)"):
        plan_path(g, START, GOAL)
    with pytest.raises(InfeasibleEpisode, match="not traversable"):
        plan_path(g, (0.05, 0.05), GOAL)  # inside the outer wall


def test_real_scenes_at_least_euclidean() -> None:
    """(Planning time: benchmarks/bench_planner.py.)"""
    for family in (FAMILY_A, FAMILY_B):
        for seed in range(3):
            scene = generate_scene(family, seed)
            grid = scene.rasterize(RES)
            planner = ModeAwarePlanner(grid)
            free = np.argwhere(planner.masks.neutral & (planner.masks.clearance > 0.5))
            a = grid.centre(*map(int, free[0]))
            b = grid.centre(*map(int, free[-1]))
            try:
                ref = planner.plan(a, b)
            except InfeasibleEpisode:
                continue
            assert ref.length >= math.dist(a, b) - 1e-9


def test_planner_walks_around_a_long_wall_in_a_15_m_scene() -> None:
    g = _room(15.0, 15.0)
    g.blocked[30:120, 75] = True  # a long wall to walk around
    ref = plan_path(g, (1.0, 7.5), (14.0, 7.5))
    assert ref.length > 13.0
