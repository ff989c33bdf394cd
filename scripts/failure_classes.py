"""Failed episodes of run folders sorted into coarse classes from their audit logs.

    python scripts/failure_classes.py runs/reproduce/runs/*/wavego [--list]

Reads each folder's ``episodes/*/result.json`` and ``audit.jsonl`` (as `wavego evaluate` and
`wavego reproduce` write them). The rules, first match wins: ``jam`` (5 or more residual
cancels with the robot measured still), ``near-goal timeout (<subgoal>)`` (timed out within
0.5 m of the goal; the subgoal of the last record), ``collisions`` (3 or more), ``gate
refusals`` (any gate veto), ``boxed in`` (more than 40 clearance / e-stop cancels), ``short
(<subgoal>)`` (ended within 1.5 m: a timeout, or done declared short of the goal radius),
``far (<subgoal>)``. Prints the counts over all folders, and with ``--list`` one line per
episode. Changes nothing.
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path
from typing import Any

from wavego.executor.audit import ExecutionRecord, read_audit
from wavego.types import VetoCode


def classify(result: dict[str, Any], audit: list[ExecutionRecord]) -> str:
    """The class of a failed episode (see the module doc)."""
    m = result["metrics"]
    rejected = {a.veto for a in audit if a.rejected}
    cancels = result.get("runtime", {}).get("cancels", {})
    d = float(m["final_goal_distance"])
    sub = audit[-1].task_subgoal if audit else None
    jam = sum(1 for a in audit if a.veto is VetoCode.RESIDUAL
              and abs(a.obs.measured[0]) < 0.01 and abs(a.obs.measured[2]) < 0.05)
    if jam >= 5:
        return "jam"
    if d < 0.5 and m["timed_out"]:
        return f"near-goal timeout ({sub})"
    if m["collisions"] >= 3:
        return "collisions"
    if any(v.value.startswith("gate") for v in rejected):
        return "gate refusals"
    if cancels.get("clearance", 0) + cancels.get("estop", 0) > 40:
        return "boxed in"
    if d < 1.5:
        return f"short ({sub})"
    return f"far ({sub})"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, help="run folders (each with episodes/)")
    p.add_argument("--list", action="store_true", help="one line per failed episode")
    args = p.parse_args()
    counts: collections.Counter[str] = collections.Counter()
    rows = []
    for run in args.runs:
        for res in sorted(run.glob("episodes/*/result.json")):
            result = json.loads(res.read_text(encoding="utf-8"))
            if result["metrics"]["success"]:
                continue
            cls = classify(result, read_audit(res.with_name("audit.jsonl")))
            counts[cls] += 1
            rows.append((result["episode_id"], cls,
                         round(float(result["metrics"]["final_goal_distance"]), 2),
                         bool(result["metrics"]["timed_out"])))
    print(f"{sum(counts.values())} failed episodes")
    for name, n in counts.most_common():
        print(f"  {n:4d}  {name}")
    if args.list:
        for eid, cls, d, timed_out in rows:
            print(f"  {eid}  {cls}  {d} m  {'timeout' if timed_out else 'done declared'}")


if __name__ == "__main__":
    main()
