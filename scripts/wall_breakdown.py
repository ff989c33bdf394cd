"""Where a full reproduction's wall time went, from its run folder alone.

    python scripts/wall_breakdown.py runs/reproduce [--workers 2] [--goal-min 30]

Reads the folder's ``episodes.csv`` (one row per route-setting episode, `wall_s` measured
inside its worker) and, when present, ``runs-image/*/*/episodes/*/result.json`` (the
image-goal section) and ``report.md``'s wall-time line. Prints per method the episodes, the
timeouts, the worker seconds and the share of them spent in episodes that ran to their
timeout, and the floor that the episodes' own worker time puts under the wall time on
``--workers`` cores (their sum divided by the workers: no scheduling, no probes, no long
episode) against the goal. Figures of that one run: worker seconds depend on the machine's
hour, so compare two runs by their ratio on rows whose behaviour did not change.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
from collections import defaultdict
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", type=Path, help="a `wavego reproduce --out` folder")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--goal-min", type=float, default=30.0, help="wall-time goal (minutes)")
    args = p.parse_args()
    table = args.folder / "episodes.csv"
    if not table.is_file():
        raise SystemExit(f"no episodes.csv in {args.folder}")
    # method -> [episodes, timeouts, worker s, worker s in timeouts]
    per: dict[str, list[float]] = defaultdict(lambda: [0, 0, 0.0, 0.0])

    def add(method: str, wall: float, timed_out: bool) -> None:
        acc = per[method]
        acc[0] += 1
        acc[1] += timed_out
        acc[2] += wall
        acc[3] += wall * timed_out

    with table.open() as fh:
        for row in csv.DictReader(fh):
            add(row["method"], float(row["wall_s"]), row["timed_out"] == "True")
    for res in sorted(args.folder.glob("runs-image/*/*/episodes/*/result.json")):
        r = json.loads(res.read_text())
        add(f"{res.parents[2].name} (image goal)", float(r["wall_s"]),
            bool(r["metrics"]["timed_out"]))
    total = sum(a[2] for a in per.values())
    print(f"{'method':<28} {'episodes':>8} {'timeouts':>8} {'worker s':>9} {'share':>6} "
          f"{'in timeouts':>11}")
    for name, (n, to, wall, wall_to) in sorted(per.items(), key=lambda kv: -kv[1][2]):
        print(f"{name:<28} {n:>8.0f} {to:>8.0f} {wall:>9.0f} {wall / total:>6.1%} "
              f"{wall_to / max(wall, 1e-9):>11.1%}")
    in_to = sum(a[3] for a in per.values())
    floor = total / args.workers
    goal = args.goal_min * 60.0
    print(f"all episodes: {total:.0f} worker s, {in_to:.0f} ({in_to / total:.1%}) in episodes "
          f"that ran to their timeout")
    print(f"floor on {args.workers} workers: {floor:.0f} s ({floor / 60:.1f} min) against the "
          f"goal {goal:.0f} s: the episodes' worker time must fall by "
          f"{max(0.0, 1 - goal / floor):.0%} to meet it")
    report = args.folder / "report.md"
    if report.is_file():
        m = re.search(r"Wall time: ([0-9,]+) s in all", report.read_text())
        if m:
            print(f"the run's wall time (report.md): {m.group(1)} s")


if __name__ == "__main__":
    main()
