"""Evaluate one method on one suite into a resumable run folder.

    wavego evaluate --suite id --method wavego --out runs/id-wavego --workers 2
    wavego evaluate --suite dynamic_ood --method navwam --n 20 --backend ray --address auto

Episodes come from ``--episodes FILE`` or the committed ``episodes/<suite>.jsonl`` (the first
``--n``). Rerunning the same command resumes: finished episodes are skipped. Prints the
aggregate metrics with 95 % bootstrap intervals.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from wavego._atomic import sha256_file
from wavego.assembly import EVAL_SUITES, METHODS, Setting
from wavego.errors import ConfigError
from wavego.eval.backends import BACKENDS
from wavego.eval.harness import evaluate
from wavego.eval.metrics import METRIC_KEYS, aggregate
from wavego.eval.reproduce import load_suite
from wavego.eval.stats import bootstrap_ci
from wavego.sim.episodes import SUITE_SIZE, read_episodes


def check_numbers(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse (usage error, exit 2, naming the flag and the value) a number that would
    otherwise fail only after the episodes ran (``--n-boot``, in the summary) or once the run
    folder is made or its episodes started (``--workers``, ``--max-sim-s``, ``--seed``)."""
    if args.n is not None and args.n < 1:
        p.error(f"--n must be >= 1, got {args.n}")
    if args.n_boot < 1:
        p.error(f"--n-boot must be >= 1 (bootstrap resamples), got {args.n_boot}")
    if args.workers is not None and args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    if args.max_sim_s is not None and not args.max_sim_s > 0:
        p.error(f"--max-sim-s must be > 0 (seconds), got {args.max_sim_s}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0 (env reset seed), got {args.seed}")


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="id", choices=EVAL_SUITES)
    p.add_argument("--method", required=True, choices=tuple(METHODS))
    p.add_argument("--n", type=int, default=None,
                   help="first N episodes (default: 99 of a suite, all of an --episodes file)")
    p.add_argument("--episodes", type=Path, default=None, help="episode JSONL file")
    p.add_argument("--out", type=Path, required=True, help="run folder (resumed if present)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--backend", default="process", choices=BACKENDS)
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--max-sim-s", type=float, default=None,
                   help="cap each episode's timeout (smoke runs)")
    p.add_argument("--seed", type=int, default=0, help="env reset seed (sensor noise)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples")
    p.add_argument("--setting", default="route", choices=[s.value for s in Setting],
                   help="route memory (default) or the goal image alone")
    args = p.parse_args(list(argv))
    check_numbers(p, args)  # before any episode is read or the run folder is made
    if args.episodes is not None:
        episodes = read_episodes(args.episodes)[: args.n]  # None: every one of the file
        sha: str | None = sha256_file(args.episodes)
    else:
        episodes, sha = load_suite(args.suite, SUITE_SIZE if args.n is None else args.n)
    try:
        rows = evaluate(args.method, episodes, args.out, workers=args.workers,
                        backend=args.backend, address=args.address, seed=args.seed,
                        max_sim_s=args.max_sim_s, episodes_sha256=sha, n_boot=args.n_boot,
                        setting=args.setting)
    except ConfigError as err:
        print(f"wavego evaluate: {err}")
        return 2
    import numpy as np

    agg = aggregate(rows)
    ci = bootstrap_ci(rows, np.random.default_rng([args.seed, 0xB0]), n_boot=args.n_boot)
    print(f"{args.method} on {episodes[0].suite}: {agg['n']} episodes -> {args.out}")
    for key in METRIC_KEYS:
        v, c = agg.get(key), ci.get(key)
        iv = "" if c is None else f"  [{c[0]:.3f}, {c[1]:.3f}]"
        print(f"  {key:<16} {'n/a' if v is None else f'{v:.3f}'}{iv}")
    print(f"  transitions rejected={agg['transitions_rejected']} dispatched="
          f"{agg['transitions_dispatched']} failed={agg['transitions_failed']}")
    return 0
