"""`wavego collect`: expert rollouts with noisy execution into resumable safetensors shards.

    wavego collect --split train --episodes 240 --workers 2 --out data/train
    wavego collect --split calib --episodes 40 --out data/calib
    wavego collect --split train --episodes 160 --workers 2 --out data/dagger1 \
        --policy checkpoints/predictor --max-steps 350     # on-policy (DAgger) data

c_t is recorded as the runner makes it at run time (`wavego.predictor.taskstate`):
``--setting route`` (default) localises on the episode's route memory (recorded on demand
into ``--route-cache``) and carries the next node; ``--setting image`` is the image-goal
setting. The goal cue is the terminal-event head ``--goal-head`` (``none``: the image
similarity), refreshed every ``--cue-every`` steps.

With ``--policy CKPT`` the learned predictor executes (fixed-K chunks, the executor's
emergency stop applied) and the expert only labels; ``--expert-share`` of the chunks stay the
noisy expert's (`wavego.predictor.dagger`).

Run the same command again after an interruption: finished shards are verified and kept, the
rest is produced. Prints episodes/s and samples/s (command steps) of this run.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego import paths
from wavego.errors import WaveGoError
from wavego.predictor.collect import CollectConfig, collect
from wavego.predictor.dagger import PolicyConfig
from wavego.predictor.language import LanguageConfig
from wavego.predictor.record import RecordConfig
from wavego.predictor.taskstate import SETTINGS, TaskStateConfig
from wavego.sim.episodes import SUITES
from wavego.sim.noise import NoiseConfig
from wavego.teach.cache import DEFAULT_FOLDER


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego collect", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--split", choices=SUITES, default="train")
    p.add_argument("--episodes", type=int, required=True, help="number of episodes")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument("--out", type=Path, required=True, help="collection folder")
    p.add_argument("--seed", type=int, default=0, help="suite and noise seed")
    p.add_argument("--episodes-per-shard", type=int, default=4)
    p.add_argument("--max-steps", type=int, default=None, help="truncate episodes (tests)")
    p.add_argument("--noise-scale", type=float, default=1.0, help="0: execute the labels")
    p.add_argument("--language-share", type=float, default=0.3)
    p.add_argument("--policy", default=None, metavar="CKPT",
                   help="on-policy collection: this predictor checkpoint executes")
    p.add_argument("--expert-share", type=float, default=0.25,
                   help="with --policy: share of chunks the expert executes")
    p.add_argument("--chunk", type=int, default=8, help="with --policy: steps per prediction")
    p.add_argument("--setting", choices=SETTINGS, default="route",
                   help="route memory (default) or the pure image-goal setting")
    p.add_argument("--goal-head", default=paths.GOAL_HEAD,
                   help="terminal-event head giving the goal cue ('none': image similarity)")
    p.add_argument("--cue-every", type=int, default=8,
                   help="command steps between goal-cue refreshes (the runner's fixed K)")
    p.add_argument("--route-cache", default=str(DEFAULT_FOLDER),
                   help="folder of the cached route memories")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: Sequence[str]) -> int:
    args = _parser().parse_args(list(argv))
    try:
        policy = None if args.policy is None else PolicyConfig(
            checkpoint=args.policy, expert_share=args.expert_share, chunk=args.chunk)
        task = TaskStateConfig(setting=args.setting, cue_every=args.cue_every,
                               goal_head=None if args.goal_head == "none" else args.goal_head,
                               route_cache=args.route_cache)
        record = RecordConfig(noise=NoiseConfig(scale=args.noise_scale),
                              language=LanguageConfig(share=args.language_share),
                              max_steps=args.max_steps, policy=policy, task=task)
        config = CollectConfig(split=args.split, episodes=args.episodes, seed=args.seed,
                               episodes_per_shard=args.episodes_per_shard, record=record)
        res = collect(args.out, config, workers=args.workers, progress=not args.no_progress)
    except WaveGoError as exc:
        print(f"wavego collect: {exc}", file=sys.stderr)
        return 2
    m = res.manifest
    c = m["counts"]
    print(f"{args.out}: {res.episodes} episodes, {res.steps} samples in {res.shards_total} "
          f"shards, {res.bytes / 1e6:.1f} MB; made {res.shards_made} shards in "
          f"{res.wall_s:.1f} s: {m['episodes_per_s']} episodes/s, {m['samples_per_s']} "
          f"samples/s")
    if args.policy is not None:
        print(f"learner-executed steps {c['policy_steps']}/{res.steps}")
    print(f"successes {c['expert_successes']}/{res.episodes} (aborted "
          f"{c['expert_aborted']}), failure events "
          f"{c['failure_events']}, collisions {c['collisions']}, with language "
          f"{c['with_language']}, onsets {c['onsets']}")
    shares = {g: round(100 * n / max(res.steps, 1), 1) for g, n in c["subgoals"].items()}
    print(f"c_t subgoal % {shares}, steps with a route node {c['steps_with_node']}/{res.steps}")
    if res.removed_temp:
        print(f"removed leftover temp files: {', '.join(res.removed_temp)}")
    return 0
