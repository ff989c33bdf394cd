"""Failed episodes that end in a K = 0 livelock: stopped, every selection "stop and re-sense".

    python scripts/k0_livelocks.py runs/reproduce/runs/*/wavego [--last 30] [--share 0.8]

Reads each folder's ``episodes/*/result.json`` and ``audit.jsonl`` (as `wavego evaluate` and
`wavego reproduce` write them) and lists the failed episodes in which at least ``--share`` of
the last ``--last`` audit records are ``risk_budget`` vetoes: the risk selector's K = 0, the
robot held still, until the timeout. Per episode: the task subgoal at the end, the final
goal distance, when the vetoes began, how many there were, and the range of the prefix
risk the audit records with them — R_t(1), since a rejection's offset is 0; the selector
compared R_t(4). Also counts the episodes in which the executor broke such a run with a
clearing move (``clearing move (risk_budget)``, docs/executor.md) and how many of them
succeeded. Prints; changes nothing.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from wavego.executor.audit import ExecutionRecord, read_audit
from wavego.types import VetoCode

RISK_MOVE = "clearing move (risk_budget)"  # the executor's move after K = 0 refusals


def livelock(result: dict[str, Any], audit: list[ExecutionRecord], last: int,
             share: float) -> dict[str, Any] | None:
    """The livelock's description, or None when the episode succeeded or ended otherwise."""
    if result["metrics"]["success"] or not audit:
        return None
    tail = audit[-last:]
    if sum(a.veto is VetoCode.RISK_BUDGET for a in tail) < share * len(tail):
        return None
    vetoes = [a for a in audit if a.veto is VetoCode.RISK_BUDGET]
    start = len(audit)  # where the closing run of risk_budget vetoes began
    while start > 0 and audit[start - 1].veto is VetoCode.RISK_BUDGET:
        start -= 1
    risks = [a.prefix_risk for a in vetoes if a.prefix_risk is not None]
    return {"episode": result["episode_id"], "subgoal": tail[-1].task_subgoal,
            "final_goal_distance": round(float(result["metrics"]["final_goal_distance"]), 2),
            "since_t": audit[start].t if start < len(audit) else None,
            "risk_budget_vetoes": len(vetoes),
            "prefix_risk": [round(min(risks), 3), round(max(risks), 3)] if risks else None}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, help="run folders (each with episodes/)")
    p.add_argument("--last", type=int, default=30, help="audit records looked at (30)")
    p.add_argument("--share", type=float, default=0.8,
                   help="share of them that are risk_budget vetoes (0.8)")
    args = p.parse_args()
    for run in args.runs:
        found, failed, moved, moved_ok = [], 0, 0, 0
        for res in sorted(run.glob("episodes/*/result.json")):
            result = json.loads(res.read_text(encoding="utf-8"))
            ok = bool(result["metrics"]["success"])
            failed += not ok
            audit = read_audit(res.with_name("audit.jsonl"))
            if any(a.note == RISK_MOVE for a in audit):
                moved += 1
                moved_ok += ok
            hit = livelock(result, audit, args.last, args.share)
            if hit is not None:
                found.append(hit)
        print(f"{run}: {len(found)} of {failed} failures end in a K = 0 livelock; "
              f"{moved} episodes had a risk-refusal clearing move ({moved_ok} succeeded)")
        for hit in found:
            print("  " + json.dumps(hit))


if __name__ == "__main__":
    main()
