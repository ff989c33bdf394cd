"""Run closed-loop episodes and write each one's result and audit log.

    wavego run --suite id --episode 0 --predictor reference --selector risk --out runs/id-0
    wavego run --suite id --n 50 --predictor learned --selector fixed8 --out runs/learned

With ``--n N`` it runs episodes ``--episode`` … ``--episode + N - 1`` into ``OUT/<id>/``
and prints SR, SPL and collisions per 100 m over them.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from wavego import paths
from wavego.assembly import PREDICTORS, REASONERS, SELECTORS, RunConfig
from wavego.eval.closed_loop import run_episode
from wavego.reasoner.vlm import VLMConfig
from wavego.sim.episodes import SUITES, make_suite, read_episodes


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego run", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="id", choices=SUITES)
    p.add_argument("--episode", type=int, default=0, help="episode index in the suite")
    p.add_argument("--n", type=int, default=1, help="run this many episodes from --episode")
    p.add_argument("--seed", type=int, default=0, help="suite generation seed (default 0)")
    p.add_argument("--episodes", type=Path, default=None, help="read episodes from this JSONL")
    p.add_argument("--predictor", default="reference", choices=PREDICTORS)
    p.add_argument("--selector", default="risk", choices=SELECTORS)
    p.add_argument("--delta", type=float, default=None,
                   help="risk budget δ (selector risk); default: the calibrated value of the "
                        "risk artifact when it applies, else 0.2")
    p.add_argument("--no-interrupt", action="store_true", help="disable pending-command "
                   "cancellation (the emergency stop stays on)")
    p.add_argument("--reasoner", default="builtin", choices=REASONERS,
                   help="task-state reasoner: built-in (default) or a served VLM")
    p.add_argument("--vlm-base-url", default=VLMConfig.base_url,
                   help="OpenAI-compatible endpoint of the VLM (with --reasoner vlm)")
    p.add_argument("--vlm-model", default=VLMConfig.model, help="served model name")
    p.add_argument("--checkpoint", default=paths.PREDICTOR,
                   help="learned predictor checkpoint folder (with --predictor learned)")
    p.add_argument("--goal-head", default=paths.GOAL_HEAD,
                   help="terminal-event head giving the learned rollouts a goal cue "
                        "('none': no cue)")
    p.add_argument("--out", type=Path, default=Path("runs/latest"), help="output folder")
    args = p.parse_args(list(argv))
    if args.episode < 0 or args.n < 1:
        p.error(f"need --episode >= 0 and --n >= 1, got {args.episode} and {args.n}")
    last = args.episode + args.n
    if args.episodes is not None:
        episodes = read_episodes(args.episodes)
        if last > len(episodes):
            p.error(f"episodes up to {last - 1} asked but {args.episodes} holds {len(episodes)}")
    else:
        episodes = make_suite(args.suite, last, args.seed)
    vlm = (VLMConfig(base_url=args.vlm_base_url, model=args.vlm_model)
           if args.reasoner == "vlm" else None)
    config = RunConfig(predictor=args.predictor, selector=args.selector, delta=args.delta,
                       interruption=not args.no_interrupt, reasoner_backend=args.reasoner,
                       vlm=vlm, checkpoint=args.checkpoint,
                       goal_head=None if args.goal_head == "none" else args.goal_head)
    results = []
    for episode in episodes[args.episode:last]:
        out = args.out if args.n == 1 else args.out / episode.id
        r = run_episode(episode, config, out)
        results.append(r)
        m = r.metrics
        p95 = "n/a" if r.reaction_p95 is None else f"{r.reaction_p95:.2f}s"
        print(f"{r.episode_id}: success={m['success']} spl={m['spl']:.2f} "
              f"collisions={m['collisions']} t={m['completion_time']:.1f}s "
              f"replans={r.replans} reaction_p95={p95} wall={r.wall_s:.1f}s -> {out}",
              flush=True)
    if args.n > 1:
        n = len(results)
        dist = sum(r.metrics["path_length"] for r in results)
        coll = sum(r.metrics["collisions"] for r in results)
        sr = sum(bool(r.metrics["success"]) for r in results) / n
        spl = sum(r.metrics["spl"] for r in results) / n
        per100 = 100.0 * coll / dist if dist > 0 else 0.0
        print(f"{args.suite} episodes={n} predictor={args.predictor} selector={args.selector} "
              f"interrupt={not args.no_interrupt}: SR={100 * sr:.1f}% SPL={100 * spl:.1f}% "
              f"collisions/100m={per100:.2f}")
    return 0
