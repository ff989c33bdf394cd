"""Reproduce every table and probe of the paper's evaluation into one report folder.

    wavego reproduce --quick --out runs/reproduce-quick       # about 2 minutes on 2 idle cores
    wavego reproduce --out runs/reproduce --docs docs/REPRODUCTION.md

Writes report.md (tables with 95 % intervals, each claim of BENCHMARK.md judged), episodes.csv,
LaTeX tables, plots, the stopping probes and the long multi-goal episode. Resumable: rerun the
same command after an interruption and finished episodes are kept.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego.eval.backends import BACKENDS
from wavego.eval.reproduce import reproduce


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego reproduce", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="fewer episodes (the sizes are "
                   "printed in the report)")
    p.add_argument("--out", type=Path, default=None,
                   help="report folder (default runs/reproduce or runs/reproduce-quick)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--backend", default="process", choices=BACKENDS)
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--docs", type=Path, default=None,
                   help="also write the report here (e.g. docs/REPRODUCTION.md)")
    args = p.parse_args(list(argv))
    out = args.out or Path("runs/reproduce-quick" if args.quick else "runs/reproduce")
    cmd = "wavego " + " ".join(["reproduce", *argv]) if argv else "wavego reproduce"
    report = reproduce(out, quick=args.quick, workers=args.workers, backend=args.backend,
                       address=args.address, docs=args.docs, argv=cmd)
    print(f"report: {report}", file=sys.stderr)
    return 0
