"""`wavego route`: record, cache and look at the route memory of a suite.

    wavego route make --suite id --n 99
    wavego route make --episodes episodes/id.jsonl --cache cache/routes
    wavego route show --suite id --episode 0 --out docs/route.png

``make`` records every missing route (the noisy expert without movers, `wavego.teach.record`)
into the cache and prints the count, the mean nodes and length per route, the odometry drift
at the goal and the time; cached routes are reused. ``show`` draws one route: the map with
its nodes (true and odometric) and a strip of node images ending with the goal image.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from wavego.cli._common import add_episode_args, load_episodes
from wavego.errors import WaveGoError
from wavego.route.memory import Route, RouteConfig
from wavego.teach.cache import DEFAULT_FOLDER, RouteCache


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego route", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="verb", required=True)
    make = sub.add_parser("make", help="record and cache the routes of a suite")
    add_episode_args(make, n_default=99)
    show = sub.add_parser("show", help="draw one episode's route")
    add_episode_args(show, n_default=0)
    show.add_argument("--episode", type=int, default=0, help="index in the suite")
    show.add_argument("--out", type=Path, required=True, help="PNG file to write")
    for verb in (make, show):
        verb.add_argument("--cache", type=Path, default=DEFAULT_FOLDER,
                          help=f"route cache folder (default {DEFAULT_FOLDER})")
        verb.add_argument("--spacing", type=float, default=RouteConfig().spacing,
                          help="m of travelled path between nodes (default 0.5)")
    return p


def summary(routes: Sequence[Route], wall_s: float, recorded: int) -> str:
    """One paragraph of route statistics."""
    if not routes:
        return "0 routes"
    nodes = np.array([r.n for r in routes])
    length = np.array([r.length for r in routes])
    drift = np.array([r.stats.goal_drift_m for r in routes])
    gap = np.array([r.stats.end_gap_m for r in routes])
    return "\n".join([
        f"routes            {len(routes)}  ({recorded} recorded, {len(routes) - recorded} cached)",
        f"nodes/route       mean {nodes.mean():.1f}  min {nodes.min()}  max {nodes.max()}",
        f"length (m)        mean {length.mean():.2f}  (odometry, node to node)",
        f"drift at goal (m) mean {drift.mean():.3f}  median {np.median(drift):.3f}  "
        f"max {drift.max():.3f}  (goal node: odometry vs truth)",
        f"end gap (m)       mean {gap.mean():.3f}  max {gap.max():.3f}  "
        "(final odometry pose vs true goal: drift + stopping error)",
        f"time              {wall_s:.1f} s  ({wall_s / len(routes):.2f} s per route)",
    ])


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        cache = RouteCache(args.cache, RouteConfig(spacing=args.spacing))
        if args.verb == "show" and args.n == 0:
            args.n = args.episode + 1
        episodes = load_episodes(args)
        if args.verb == "make":
            t0 = time.perf_counter()
            routes = [cache.get(ep) for ep in tqdm(episodes, desc="routes", unit="route")]
            print(summary(routes, time.perf_counter() - t0, cache.recorded))
            return 0
        if not 0 <= args.episode < len(episodes):
            print(f"error: --episode {args.episode} outside [0, {len(episodes)})",
                  file=sys.stderr)
            return 2
        from wavego.teach.figure import route_figure  # matplotlib only here

        ep = episodes[args.episode]
        out = route_figure(args.out, ep, cache.get(ep))
        print(f"wrote {out}")
        return 0
    except (WaveGoError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
