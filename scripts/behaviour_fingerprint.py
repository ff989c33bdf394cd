"""Fingerprint the closed-loop behaviour: sha256 of each short run's audit log and result.

    python scripts/behaviour_fingerprint.py --out /tmp/fp_new.json
    git worktree add /tmp/base <commit>       # then, from /tmp/base (its checkpoints/):
    PYTHONPATH=/tmp/base/src python <this checkout>/scripts/behaviour_fingerprint.py \
        --out /tmp/fp_base.json
    cmp /tmp/fp_base.json /tmp/fp_new.json    # identical files: identical behaviour

A refactor that claims "no behaviour change" runs this before and after and compares the two
JSON files byte for byte. The runs: the first ``--episodes`` episodes of the ``id`` suite
(seed 0), their timeout capped at ``--cap-s`` simulated seconds so the whole set takes a few
minutes on one core, under the reference and the learned predictor with every selector, and
the simplest baseline (``action_only``, its method's fixed K = 8). Wall-clock fields
(``wall_s``) are dropped from result.json before hashing: they are the only part of a run that
is not a function of its inputs. Run it from the repository root (the checkpoints under
``checkpoints/`` are read relative to it).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import json
import tempfile
from pathlib import Path
from typing import Any

from wavego.eval.closed_loop import run_episode
from wavego.sim.episodes import EpisodeSpec, make_suite

try:  # where the configs live since wavego.assembly
    from wavego.assembly import RunConfig, method_config
except ImportError:  # a commit from before issue 14 keeps them in eval/
    RunConfig = importlib.import_module("wavego.eval.closed_loop").RunConfig
    method_config = importlib.import_module("wavego.eval.methods").method_config

SELECTORS = ("fixed4", "fixed8", "fixed16", "entropy", "uncertainty", "risk")
WALL_CLOCK_KEYS = frozenset({"wall_s"})


def _runs() -> list[tuple[str, Any]]:
    """(name, RunConfig) of every fingerprinted run, in a fixed order."""
    runs: list[tuple[str, Any]] = []
    for predictor in ("reference", "learned"):
        runs += [(f"{predictor}-{s}", RunConfig(predictor=predictor, selector=s))
                 for s in SELECTORS]
    runs.append(("action_only", method_config("action_only")))
    return runs


def _without_wall_clock(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _without_wall_clock(v) for k, v in value.items()
                if k not in WALL_CLOCK_KEYS}
    if isinstance(value, list):
        return [_without_wall_clock(v) for v in value]
    return value


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def fingerprint(folder: Path) -> dict[str, str]:
    """The hashes of one run folder: audit log and trajectory as written, result less wall
    time (re-serialised with sorted keys, so only its content counts)."""
    result = json.loads((folder / "result.json").read_text())
    body = json.dumps(_without_wall_clock(result), sort_keys=True).encode()
    return {"audit.jsonl": _sha((folder / "audit.jsonl").read_bytes()),
            "result.json": _sha(body),
            "trajectory.json": _sha((folder / "trajectory.json").read_bytes())}


def episodes(n: int, cap_s: float) -> list[EpisodeSpec]:
    return [dataclasses.replace(e, timeout_s=min(e.timeout_s, cap_s))
            for e in make_suite("id", n, 0)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="JSON file of the fingerprints")
    p.add_argument("--episodes", type=int, default=3, help="first N id episodes (default 3)")
    p.add_argument("--cap-s", type=float, default=60.0,
                   help="simulated-time cap on each episode's timeout (default 60 s)")
    args = p.parse_args()
    eps = episodes(args.episodes, args.cap_s)
    prints: dict[str, dict[str, str]] = {}
    with tempfile.TemporaryDirectory(prefix="wavego-fingerprint-") as tmp:
        for name, config in _runs():
            for ep in eps:
                folder = Path(tmp) / name / ep.id
                run_episode(ep, config, folder)
                prints[f"{name}/{ep.id}"] = fingerprint(folder)
                print(f"{name}/{ep.id}: {prints[f'{name}/{ep.id}']['audit.jsonl'][:12]}",
                      flush=True)
    body = {"episodes": args.episodes, "cap_s": args.cap_s, "runs": prints}
    args.out.write_text(json.dumps(body, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
