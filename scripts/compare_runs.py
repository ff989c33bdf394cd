"""Two run folders of the same episodes, episode by episode: what a change did.

    python scripts/compare_runs.py runs/before runs/after [--list]
    python scripts/compare_runs.py runs/reproduce-old/runs runs/reproduce/runs \
        --glob '*/nwm_cem/episodes/*/result.json'      # one method over every suite

Reads every ``episodes/*/result.json`` of each folder (as `wavego evaluate` writes them;
``--glob`` picks other files under the folders), pairs them by episode id and prints:
successes before and after, the episodes lost and gained (McNemar's discordant pairs, with
the exact two-sided p-value), the contacts (collisions) before and after with the number of
episodes that had more and fewer (exact two-sided sign test) and a paired bootstrap 95 %
interval of the change in their total (10,000 resamples of the episodes, seed 0), the
simulated time, the workers' wall time and its ratio, and the median final goal distance of
the successes. ``--list`` names the discordant episodes and the largest contact changes.
Figures only: the wall time depends on the load.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

RESULTS = "**/episodes/*/result.json"


def load(folder: Path, pattern: str = RESULTS) -> dict[str, dict[str, Any]]:
    """episode id -> result.json of every finished episode under ``folder``."""
    out: dict[str, dict[str, Any]] = {}
    for path in sorted(folder.glob(pattern)):
        row = json.loads(path.read_text())
        eid = str(row["episode_id"])
        if eid in out:
            raise SystemExit(f"{eid} twice under {folder} ({pattern}): narrow --glob")
        out[eid] = row
    if not out:
        raise SystemExit(f"no {pattern} under {folder}")
    return out


def contact_change(before: list[int], after: list[int]) -> tuple[int, int, float, float, float]:
    """Episodes with more and with fewer contacts after, the sign test's exact two-sided p
    and the paired bootstrap 95 % interval of the change in the total."""
    d = np.asarray(after) - np.asarray(before)
    more, fewer = int((d > 0).sum()), int((d < 0).sum())
    p = binomtest(more, more + fewer).pvalue if more + fewer else 1.0
    rng = np.random.default_rng(0)
    totals = d[rng.integers(0, d.size, size=(10_000, d.size))].sum(axis=1)
    lo, hi = np.quantile(totals, [0.025, 0.975])
    return more, fewer, float(p), float(lo), float(hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--list", action="store_true", help="name the discordant episodes")
    ap.add_argument("--glob", default=RESULTS, help=f"result files to read ({RESULTS})")
    args = ap.parse_args()
    a, b = load(args.before, args.glob), load(args.after, args.glob)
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
    contacts = [[int(r[i]["metrics"]["collisions"]) for i in ids] for r in (a, b)]
    more, fewer, p_c, lo, hi = contact_change(*contacts)
    print(f"{len(ids)} paired episodes ({len(set(a) ^ set(b))} in one folder only)")
    print(f"successes {sum(ok(a, i) for i in ids)} -> {sum(ok(b, i) for i in ids)}: "
          f"lost {len(lost)}, gained {len(gained)} (exact McNemar p = {p:.3f})")
    print(f"contacts {sum(contacts[0])} -> {sum(contacts[1])}: {more} episodes more, {fewer} "
          f"fewer (exact sign test p = {p_c:.3f}); change of the total, paired bootstrap "
          f"95 % [{lo:+.0f}, {hi:+.0f}]")
    print(f"simulated {sim[0]:.0f} -> {sim[1]:.0f} s; worker wall {wall[0]:.0f} -> "
          f"{wall[1]:.0f} s ({wall[1] / max(wall[0], 1e-9):.2f}x)")
    print(f"final goal distance of the successes, median {med[0]:.3f} -> {med[1]:.3f} m")
    if args.list:
        for name, rows in (("lost", lost), ("gained", gained)):
            print(f"{name}: {', '.join(rows) or '-'}")
        moved = sorted(((b[i]["metrics"]["collisions"] - a[i]["metrics"]["collisions"], i)
                        for i in ids), key=lambda t: (-abs(t[0]), t[1]))
        print("largest contact changes: " + (", ".join(f"{i} {d:+d}" for d, i in moved[:5]
                                                        if d) or "-"))


if __name__ == "__main__":
    main()
