"""A diagnostic, not a method: would a clearance-aware G_t(k) help?

    python scripts/clearance_aware_validity.py --method wavego --n 24 [--aware]

The paper's G_t(k) checks command validity, mode and freshness; the swept clearance is only
checked at dispatch, so a long prefix into a wall is selected, refused at its first tick and
re-predicted (`scripts/cancel_breakdown.py`). With ``--aware`` this script also requires, for
each candidate k, that the first k drive commands pass the runtime's swept-clearance check
(`ClearanceChecker.swept_clear`, the full first step held, default `ClearanceConfig`), so
the selector falls back to a shorter clear prefix or K = 0. It does so by replacing
`wavego.executor.runtime.prefix_validity` in this process, runs the first ``--n`` episodes of
``episodes/id.jsonl`` one after the other and prints SR, predictor calls, simulated seconds,
collisions and path length. Without ``--aware`` it is the shipped method (the same figures
as a run folder's rows for those episodes).
"""

from __future__ import annotations

import argparse
import tempfile
from typing import Any

from wavego.assembly import method_config
from wavego.eval.closed_loop import run_episode
from wavego.executor import runtime as runtime_module
from wavego.executor.clearance import ClearanceChecker
from wavego.executor.config import ClearanceConfig
from wavego.executor.prefix import Validity
from wavego.robot_spec import DEFAULT_ROBOT
from wavego.sim.episodes import read_episodes
from wavego.types import VetoCode

STEP_S = 0.1  # one command step
_SHIPPED = runtime_module.prefix_validity
_CHECKER = ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig())


def _aware(pred: Any, obs: Any, *args: Any) -> tuple[Validity, ...]:
    out = []
    for v in _SHIPPED(pred, obs, *args):
        if v.valid:
            n = min(v.k, v.length or v.k)
            drives = [(float(a[0]), float(a[1]), float(a[2])) for a in pred.action[:n]]
            if not _CHECKER.swept_clear(obs, drives[0], STEP_S, tuple(drives[1:]), STEP_S):
                v = Validity(v.k, False, VetoCode.CLEARANCE, v.length)
        out.append(v)
    return tuple(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--method", default="wavego")
    p.add_argument("--n", type=int, default=24, help="first N id episodes")
    p.add_argument("--aware", action="store_true", help="clearance-aware G_t(k)")
    args = p.parse_args()
    if args.aware:
        runtime_module.prefix_validity = _aware  # type: ignore[assignment]
    config = method_config(args.method)
    success = replans = collisions = 0
    sim_s = path = 0.0
    episodes = read_episodes("episodes/id.jsonl")[:args.n]
    for ep in episodes:
        with tempfile.TemporaryDirectory() as out:
            r = run_episode(ep, config, out)
        success += bool(r.metrics["success"])
        replans += r.replans
        collisions += int(r.metrics["collisions"])
        sim_s += r.sim_s
        path += float(r.metrics["path_length"])
    print(f"{args.method} {'clearance-aware' if args.aware else 'shipped'} G_t(k), "
          f"{len(episodes)} id episodes: SR {100 * success / len(episodes):.1f} %, "
          f"predictor calls {replans}, simulated {sim_s:.0f} s, collisions {collisions}, "
          f"path {path:.1f} m")


if __name__ == "__main__":
    main()
