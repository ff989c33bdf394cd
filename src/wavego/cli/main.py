"""The `wavego` command line. Each verb is a small module with ``main(argv) -> int``.

    wavego                       # the main job: wavego reproduce --quick
    wavego sim expert --suite id --n 20
    wavego sim show --suite id --episode 0 --out docs/episode.png
    wavego episodes make --suite id --n 99 --seed 0 --out episodes/id.jsonl
    wavego run --suite id --episode 0 --predictor reference --selector risk --out runs/id-0

An error of the package (`wavego.errors.WaveGoError`) that reaches this level is printed as
one line on stderr, ``wavego <verb>: <ErrorClass>: <message>``, and the command exits with the
error's ``exit_code``: 2 for bad usage or input (ConfigError, InvalidValue, a malformed file or
checkpoint), 1 for a failure while running. ``--debug`` (anywhere before a ``--``) or
``WAVEGO_DEBUG=1`` lets the error through with its traceback. Any other exception is a bug and
always shows its traceback.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from wavego.errors import WaveGoError


@dataclass(frozen=True)
class Verb:
    """One line of ``wavego --help``: the words typed, the module that implements them, and
    what it does. ``route``: the leading words that pick the module (default: all of them);
    the module parses the rest (``episodes make`` and ``episodes show`` share one module)."""

    words: str
    module: str
    summary: str
    route: str | None = None

    @property
    def key(self) -> tuple[str, ...]:
        return tuple((self.route or self.words).split())


# the one list of verbs: the dispatch table and the help text are both derived from it
# (modules imported lazily, so `wavego --help` stays fast)
VERB_LIST: tuple[Verb, ...] = (
    Verb("demo", "wavego.cli.demo",
         "a short expert demo on `id`: its measures and a top-down picture (see --help)"),
    Verb("sim expert", "wavego.cli.sim_expert",
         "run the privileged expert on a suite and print SR, SPL, collisions/100 m"),
    Verb("sim show", "wavego.cli.sim_show",
         "draw a top-down map plus RGB, depth and goal-image panels of one episode"),
    Verb("sim serve", "wavego.cli.sim_serve",
         "serve one episode's world in real time as a robot on the wire (ROS 2 / Zenoh)"),
    Verb("deploy", "wavego.cli.deploy",
         "one episode in wall-clock time on a plant (ros2 over Zenoh, or sim in-process)"),
    Verb("episodes make", "wavego.cli.episodes",
         "generate a suite of paired episodes as a JSONL file", route="episodes"),
    Verb("episodes show", "wavego.cli.episodes",
         "check an episode file and print its summary", route="episodes"),
    Verb("episodes homing", "wavego.cli.episodes",
         "the goal-in-view suite: each episode moved 2-3 m before its goal",
         route="episodes"),
    Verb("route make", "wavego.cli.route",
         "record (once, cached) the prior traversal of each episode: its route memory",
         route="route"),
    Verb("route show", "wavego.cli.route",
         "draw an episode's route: nodes on the map and the node images", route="route"),
    Verb("run", "wavego.cli.run",
         "one closed-loop episode through the executor (result + audit log)"),
    Verb("train", "wavego.cli.train",
         "train the world–action predictor (or --method a baseline) on collected data"),
    Verb("probe motion-token", "wavego.cli.probe",
         "linear probes of the motion token with the shuffled control"),
    Verb("collect", "wavego.cli.collect",
         "expert rollouts with noisy execution into resumable predictor shards"),
    Verb("reasoner check", "wavego.cli.reasoner",
         "does a served VLM (--base-url URL) answer in the task-state schema?"),
    Verb("goal-head train", "wavego.cli.goal_head",
         "train the terminal-event head (goal cue) and report its calibration"),
    Verb("risk collect", "wavego.cli.risk",
         "on-policy rollouts of the learned predictor into resumable risk-label shards"),
    Verb("calibrate", "wavego.cli.calibrate",
         "fit + calibrate the conditional-risk model: artifact and calibration.md"),
    Verb("evaluate", "wavego.cli.evaluate",
         "one method on one suite into a resumable run folder (metrics with CIs)"),
    Verb("reproduce", "wavego.cli.reproduce",
         "every table, probe and claim of the paper into one report (--quick: ~2 min)"),
    Verb("faults", "wavego.cli.faults",
         "fault-injection matrix: unsafe dispatches, time to zero velocity, lost records"),
    Verb("replay", "wavego.cli.replay",
         "re-draw a finished run (audit log + trajectory) as mp4 / rerun, no simulation"),
    Verb("export onnx", "wavego.cli.export",
         "the predictor's inference graph as ONNX, with the torch agreement check",
         route="export"),
    Verb("export lerobot", "wavego.cli.export",
         "collected episodes (expert, on-policy) as a LeRobotDataset v3: parquet + mp4",
         route="export"),
)
DEFAULT_ARGS = ("reproduce", "--quick")  # what a bare `wavego` runs: the main job

VERBS: dict[tuple[str, ...], str] = {v.key: v.module for v in VERB_LIST}


def usage() -> str:
    """``wavego --help``, from `VERB_LIST`."""
    lines = [f"  {'(none)':<15} the main job: the quick reproduction "
             f"(same as `wavego {' '.join(DEFAULT_ARGS)}`)"]
    lines += [f"  {v.words:<15} {v.summary}" for v in VERB_LIST]
    return "usage: wavego <verb> [options]\n\nverbs:\n" + "\n".join(lines) + "\n"


USAGE = usage()
DEBUG_FLAG = "--debug"
DEBUG_ENV = "WAVEGO_DEBUG"


def split_debug(args: Sequence[str]) -> tuple[list[str], bool]:
    """``args`` without ``--debug`` (none of the verbs has such an option; after a ``--`` it is
    a positional and kept), and whether it was there."""
    cut = list(args).index("--") if "--" in args else len(args)
    kept = [a for a in args[:cut] if a != DEBUG_FLAG] + list(args[cut:])
    return kept, len(kept) != len(args)


def debug_from_env() -> bool:
    return os.environ.get(DEBUG_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def report(exc: WaveGoError, prog: str) -> int:
    """Print ``exc`` as one line on stderr; returns its exit status."""
    text = " ".join(str(exc).split())
    print(f"{prog}: {type(exc).__name__}: {text} ({DEBUG_FLAG} or {DEBUG_ENV}=1: traceback)",
          file=sys.stderr)
    return type(exc).exit_code


def run_verb(module_name: str, argv: list[str], prog: str, debug: bool) -> int:
    """The verb's ``main(argv)``; a `WaveGoError` becomes one line and an exit status."""
    try:
        module = importlib.import_module(module_name)
        rc: int = module.main(argv)
    except WaveGoError as exc:
        if debug:
            raise
        return report(exc, prog)
    return rc


def main(argv: Sequence[str] | None = None) -> int:
    args, debug = split_debug(list(sys.argv[1:] if argv is None else argv))
    debug = debug or debug_from_env()
    if args and args[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    if not args:
        args = list(DEFAULT_ARGS)
    for n in (2, 1):
        key = tuple(args[:n])
        if key in VERBS:
            return run_verb(VERBS[key], args[n:], f"wavego {' '.join(key)}", debug)
    print(f"wavego: unknown verb {' '.join(args[:2])!r}\n\n{USAGE}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
