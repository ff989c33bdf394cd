"""Episodes per second of the evaluation harness, and the full reproduction's wall time.

    python benchmarks/bench_reproduce.py --n 4 --workers 2

Runs ``--n`` `id` episodes of each runnable method of the reproduction plan through the
process pool (a fresh temporary run folder, so nothing is resumed), measures episodes/s per
method, and extrapolates the full reproduction (every run of `wavego.eval.reproduce.plan` on
99 episodes, plus the stopping probes and the long episode). Methods that cannot run here are
costed like the slowest runnable one and named. Figures only, never asserted: they depend on
the machine, and on a shared CPU they are pessimistic.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from wavego.errors import ConfigError
from wavego.eval.harness import prepare, run_prepared
from wavego.eval.reproduce import FULL, QUICK, load_suite, plan
from wavego.eval.stopping import cancellation_probes, settling_trials


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=4, help="id episodes per method (default 4)")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    episodes, sha = load_suite("id", args.n)
    methods = sorted({m for _, m in plan()})
    missing: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for m in methods:
            try:
                runs.append(prepare(m, episodes, Path(tmp) / m, episodes_sha256=sha))
            except ConfigError:
                missing.append(m)
        t0 = time.perf_counter()
        run_prepared(runs, workers=args.workers)
        wall = time.perf_counter() - t0
        per_ep = {}
        for r in runs:
            rows = r.folder.rows(r.ids)
            per_ep[r.method] = sum(float(x["wall_s"]) for x in rows) / len(rows)
            print(f"{r.method:<18} {len(rows)} episodes, {per_ep[r.method]:6.2f} s each "
                  f"(inside a worker)")
    n = sum(len(r.ids) for r in runs)
    print(f"all: {n} episodes in {wall:.1f} s on {args.workers} workers: {n / wall:.3f} "
          "episodes/s (one pool, its start included)")
    t0 = time.perf_counter()
    settling_trials()
    cancellation_probes(FULL.probes)
    probes_s = time.perf_counter() - t0
    print(f"stopping probes (9 settling trials, {6 * FULL.probes} cancellation probes): "
          f"{probes_s:.1f} s")
    if not per_ep:
        print("no method can run here: nothing to extrapolate")
        return
    slowest = max(per_ep.values())
    overhead = wall * args.workers / max(sum(per_ep[r.method] * len(r.ids) for r in runs), 1e-9)
    for label, size in (("full", FULL.episodes), ("quick", QUICK.episodes)):
        work = sum(per_ep.get(m, slowest) * size for _, m in plan())
        est = work * overhead / args.workers
        print(f"{label} reproduction: {len(plan())} runs x {size} episodes = "
              f"{len(plan()) * size} episodes, about {est / 60:.1f} min of episodes on "
              f"{args.workers} workers (measured pool efficiency x{overhead:.2f}) "
              f"+ {probes_s:.0f} s probes (long episode not included)")
    if missing:
        print(f"costed like the slowest runnable method ({slowest:.2f} s/episode), since "
              f"they cannot run here: {', '.join(missing)}")


if __name__ == "__main__":
    main()
