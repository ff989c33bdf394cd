"""Two run folders of the same episodes, episode by episode: what a change did.

    python scripts/compare_runs.py runs/before runs/after [--list]

Reads every ``episodes/*/result.json`` of each folder (as `wavego evaluate` writes them),
pairs them by episode id and prints: successes before and after, the episodes lost and
gained (McNemar's discordant pairs, with the exact two-sided p-value), the simulated time,
the workers' wall time and its ratio, and the median final goal distance of the successes.
``--list`` names the discordant episodes. Figures only: the wall time depends on the load.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

from scipy.stats import binomtest


def load(folder: Path) -> dict[str, dict[str, Any]]:
    """episode id -> result.json of every finished episode under ``folder``."""
    out = {}
    for path in sorted(folder.glob("**/episodes/*/result.json")):
        row = json.loads(path.read_text())
        out[str(row["episode_id"])] = row
    if not out:
        raise SystemExit(f"no episodes/*/result.json under {folder}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--list", action="store_true", help="name the discordant episodes")
    args = ap.parse_args()
    a, b = load(args.before), load(args.after)
    ids = sorted(set(a) & set(b))
    if not ids:
        raise SystemExit("the two folders share no episode")

    def ok(run: dict[str, dict[str, Any]], i: str) -> bool:
        return bool(run[i]["metrics"]["success"])

    lost = [i for i in ids if ok(a, i) and not ok(b, i)]
    gained = [i for i in ids if ok(b, i) and not ok(a, i)]
    n_disc = len(lost) + len(gained)
    p = binomtest(len(gained), n_disc).pvalue if n_disc else 1.0
    wall = [sum(float(r[i]["wall_s"]) for i in ids) for r in (a, b)]
    sim = [sum(float(r[i]["sim_s"]) for i in ids) for r in (a, b)]
    final = [[float(r[i]["metrics"]["final_goal_distance"]) for i in ids if ok(r, i)]
             for r in (a, b)]
    med = [statistics.median(f) if f else float("nan") for f in final]
    print(f"{len(ids)} paired episodes ({len(set(a) ^ set(b))} in one folder only)")
    print(f"successes {sum(ok(a, i) for i in ids)} -> {sum(ok(b, i) for i in ids)}: "
          f"lost {len(lost)}, gained {len(gained)} (exact McNemar p = {p:.3f})")
    print(f"simulated {sim[0]:.0f} -> {sim[1]:.0f} s; worker wall {wall[0]:.0f} -> "
          f"{wall[1]:.0f} s ({wall[1] / max(wall[0], 1e-9):.2f}x)")
    print(f"final goal distance of the successes, median {med[0]:.3f} -> {med[1]:.3f} m")
    if args.list:
        for name, rows in (("lost", lost), ("gained", gained)):
            print(f"{name}: {', '.join(rows) or '-'}")


if __name__ == "__main__":
    main()
