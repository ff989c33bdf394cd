"""`wavego replay`: re-draw a finished run from its audit log and trajectory, no simulation.

    wavego run --suite id --episode 0 --predictor learned --out runs/id-0
    wavego replay runs/id-0 --video out/id-0-replay.mp4 --rerun out/id-0-replay.rrd

The map, the driven trail, K and R_t(K) of each prefix and every veto, from ``audit.jsonl``
and ``trajectory.json``; no RGB or depth (the run folder keeps none: ``wavego run --video``
records them live). The episode is found by its id in the generated suite (``--seed``) or in
``--episodes FILE``.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego replay", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, help="a `wavego run` output folder")
    p.add_argument("--video", type=Path, default=None, help="mp4 file to write")
    p.add_argument("--rerun", type=Path, default=None, help="rerun .rrd file to write")
    p.add_argument("--episodes", type=Path, default=None, help="the run's episode file")
    p.add_argument("--seed", type=int, default=0, help="suite generation seed (default 0)")
    args = p.parse_args(list(argv))
    if args.video is None and args.rerun is None:
        p.error("nothing to write: give --video FILE.mp4 and/or --rerun FILE.rrd")
    from wavego.ecosystem.replay import replay

    for line in replay(args.run_dir, args.video, args.rerun, args.episodes, args.seed):
        print(line)
    return 0
