"""The evaluator's obstacle oracle: the batched query answers exactly as the per-pose one."""

from __future__ import annotations

import numpy as np

from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import read_episodes
from wavego.sim.groundtruth import integrate_drive


def _world(suite: str):  # type: ignore[no-untyped-def]
    episode = read_episodes(f"episodes/{suite}.jsonl")[0]
    env = ImageNavEnv()
    env.reset(seed=0, options={"episode": episode})
    assert env.world is not None
    return env.world


def test_batched_query_matches_pose_by_pose_with_movers() -> None:
    world = _world("dynamic_ood")
    oracle = world.oracle
    assert oracle._movers, "the dynamic suite's first episode has movers"
    rng = np.random.default_rng(3)
    xmin, ymin, xmax, ymax = world.scene.bounds
    hits = 0
    for _ in range(200):
        n = int(rng.integers(1, 12))
        poses = [(float(rng.uniform(xmin - 0.3, xmax + 0.3)),
                  float(rng.uniform(ymin - 0.3, ymax + 0.3)), float(rng.uniform(-4, 4)))
                 for _ in range(n)]
        times = sorted(float(t) for t in rng.uniform(0.0, 40.0, n))
        mode = world.mode
        expect = next((i for i, (p, t) in enumerate(zip(poses, times, strict=True))
                       if oracle.pose_hits(p, mode, t)), None)
        assert oracle.poses_hit(poses, mode, times) == expect
        hits += expect is not None
    assert 20 < hits < 200  # both outcomes exercised


def test_first_hit_timed_names_the_command_that_meets_the_wall() -> None:
    world = _world("id")
    pose, mode = world.pose(), world.mode
    oracle = world.oracle
    # spin in place (never hits where the robot stands), then drive ahead for a long time
    drives = [((0.0, 0.0, 0.5), 0.1)] * 3 + [((1.0, 0.0, 0.0), 0.5)] * 40
    k = oracle.first_hit_timed(pose, mode, world.time, drives)
    assert k is not None and k >= 3
    # the same by hand, command by command
    cur, t = pose, world.time
    for i, (d, sec) in enumerate(drives):
        if oracle.first_hit(cur, mode, t, [d], sec) is not None:
            assert i == k
            break
        cur = integrate_drive(cur, d, sec)[-1]
        t += sec
    assert oracle.first_hit_timed(pose, mode, world.time, []) is None
