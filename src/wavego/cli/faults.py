"""`wavego faults`: run the fault-injection matrix and print its table.

    wavego faults                                   # every fault, 3 episodes of 6 s each
    wavego faults --faults lidar_freeze,command_drop --episodes 5 --seed 1
    wavego faults --out runs/faults                 # + faults.json, faults.md, audit logs

Each fault runs on the same truncated closed-loop episodes (real MuJoCo world, reference
predictor, built-in reasoner); `collect_sigkill` kills real `wavego collect` processes.
Exit status 0: every row passes (the fault was injected at least once, no unsafe dispatch,
no record lost or duplicated, every episode completed); 1: some row failed (a row with 0
injections fails as "not exercised"); 2: bad usage.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego.errors import WaveGoError
from wavego.faults.matrix import format_table, run_matrix
from wavego.faults.spec import FAULT_NAMES, FAULTS, FaultConfig
from wavego.sim.episodes import SUITES


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego faults", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--faults", default="all",
                   help=f"comma-separated names, or 'all' ({', '.join(FAULT_NAMES)})")
    p.add_argument("--episodes", type=int, default=3, help="episodes per fault")
    p.add_argument("--ticks", type=int, default=300, help="controller ticks (20 ms) each")
    p.add_argument("--seed", type=int, default=0, help="suite, sensor-noise and fault seed")
    p.add_argument("--suite", choices=SUITES, default="id")
    p.add_argument("--no-prefetch", action="store_true",
                   help="runtime requests a rollout only when a prefix has ended")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for faults.json, faults.md and the episodes' audit logs")
    p.add_argument("--list", action="store_true", help="list the faults and exit")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: Sequence[str]) -> int:
    args = _parser().parse_args(list(argv))
    if args.list:
        for spec in FAULTS:
            print(f"{spec.name:24s} {spec.target.value:10s} {spec.description}")
        return 0
    names = FAULT_NAMES if args.faults == "all" else tuple(
        n.strip() for n in args.faults.split(",") if n.strip())
    try:
        config = FaultConfig(faults=names, episodes=args.episodes, ticks=args.ticks,
                             seed=args.seed, suite=args.suite, prefetch=not args.no_prefetch)
        result = run_matrix(config, args.out, progress=not args.no_progress)
    except WaveGoError as exc:
        print(f"wavego faults: {exc}", file=sys.stderr)
        return 2
    print(format_table(result))
    if args.out is not None:
        print(f"\nwrote {args.out / 'faults.json'} and {args.out / 'faults.md'}")
    return 0 if result.passed else 1
