"""Instructions per controller tick, independent of the machine's load (run under callgrind).

    valgrind --tool=callgrind --collect-atstart=no --toggle-collect='builtin_sorted*' \\
        python benchmarks/callgrind_tick.py shipped 1 300      # then with 600 ticks

Arguments: ``shipped`` or ``reference`` (bench_executor's pre-kernel checker), the loop (0: a
new scan every tick; 1: a new scan every 2-3 ticks, the rest of a K = 8 prefix swept) and the
number of ticks. Collection is on only inside one ``sorted`` call whose key runs the ticks, so
imports, set-up and the kernels' compilation are left out; (instructions at 600 − at 300) /
300 is the cost of one tick. Prints nothing itself: callgrind prints "Collected".
"""

from __future__ import annotations

import sys

import numpy as np

from bench_executor import ReferenceChecker, observation, prediction
from wavego.executor import (
    CheckInput,
    ClearanceChecker,
    ClearanceConfig,
    FreshnessConfig,
    ResidualConfig,
    RuntimeChecks,
)
from wavego.robot_spec import DEFAULT_ROBOT
from wavego.types import Observation

WARM = 200


def main() -> None:
    which, loop, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    rng = np.random.default_rng(0)
    obs_list = [observation(rng, 1.0 + 0.02 * i) for i in range(60)]
    pred = prediction(obs_list[0])
    task = pred.assumed_task
    checker = (ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig()) if which == "shipped"
               else ReferenceChecker())
    checks = RuntimeChecks(checker, FreshnessConfig(), ResidualConfig())
    queue = ((0.5, 0.0, 0.1),) * 7

    def inputs(i: int) -> tuple[Observation, CheckInput]:
        if loop == 0:
            return obs_list[i % 60], CheckInput(
                drive=(0.5, 0.0, 0.1), previous=(0.5, 0.0, 0.1), hold_left=0.06,
                held_for=0.04, offset=3, prediction=pred)
        return obs_list[(i * 2) // 5 % 60], CheckInput(
            drive=(0.5, 0.0, 0.1), previous=(0.5, 0.0, 0.1), hold_left=0.02 * (5 - i % 5),
            held_for=0.02 * (i % 5), offset=3, prediction=pred, queue=queue)

    ticks = [inputs(i) for i in range(n + WARM)]

    def tick(x: tuple[Observation, CheckInput]) -> int:
        checker.emergency(x[0], x[1].drive)
        checks.run(x[0], x[1], task)
        return 0

    for x in ticks[:WARM]:  # warm: caches, the kernels' compilation
        tick(x)
    sorted(ticks[WARM:], key=tick)  # the collected region


if __name__ == "__main__":
    main()
