"""`wavego risk collect`: on-policy rollouts of the learned predictor for risk labels.

    wavego risk collect --split train --episodes 80 --workers 2 --out data/risk/train
    wavego risk collect --split calib --episodes 48 --workers 2 --out data/risk/calib

Whole 16-step prefixes, interruption off, emergency stop on; at every replanning time the
cues for every offset j and the observed outcome. Run the same command again after an
interruption: finished shards are verified and kept, the rest is produced.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego import paths
from wavego.errors import WaveGoError
from wavego.sim.episodes import SUITES


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego risk collect", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--split", choices=SUITES, default="train",
                   help="train for training labels, calib for calibration; a test suite "
                        "only for the bound-against-observed report")
    p.add_argument("--episodes", type=int, required=True)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, required=True, help="collection folder")
    p.add_argument("--seed", type=int, default=0, help="suite seed")
    p.add_argument("--episodes-per-shard", type=int, default=4)
    p.add_argument("--checkpoint", default=paths.PREDICTOR)
    p.add_argument("--goal-head", default=paths.GOAL_HEAD, help="'none': no goal cue")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: Sequence[str]) -> int:
    a = _parser().parse_args(list(argv))
    from wavego.calibrate.collect import RiskCollectConfig, collect
    from wavego.calibrate.rollout import RolloutConfig

    try:
        config = RiskCollectConfig(
            split=a.split, episodes=a.episodes, seed=a.seed,
            episodes_per_shard=a.episodes_per_shard,
            rollout=RolloutConfig(checkpoint=a.checkpoint,
                                  goal_head=None if a.goal_head == "none" else a.goal_head))
        m = collect(a.out, config, workers=a.workers, progress=not a.no_progress)
    except WaveGoError as exc:
        print(f"wavego risk collect: {exc}", file=sys.stderr)
        return 2
    print(f"{a.out}: {m['episodes']} episodes ({m['episode_success']} successes), "
          f"{m['records']} replanning records, {m['started']} started prefixes, failure "
          f"steps by cause {m['cause_steps']}; {m['wall_s']} s this run")
    return 0
