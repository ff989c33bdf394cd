"""`wavego episodes`: make and inspect episode suites.

    wavego episodes make --suite id --n 99 --seed 0 --out episodes/id.jsonl
    wavego episodes show episodes/id.jsonl
    wavego episodes homing --from id --n 24 --seed 0 --out episodes/homing.jsonl

``make`` writes a suite as JSONL (byte-identical for the same suite, n and seed) and prints a
summary; ``show`` reads a file back (validating every line) and prints the same summary;
``homing`` moves each episode of a suite 2–3 m before its goal, goal in view, no movers
(`wavego.sim.homing`: image homing on its own).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import numpy as np

from wavego.errors import WaveGoError
from wavego.robot_spec import Mode
from wavego.sim.episodes import SUITES, EpisodeSpec, make_suite, read_episodes, write_episodes
from wavego.sim.planner import DEFAULT_PLANNER, line_of_sight


def summary(specs: Sequence[EpisodeSpec]) -> str:
    """One paragraph of suite statistics (what a reader checks before trusting a suite)."""
    if not specs:
        return "0 episodes"
    l_star = np.array([s.l_star for s in specs])
    movers = np.array([len(s.obstacles) for s in specs])
    speeds = [o.speed for s in specs for o in s.obstacles]

    def share(flags: Sequence[bool]) -> str:
        return f"{100.0 * sum(flags) / len(specs):.0f} %"

    lines = [
        f"episodes          {len(specs)}  (suites: {', '.join(sorted({s.suite for s in specs}))})",
        f"scenes            {len({(s.family, s.scene_seed) for s in specs})} distinct",
        f"l* (m)            mean {l_star.mean():.2f}  min {l_star.min():.2f}  "
        f"median {np.median(l_star):.2f}  max {l_star.max():.2f}",
        f"needs walk        {share([Mode.WALK in s.ref_modes for s in specs])}",
        f"needs crouch      {share([Mode.CROUCH in s.ref_modes for s in specs])}"
        "  (to pass under a barrier on the way)",
        f"terminal mode     {share([s.terminal_mode is not None for s in specs])}",
        f"movers/episode    mean {movers.mean():.2f}  min {movers.min()}  max {movers.max()}"
        + (f"  speed {min(speeds):.2f}-{max(speeds):.2f} m/s" if speeds else ""),
        f"timeout (s)       mean {np.mean([s.timeout_s for s in specs]):.1f}",
        f"goal out of sight {share([not _goal_visible(s) for s in specs])}  (from the start)",
    ]
    return "\n".join(lines)


def _goal_visible(spec: EpisodeSpec) -> bool:
    grid = spec.scene().rasterize(DEFAULT_PLANNER.res)
    return line_of_sight(grid, ~grid.blocked, spec.start[:2], spec.goal)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego episodes", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="verb", required=True)
    make = sub.add_parser("make", help="generate a suite and write it as JSONL")
    make.add_argument("--suite", choices=SUITES, required=True)
    make.add_argument("--n", type=int, required=True, help="number of episodes")
    make.add_argument("--seed", type=int, required=True)
    make.add_argument("--out", required=True, help="output .jsonl file")
    show = sub.add_parser("show", help="validate an episode file and print its summary")
    show.add_argument("file")
    home = sub.add_parser("homing", help="the goal-in-view suite: starts 2-3 m before the goal")
    home.add_argument("--from", dest="source", choices=SUITES, default="id",
                      help="suite whose committed episodes (episodes/<suite>.jsonl) are moved")
    home.add_argument("--episodes", default=None, help="source JSONL (default: the suite's)")
    home.add_argument("--n", type=int, default=24, help="homing episodes to make")
    home.add_argument("--seed", type=int, default=0)
    home.add_argument("--out", required=True, help="output .jsonl file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``argv`` after ``wavego episodes``; a leading option means the ``make`` verb, so the
    top-level CLI may route ``wavego episodes make`` here with or without the verb."""
    tokens = list(sys.argv[1:] if argv is None else argv)
    if tokens and tokens[0].startswith("--") and tokens[0] not in ("--help",):
        tokens.insert(0, "make")
    args = _parser().parse_args(tokens)
    try:
        if args.verb == "make":
            if args.n < 0:
                print(f"error: --n must be >= 0, got {args.n}", file=sys.stderr)
                return 2
            t0 = time.perf_counter()
            specs = make_suite(args.suite, args.n, args.seed)
            write_episodes(args.out, specs)
            print(f"wrote {args.out} in {time.perf_counter() - t0:.1f} s")
        elif args.verb == "homing":
            from wavego.sim.homing import make_homing

            t0 = time.perf_counter()
            src = read_episodes(args.episodes or f"episodes/{args.source}.jsonl")
            specs = make_homing(src, args.n, args.seed)
            write_episodes(args.out, specs)
            print(f"wrote {args.out} in {time.perf_counter() - t0:.1f} s")
        else:
            specs = read_episodes(args.file)
    except (WaveGoError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(summary(specs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
