"""Movers that see the robot: yield (hold), then turn back after their patience."""

from __future__ import annotations

import math

import pytest

from wavego.errors import ConfigError
from wavego.sim.schedule import MovingObstacle
from wavego.sim.yielding import YieldConfig, YieldingMover

HL, HW = 0.35, 0.155


def _mover() -> MovingObstacle:  # walks +x from (0, 0) to (10, 0) at 1 m/s, then back
    return MovingObstacle(radius=0.2, height=1.0, rgba=(1.0, 0.0, 0.0, 1.0),
                          waypoints=((0.0, 0.0), (10.0, 0.0)), speed=1.0)


def _run(mv: YieldingMover, robot: tuple[float, float, float], seconds: float,
         t0: float = 0.0) -> float:
    t = t0
    for _ in range(round(seconds / 0.02)):
        t = round(t + 0.02, 9)
        mv.advance(t, robot, HL, HW)
    return t


def test_without_the_robot_in_its_way_it_keeps_its_schedule() -> None:
    base = _mover()
    mv = YieldingMover(base, YieldConfig(enabled=True))
    t = _run(mv, (0.0, 5.0, 0.0), 3.0)  # robot 5 m to the side
    assert mv.position_at(t) == pytest.approx(base.position_at(t))
    assert mv.position_at(1.5) == pytest.approx(base.position_at(1.5))  # the past
    assert mv.position_at(t + 1.0) == pytest.approx(base.position_at(t + 1.0))  # the future
    assert mv.yields == 0 and mv.turns == 0


def test_it_stops_short_of_a_robot_standing_in_its_way_then_turns_back() -> None:
    cfg = YieldConfig(enabled=True, gap=0.3, patience=2.0)
    mv = YieldingMover(_mover(), cfg)
    robot = (3.0, 0.0, math.pi / 2)  # across its path 3 m ahead, broadside (half width 0.155)
    t = _run(mv, robot, 2.5)
    x, _ = mv.position_at(t)
    gap = (robot[0] - HW) - (x + 0.2)
    # it stopped where its next lookahead s of walking would come within its gap: never touched
    assert cfg.gap - 0.03 < gap <= cfg.gap + 1.0 * cfg.lookahead + 0.03
    t = _run(mv, robot, 2.2, t)  # waited its patience: it walks back
    assert mv.turns == 1 and mv.position_at(t)[0] < x - 0.1
    closest = min(mv.position_at(t - k * 0.02)[0] for k in range(200))
    assert closest <= x + 1e-9


def test_a_robot_behind_it_or_beside_its_path_is_not_in_its_way() -> None:
    base = _mover()
    mv = YieldingMover(base, YieldConfig(enabled=True))
    _run(mv, (1.0, 0.0, 0.0), 0.4)  # mover starts at x=0 walking +x, robot just ahead...
    assert mv.yields > 0
    for robot in ((-1.0, 0.0, 0.0), (3.0, 0.8, 0.0)):  # ... behind it, or 0.8 m to the side
        mv2 = YieldingMover(base, YieldConfig(enabled=True))
        t = _run(mv2, robot, 4.0)
        assert mv2.yields == 0 and mv2.position_at(t) == pytest.approx(base.position_at(t))


def test_yield_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="gap"):
        YieldConfig(gap=0.0)
    with pytest.raises(ConfigError, match="lookahead"):
        YieldConfig(lookahead=-1.0)


def test_a_planner_reads_intent_a_holding_mover_stays_put() -> None:
    """`expected_position`: while the mover holds for the robot, its intended future is
    where it stands (`position_at` extrapolates walking on); a walking mover's intent is its
    walk; a plain schedule answers from the schedule."""
    from wavego.sim.yielding import expected_position

    base = _mover()
    mv = YieldingMover(base, YieldConfig(enabled=True))
    robot = (3.0, 0.0, math.pi / 2)
    t = _run(mv, robot, 1.8)  # holding by now, short of its patience
    here = mv.position_at(t)
    assert mv.yields > 0
    assert expected_position(mv, t + 1.0) == pytest.approx(here)
    assert mv.position_at(t + 1.0)[0] > here[0] + 0.5  # the schedule walks on
    free = YieldingMover(base, YieldConfig(enabled=True))
    t2 = _run(free, (0.0, 5.0, 0.0), 1.0)
    assert expected_position(free, t2 + 1.0) == pytest.approx(free.position_at(t2 + 1.0))
    assert expected_position(base, 4.0) == pytest.approx(base.position_at(4.0))


def test_squeezing_past_it_never_walks_into_the_robot() -> None:
    """Rule 4: a mover blocked both ways gives up its comfort gap for ``patience`` s, but
    holds short of the footprint rather than walking through it (it used to walk through:
    most of the reference predictor's contacts on dynamic_ood)."""
    cfg = YieldConfig(enabled=True, gap=0.3, patience=2.0)
    mv = YieldingMover(_mover(), cfg)
    robot = (1.5, 0.0, 0.0)  # on its path, 1.5 m ahead, lengthwise (half length 0.35)
    mv._insist_until = 10.0  # squeezing past, as after two turns without walking free
    closest = math.inf
    t = 0.0
    for _ in range(round(3.0 / 0.02)):
        t = round(t + 0.02, 9)
        mv.advance(t, robot, HL, HW)
        closest = min(closest, (robot[0] - HL) - (mv.position_at(t)[0] + 0.2))
    assert -1e-9 < closest < cfg.gap  # closer than its comfort gap, never touching
    assert mv.position_at(t)[0] > 0.5  # it did walk on up to the robot


def test_the_far_away_shortcut_gives_the_sampled_answer(monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    """`_in_way` answers "no" without sampling when the mover is too far to reach the
    footprint within its lookahead: on random movers (ping-pong and loops, late starts,
    reversed clocks) and a robot wandering near and far from their paths, every answer
    and every mover state is the sampled loop's."""
    import numpy as np

    from wavego.sim import yielding

    rng = np.random.default_rng(0)
    shipped = yielding._FAR_MARGIN
    answers = {True: 0, False: 0}
    yields = 0
    for trial in range(40):
        pts = tuple((float(x), float(y)) for x, y in rng.uniform(-4.0, 4.0, (3, 2)))
        base = MovingObstacle(radius=0.2, height=1.0, rgba=(1.0, 0.0, 0.0, 1.0),
                              waypoints=pts, speed=float(rng.uniform(0.3, 1.5)),
                              start_time=float(rng.choice([0.0, 1.5])),
                              ping_pong=bool(trial % 2))
        cfg = YieldConfig(enabled=True, patience=float(rng.uniform(0.5, 2.0)))
        fast, slow = YieldingMover(base, cfg), YieldingMover(base, cfg)
        robot = np.array([*rng.uniform(-4.0, 4.0, 2), rng.uniform(-3.0, 3.0)])
        t = 0.0
        for _ in range(600):
            t = round(t + 0.02, 9)
            robot += [*rng.normal(0.0, 0.03, 2), rng.normal(0.0, 0.05)]
            pose = (float(robot[0]), float(robot[1]), float(robot[2]))
            s = fast._s
            for gap, ahead in ((None, None), (0.02, 0.2)):
                got = fast._in_way(s, pose, HL, HW, gap, ahead)
                monkeypatch.setattr(yielding, "_FAR_MARGIN", math.inf)
                assert slow._in_way(s, pose, HL, HW, gap, ahead) == got
                answers[got] += 1
                monkeypatch.setattr(yielding, "_FAR_MARGIN", shipped)
            fast.advance(t, pose, HL, HW)
            monkeypatch.setattr(yielding, "_FAR_MARGIN", math.inf)
            slow.advance(t, pose, HL, HW)
            monkeypatch.setattr(yielding, "_FAR_MARGIN", shipped)
            assert (fast._t, fast._s, fast._dir, fast._rate, fast.yields, fast.turns,
                    fast.insists) == (slow._t, slow._s, slow._dir, slow._rate, slow.yields,
                                      slow.turns, slow.insists)
        yields += fast.yields
    assert answers[True] > 200 and answers[False] > 1000 and yields > 100  # both cases met
