"""The `wavego` command line. Each verb is a small module with ``main(argv) -> int``.

    wavego                       # the main job: wavego reproduce --quick
    wavego sim expert --suite id --n 20
    wavego sim show --suite id --episode 0 --out docs/episode.png
    wavego episodes make --suite id --n 99 --seed 0 --out episodes/id.jsonl
    wavego run --suite id --episode 0 --predictor reference --selector risk --out runs/id-0
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

# verb path -> module implementing it (imported lazily so `wavego --help` stays fast)
VERBS: dict[tuple[str, ...], str] = {
    ("demo",): "wavego.cli.demo",
    ("sim", "expert"): "wavego.cli.sim_expert",
    ("sim", "show"): "wavego.cli.sim_show",
    ("episodes",): "wavego.cli.episodes",  # its own verbs: make, show
    ("run",): "wavego.cli.run",
    ("train",): "wavego.cli.train",
    ("probe", "motion-token"): "wavego.cli.probe",
    ("collect",): "wavego.cli.collect",
    ("reasoner", "check"): "wavego.cli.reasoner",
    ("goal-head", "train"): "wavego.cli.goal_head",
    ("risk", "collect"): "wavego.cli.risk",
    ("calibrate",): "wavego.cli.calibrate",
    ("evaluate",): "wavego.cli.evaluate",
    ("reproduce",): "wavego.cli.reproduce",
    ("faults",): "wavego.cli.faults",
}

USAGE = """usage: wavego <verb> [options]

verbs:
  (none)          the main job: the quick reproduction (same as `wavego reproduce --quick`)
  demo            the same, with options (see `wavego demo --help`)
  sim expert      run the privileged expert on a suite and print SR, SPL, collisions/100 m
  sim show        draw a top-down map plus RGB, depth and goal-image panels of one episode
  episodes make   generate a suite of paired episodes as a JSONL file
  episodes show   check an episode file and print its summary
  run             one closed-loop episode through the executor (result + audit log)
  train           train the world–action predictor (or --method a baseline) on collected data
  probe motion-token  linear probes of the motion token with the shuffled control
  collect         expert rollouts with noisy execution into resumable predictor shards
  reasoner check  does a served VLM (--base-url URL) answer in the task-state schema?
  goal-head train train the terminal-event head (goal cue) and report its calibration
  risk collect    on-policy rollouts of the learned predictor into resumable risk-label shards
  calibrate       fit + calibrate the conditional-risk model: artifact and calibration.md
  evaluate        one method on one suite into a resumable run folder (metrics with CIs)
  reproduce       every table, probe and claim of the paper into one report (--quick: ~10 min)
  faults          fault-injection matrix: unsafe dispatches, time to zero velocity, lost records
"""


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    if not args:
        args = ["reproduce", "--quick"]
    for n in (2, 1):
        key = tuple(args[:n])
        if key in VERBS:
            module = importlib.import_module(VERBS[key])
            rc: int = module.main(args[n:])
            return rc
    print(f"wavego: unknown verb {' '.join(args[:2])!r}\n\n{USAGE}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
