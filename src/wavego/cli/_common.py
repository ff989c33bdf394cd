"""Shared pieces of the CLI verbs: where episodes come from."""

from __future__ import annotations

import argparse
from pathlib import Path

from wavego.sim.episodes import SUITES, EpisodeSpec, make_suite, read_episodes


def add_episode_args(p: argparse.ArgumentParser, n_default: int) -> None:
    p.add_argument("--suite", default="id", choices=SUITES, help="episode suite (default id)")
    p.add_argument("--n", type=int, default=n_default, help="number of episodes")
    p.add_argument("--seed", type=int, default=0, help="suite generation seed (default 0)")
    p.add_argument("--episodes", type=Path, default=None,
                   help="read episodes from this JSONL file instead of generating them")


def load_episodes(args: argparse.Namespace, start: int = 0) -> list[EpisodeSpec]:
    """Episodes ``start`` … ``start + n - 1`` of ``--episodes`` (all from ``start`` when n is
    0; fewer when the file is shorter) or of the generated suite."""
    if args.episodes is not None:
        episodes = read_episodes(args.episodes)
        return episodes[start: start + args.n] if args.n else episodes[start:]
    if args.n < 1:
        raise SystemExit(f"--n must be >= 1, got {args.n}")
    return make_suite(args.suite, start + args.n, args.seed)[start:]
