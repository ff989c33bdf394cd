"""Why each method's rollouts were cancelled: per (suite, method) of a reproduction or run
folder, from its audit logs.

    python scripts/cancel_breakdown.py runs/reproduce [--suite id]

For every ``RUN/runs/<suite>/<method>/episodes/*/audit.jsonl``: the rollouts that dispatched
at least one drive command ("used"), and the runtime's cancellations (records noted
``cancel``) by veto code, split into those that came before any command of their rollout was
dispatched (the first tick refused the prefix: a stop and a new prediction, nothing driven)
and those after. Prints; changes nothing.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from _run_folders import method_dirs, parse_run_args


def _episode(audit: Path) -> tuple[int, Counter[tuple[str, bool]]]:
    records = [json.loads(line) for line in audit.read_text().splitlines() if line.strip()]
    used = {r["prediction_id"] for r in records
            if r["kind"] == "drive" and not r["rejected"] and r["prediction_id"] >= 0}
    cancels: Counter[tuple[str, bool]] = Counter(
        (str(r["veto"]), r["prediction_id"] in used) for r in records
        if r.get("note") == "cancel")
    return len(used), cancels


def main() -> None:
    args = parse_run_args(__doc__.split("\n\n")[0])
    print(f"{'suite':<12} {'method':<17} {'used':>6}  cancels by veto: before any dispatch / "
          "after one")
    for suite, method_dir in method_dirs(args.run, args.suite):
        used, cancels = 0, Counter[tuple[str, bool]]()
        for audit in sorted(method_dir.glob("episodes/*/audit.jsonl")):
            n, c = _episode(audit)
            used += n
            cancels.update(c)
        vetoes = sorted({v for v, _ in cancels})
        split = ", ".join(f"{v} {cancels[(v, False)]} / {cancels[(v, True)]}"
                          for v in vetoes)
        print(f"{suite:<12} {method_dir.name:<17} {used:>6}  {split}")


if __name__ == "__main__":
    main()
