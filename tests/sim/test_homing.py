"""The homing suite: each episode moved onto its reference path 2–3 m before the goal."""

from __future__ import annotations

import math

import pytest

from wavego.errors import ConfigError
from wavego.robot_spec import Mode
from wavego.sim.episodes import make_suite
from wavego.sim.homing import HomingConfig, make_homing
from wavego.sim.planner import DEFAULT_PLANNER, line_of_sight


def test_homing_episodes_start_before_the_goal_facing_it_in_view() -> None:
    source = make_suite("id", 12, seed=0)
    homing = make_homing(source, 3, seed=0)
    assert len(homing) == 3 and homing == make_homing(source, 3, seed=0)  # deterministic
    by_id = {e.id: e for e in source}
    for ep in homing:
        orig = by_id[ep.id.removeprefix("home-")]
        assert ep.goal == orig.goal and ep.goal_image_pose == orig.goal_image_pose
        assert ep.obstacles == () and ep.terminal_mode is None
        assert ep.start_mode is Mode.WHEEL and ep.ref_modes == (Mode.WHEEL,)
        x, y, yaw = ep.start
        gap = math.hypot(ep.goal[0] - x, ep.goal[1] - y)
        assert 1.5 <= gap <= 3.0 + 1e-9 and 1.5 <= ep.l_star <= 3.2
        assert abs(math.remainder(math.atan2(ep.goal[1] - y, ep.goal[0] - x) - yaw,
                                  math.tau)) < 1e-3
        grid = ep.scene().rasterize(DEFAULT_PLANNER.res)
        assert line_of_sight(grid, ~grid.blocked, (x, y), ep.goal)


def test_homing_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="distance"):
        HomingConfig(distance=(3.0, 2.0))
    with pytest.raises(ConfigError, match="n"):
        make_homing(make_suite("id", 1, seed=0), 0, seed=0)
