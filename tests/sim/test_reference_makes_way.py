"""The reference predictor makes way for a mover that holds for it, instead of a standoff.

A mover that stops for the robot (`wavego.sim.yielding`) and a robot that stops for the
mover wait for each other for ever (scene_ood-0022, -0040, -0065 timed out so): a robot
already within a mover's reach takes a step that widens the gap to it, and such a step
carries no mover hazard in the risk cues.
"""

from __future__ import annotations

import math

import numpy as np

from wavego.robot_spec import Mode
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import make_suite
from wavego.sim.reference_predictor import ReferencePredictor


class _Standing:
    """A mover standing still at (x, y) (what a holding mover's intent reads)."""

    radius = 0.25
    height = 1.7

    def __init__(self, x: float, y: float) -> None:
        self.xy = (x, y)

    def position_at(self, t: float) -> tuple[float, float]:
        return self.xy

    def intended_at(self, t: float) -> tuple[float, float]:
        return self.xy


def _setup(offset: float) -> tuple[ReferencePredictor, tuple[float, float]]:
    """The predictor on id-0000 with one mover ``offset`` m from the robot, on the side away
    from the first path point ahead (``offset`` < 0: in front, towards the path)."""
    ep = make_suite("id", 1, 0)[0]
    env = ImageNavEnv()
    env.reset(seed=0, options={"episode": ep})
    world = env.world
    assert world is not None
    ref = ReferencePredictor(world, ep)
    x, y, _ = world.pose()
    pts = ref._segs[ref._seg][0]
    ahead = pts[min(8, len(pts) - 1)]
    ux, uy = ahead[0] - x, ahead[1] - y
    n = math.hypot(ux, uy)
    mover = (x - offset * ux / n, y - offset * uy / n)
    world.movers = [_Standing(*mover)]  # type: ignore[list-item]
    return ref, mover


def _rollout(ref: ReferencePredictor):  # type: ignore[no-untyped-def]
    from wavego.sim.reference_predictor import _Rollout

    x, y, yaw = ref.world.pose()
    h = 16
    roll = _Rollout(np.full(h + 1, x), np.full(h + 1, y), np.full(h + 1, yaw), np.zeros(h),
                    np.zeros((h, 3)), [Mode.WHEEL] * h, np.full(h, 0.34))
    pts, _ = ref._segs[ref._seg]
    ref._track(roll, pts, ref._seg == len(ref._segs) - 1, 0.0, 0.0)
    return roll


def test_a_robot_in_a_movers_reach_drives_away_from_it_and_not_into_it() -> None:
    ref, (mx, my) = _setup(0.9)  # the mover 0.9 m behind, the path leads away from it
    roll = _rollout(ref)
    assert np.abs(roll.action).max() > 0.05  # it moves (before: a zero chunk, K = 0)
    gaps = np.hypot(roll.x - mx, roll.y - my)
    moved = np.flatnonzero(np.abs(roll.action).max(axis=1) > 1e-6)
    assert np.all(np.diff(gaps[: moved[-1] + 2]) > -1e-9)  # every step widens the gap
    _, mover_cue, _, _ = ref._cues(roll)
    assert np.all(mover_cue == 0.0)  # making way is not a mover hazard


def test_a_mover_in_front_on_the_path_still_stops_the_chunk() -> None:
    ref, (mx, my) = _setup(-0.7)  # the mover 0.7 m ahead, on the way
    roll = _rollout(ref)
    gaps = np.hypot(roll.x - mx, roll.y - my)
    assert gaps.min() >= gaps[0] - 1e-9  # no step closes in on it
