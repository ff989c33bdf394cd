"""What each reaction-latency p95 of a reproduction rests on.

    python scripts/reaction_events.py runs/reproduce [--suite id]

Per (suite, method) of ``RUN/runs/<suite>/<method>/episodes/*/result.json``: the evaluator's
invalidation events (`wavego.eval.reaction`), the episodes they come from, how many opened
on the first pending step (``hit_step`` 0), how many opened with the true footprint already
on the obstacle (``at_contact``; "n/a" for runs made before the field existed), how many
were pre-empted by the runtime's own cancellation (``preempted``, latency 0) and how many
cancellations dropped commands that would have run clear (``needless``; both "n/a" before
result version 2; by the runtime's veto code, printed after the top episode, where the run
recorded it), and the p95 of the answered latencies out of contact — the metric the
report gives — and of all of them. Prints; changes nothing.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from _run_folders import method_dirs, parse_run_args

from wavego.eval.reaction import reaction_latencies


def _events(method_dir: Path) -> Iterator[tuple[str, list[dict[str, Any]], Any]]:
    for result in sorted(method_dir.glob("episodes/*/result.json")):
        r = json.loads(result.read_text())
        yield str(r["episode_id"]), list(r.get("reactions", [])), r.get("reaction_needless")


def _p95(values: list[float]) -> str:
    return f"{float(np.percentile(values, 95)):.3f}" if values else "n/a"


def main() -> None:
    args = parse_run_args(__doc__.split("\n\n")[0])
    print(f"{'suite':<12} {'method':<17} {'events':>6} {'episodes':>8} {'step 0':>6} "
          f"{'contact':>7} {'pre-empt':>8} {'needless':>8} {'p95':>6} {'p95 all':>8}"
          "  top episode")
    for suite, method_dir in method_dirs(args.run, args.suite):
        found = list(_events(method_dir))
        per = {eid: evs for eid, evs, _ in found}
        evs = [e for es in per.values() for e in es]
        step0 = [e for e in evs if e["hit_step"] == 0]
        known = all("at_contact" in e for e in evs)
        contact = str(sum(bool(e["at_contact"]) for e in evs)) if known else "n/a"
        v2 = all(n is not None for _, _, n in found)
        pre = str(sum(bool(e.get("preempted")) for e in evs)) if v2 else "n/a"
        by_veto: Counter[str] = Counter()
        for _, _, n in found:  # an int before the split by veto code, then a dict
            by_veto.update(n if isinstance(n, dict) else {"?": int(n or 0)})
        needless = str(sum(by_veto.values())) if v2 else "n/a"
        split = ", ".join(f"{k} {v}" for k, v in by_veto.most_common() if k != "?")
        out = reaction_latencies(evs)  # what the report's p95 pools
        lat = [e["latency"] for e in evs if e["latency"] is not None]
        top = max(per, key=lambda k: len(per[k])) if evs else ""
        top_txt = f"{top} ({len(per[top])})" if top else ""
        print(f"{suite:<12} {method_dir.name:<17} {len(evs):>6} "
              f"{sum(1 for es in per.values() if es):>8} {len(step0):>6} {contact:>7} "
              f"{pre:>8} {needless:>8} {_p95(out):>6} {_p95(lat):>8}  {top_txt}"
              + (f"  needless: {split}" if split else ""))


if __name__ == "__main__":
    main()
