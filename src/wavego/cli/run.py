"""Run closed-loop episodes and write each one's result and audit log.

    wavego run --suite id --episode 0 --predictor reference --selector risk --out runs/id-0
    wavego run --suite id --n 50 --predictor learned --selector fixed8 --out runs/learned
    wavego run --suite id --episode 0 --predictor learned --video out/id-0.mp4 --rerun out/id-0.rrd

With ``--n N`` it runs episodes ``--episode`` … ``--episode + N - 1`` into ``OUT/<id>/``
and prints SR, SPL and collisions per 100 m over them (`wavego.eval.metrics.aggregate`, the
benchmark's own definitions).

On stderr it says when an episode folder already held a run (its files are replaced), and,
after an episode, how many of its task-state updates the reasoner failed (the runtime keeps
the last valid state; the audit log has each refusal with its reason).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego import _json, paths
from wavego.assembly import PREDICTORS, REASONERS, SELECTORS, RunConfig, Setting
from wavego.cli._common import add_episode_args, load_episodes
from wavego.errors import ConfigError
from wavego.eval.closed_loop import EpisodeResult, run_episode
from wavego.eval.metrics import aggregate, episode_row
from wavego.eval.runs import child_path
from wavego.reasoner.vlm import VLMConfig
from wavego.sim.episodes import SUITE_SIZE


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego run", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_episode_args(p, n_default=1)
    p.add_argument("--episode", type=int, default=0, help="index of the first episode")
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
    p.add_argument("--setting", default="route", choices=[s.value for s in Setting],
                   help="route memory: a prior traversal gives the next subgoal (default); "
                   "image: the goal image alone")
    p.add_argument("--video", type=Path, default=None,
                   help="also write the episode as an mp4 (one episode; wavego[viz])")
    p.add_argument("--rerun", type=Path, default=None,
                   help="also write a rerun .rrd recording (one episode; wavego[viz])")
    return p


def _config(args: argparse.Namespace) -> RunConfig:
    vlm = (VLMConfig(base_url=args.vlm_base_url, model=args.vlm_model)
           if args.reasoner == "vlm" else None)
    return RunConfig(predictor=args.predictor, selector=args.selector, delta=args.delta,
                     interruption=not args.no_interrupt, reasoner_backend=args.reasoner,
                     vlm=vlm, checkpoint=args.checkpoint,
                     goal_head=None if args.goal_head == "none" else args.goal_head,
                     setting=Setting(args.setting))


def _print_episode(r: EpisodeResult, out: Path) -> None:
    m = r.metrics
    p95 = "n/a" if r.reaction_p95 is None else f"{r.reaction_p95:.2f}s"
    print(f"{r.episode_id}: success={m['success']} spl={m['spl']:.2f} "
          f"collisions={m['collisions']} t={m['completion_time']:.1f}s "
          f"replans={r.replans} reaction_p95={p95} wall={r.wall_s:.1f}s -> {out}", flush=True)


RUN_FILES = ("audit.jsonl", "result.json", "trajectory.json")  # what run_episode writes
_REFUSAL = b'"taskstate_malformed"'


def previous_runs(outs: Sequence[Path]) -> list[Path]:
    """The episode folders among ``outs`` that already hold a run's files."""
    return [o for o in outs if any((o / name).is_file() for name in RUN_FILES)]


def _replaced_note(args: argparse.Namespace, outs: Sequence[Path]) -> str | None:
    held = previous_runs(outs)
    if not held:
        return None
    if args.n == 1:
        return (f"wavego run: {args.out} held a previous run; its {', '.join(RUN_FILES)} "
                f"are replaced (another --out would have kept them)")
    return (f"wavego run: {len(held)} of the {len(outs)} episode folders under {args.out} held "
            f"a previous run; their files are replaced (another --out would have kept them)")


def first_refusal(audit: Path) -> str | None:
    """The note of the first task-state refusal in an audit log (None: none, or unreadable):
    the log is scanned for the veto code, only that line is parsed."""
    try:
        with audit.open("rb") as fh:
            for line in fh:
                if _REFUSAL in line:
                    row = _json.loads(line)
                    note = row.get("note") if isinstance(row, dict) else None
                    return note if isinstance(note, str) else None
    except (OSError, ValueError):
        return None
    return None


def reasoner_note(r: EpisodeResult, out: Path) -> str | None:
    """One line when the reasoner failed task-state updates in the episode, else None."""
    failed = int(r.runtime.get("taskstate_malformed", 0))
    if failed <= 0:
        return None
    calls = int(r.runtime.get("reasoner_calls", 0))
    audit = out / "audit.jsonl"
    first = first_refusal(audit)
    why = f"; the first: {first[:200]}" if first else ""
    return (f"wavego run: {r.episode_id}: the reasoner failed {failed} of {calls} task-state "
            f"update(s), the last valid state was kept{why} (each is in {audit}, veto "
            f"taskstate_malformed)")


def check_suite_range(suite: str, episode: int, n: int) -> None:
    """A generated suite holds `SUITE_SIZE` episodes: refuse (ConfigError naming the option,
    with the valid range) what lies beyond, before a single episode is drawn — drawing is
    sequential, so ``--episode 100000`` would otherwise generate 100,001 of them."""
    hint = "for others, write a file with `wavego episodes make --n N` and pass --episodes"
    if n > SUITE_SIZE:
        raise ConfigError("n", n, f"the generated {suite} suite holds {SUITE_SIZE} episodes; "
                                  f"--n must lie in 1..{SUITE_SIZE} ({hint})")
    if episode + n > SUITE_SIZE:
        raise ConfigError("episode", episode,
                          f"the generated {suite} suite holds {SUITE_SIZE} episodes "
                          f"(0..{SUITE_SIZE - 1}); with --n {n}, --episode must lie in "
                          f"0..{SUITE_SIZE - n} ({hint})")


def main(argv: Sequence[str]) -> int:
    p = _parser()
    args = p.parse_args(list(argv))
    if args.episode < 0 or args.n < 1:
        p.error(f"need --episode >= 0 and --n >= 1, got {args.episode} and {args.n}")
    if args.delta is not None and not (math.isfinite(args.delta) and 0.0 <= args.delta <= 1.0):
        # (the risk selector checks it only when an episode builds it, after its audit.jsonl
        # was created)
        p.error(f"--delta is a risk budget and must lie in [0, 1], got {args.delta}")
    if args.delta is not None and args.selector != "risk":
        print(f"warning: --delta {args.delta} is ignored: only --selector risk has a risk "
              f"budget (this run uses {args.selector})", file=sys.stderr)
    last = args.episode + args.n
    if args.episodes is None:
        check_suite_range(args.suite, args.episode, args.n)
    episodes = load_episodes(args, start=args.episode)
    if len(episodes) < args.n:
        held = args.episode + len(episodes) if episodes else f"at most {args.episode}"
        p.error(f"episodes {args.episode}..{last - 1} asked but {args.episodes} holds {held}")
    # every episode folder is checked before the first is written
    outs = [args.out if args.n == 1 else child_path(args.out, e.id) for e in episodes]
    config = _config(args)
    replaced = _replaced_note(args, outs)
    if replaced:
        print(replaced, file=sys.stderr, flush=True)
    media = args.video is not None or args.rerun is not None
    if media and args.n != 1:
        p.error(f"--video and --rerun show one episode; got --n {args.n}")
    rows = []
    for episode, out in zip(episodes, outs, strict=True):
        recorder = None
        if media:
            from wavego.ecosystem.episode_media import Recorder

            recorder = Recorder()
        r = (run_episode(episode, config, out) if recorder is None
             else run_episode(episode, config, out, observer=recorder))
        _print_episode(r, out)
        if recorder is not None:
            from wavego.ecosystem.replay import write_media

            for line in write_media(episode, recorder.frames, out, args.video, args.rerun):
                print(line)
        note = reasoner_note(r, out)
        if note:
            print(note, file=sys.stderr, flush=True)
        rows.append(episode_row(r.to_dict(), None, f"{args.predictor}/{args.selector}"))
    if args.n > 1:
        agg = aggregate(rows)
        coll = "n/a" if agg["coll_100m"] is None else f"{agg['coll_100m']:.2f}"
        print(f"{args.suite} episodes={agg['n']} predictor={args.predictor} "
              f"selector={args.selector} interrupt={not args.no_interrupt}: "
              f"SR={agg['sr']:.1f}% SPL={agg['spl']:.1f}% collisions/100m={coll}")
    return 0
