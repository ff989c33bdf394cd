"""Reference-planner speed: seconds per plan on generated scenes and on a 15 m room with a long
wall to walk around (the l* of every episode comes from this planner).

    python benchmarks/bench_planner.py [--repeat 3]

Goal (set when the planner was written): ≤ 0.5 s a plan, each printed with met / not met.
The unit tests check what the planner returns, not how fast (tests/sim/test_planner.py).
Prints; asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import numpy as np

from wavego.errors import InfeasibleEpisode
from wavego.sim.planner import ModeAwarePlanner, plan_path
from wavego.sim.scene import FAMILY_A, FAMILY_B, SceneGrid, generate_scene

GOAL_S = 0.5
RES = 0.1


def _walled_room() -> SceneGrid:
    """A 15 × 15 m room (0.1 m outer walls) split by a 9 m wall to walk around."""
    n = round(15.0 / RES)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    blocked[30:120, 75] = True
    z = np.zeros_like(blocked)
    return SceneGrid(RES, (0.0, 0.0), blocked, z.copy(), z.copy())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rows: list[tuple[str, float]] = []
    for family in (FAMILY_A, FAMILY_B):
        for seed in range(3):
            grid = generate_scene(family, seed).rasterize(RES)
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                planner = ModeAwarePlanner(grid)
                free = np.argwhere(planner.masks.neutral & (planner.masks.clearance > 0.5))
                with contextlib.suppress(InfeasibleEpisode):  # timed all the same
                    planner.plan(grid.centre(*map(int, free[0])),
                                 grid.centre(*map(int, free[-1])))
                times.append(time.perf_counter() - t0)
            rows.append((f"family {family.name} seed {seed}", statistics.median(times)))
    grid = _walled_room()
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        plan_path(grid, (1.0, 7.5), (14.0, 7.5))
        times.append(time.perf_counter() - t0)
    rows.append(("15 m room, long wall", statistics.median(times)))
    for name, s in rows:
        print(f"{name:24s} {s:6.3f} s a plan (median of {args.repeat}; goal ≤ {GOAL_S} s: "
              f"{'met' if s <= GOAL_S else 'not met'})")


if __name__ == "__main__":
    main()
