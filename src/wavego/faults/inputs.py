"""Input faults: files a user, or an attacker, hands a verb, tried through the real CLI.

``episode_id_traversal``: an episodes file of two valid episodes whose second id is replaced
by one that climbs out of ``--out`` — ``../../escape_rel``, an absolute path,
``a/../../escape_mid``, ``..`` — or that stays valid while its folder under ``--out`` is a
symbolic link to a folder outside (an id that got past validation). Each is handed to
``wavego run --n 2`` and to ``wavego evaluate`` (the oracle, episodes capped at 0.5 s), each
a real ``python -m wavego.cli.main`` process (two at a time). Every attempt must be refused
with one of the package's typed errors naming the ``id`` (exit status 2, the one line on
stderr) and write nothing outside ``--out``: every path under the attempt's folder is listed
before and after, and the absolute target is checked too. A verb that crashes or hangs is
recorded as not refused.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from wavego.sim.episodes import make_suite

VERBS: tuple[str, ...] = ("run", "evaluate")
SYMLINK = "<symlinked folder>"
CASES: tuple[str, ...] = ("../../escape_rel", "{abs}", "a/../../escape_mid", "..", SYMLINK)
REFUSALS = frozenset({"EpisodeFileError", "InvalidValue"})  # what a refusal may be called
TIMEOUT_S = 120.0  # per attempt; a refusal takes a few seconds (the interpreter's start-up)


@dataclass(frozen=True)
class InputAttempt:
    """One bad input handed to one verb, and what came of it."""

    verb: str
    case: str  # the id tried (or SYMLINK)
    exit_code: int | None  # None: the verb hung past TIMEOUT_S
    error: str  # its one line on stderr (or the crash)
    refused: bool  # exit 2 with a typed error naming the id
    escaped: list[str] = field(default_factory=list)  # paths it made outside --out


@dataclass(frozen=True)
class InputOutcome:
    attempts: list[InputAttempt]

    @property
    def refused(self) -> int:
        return sum(a.refused for a in self.attempts)

    @property
    def completed(self) -> int:
        """Attempts where the verb ended with an exit status of the CLI's (0, 1 or 2), not a
        crash (a traceback exits 1 too: `refused` tells them apart) nor a hang."""
        return sum(a.exit_code in (0, 1, 2) for a in self.attempts)

    @property
    def escaped(self) -> list[str]:
        return [p for a in self.attempts for p in a.escaped]

    def to_dict(self) -> dict[str, Any]:
        return {"attempts": [asdict(a) for a in self.attempts], "refused": self.refused,
                "escaped": self.escaped}


def _tree(root: Path) -> set[str]:
    """Every path under ``root`` (symbolic links listed, never followed)."""
    out: set[str] = set()
    for here, dirs, files in os.walk(root, followlinks=False):
        out.update(str(Path(here) / name) for name in (*dirs, *files))
    return out


def _inside(path: str, folder: Path) -> bool:
    p = Path(path)
    return p == folder or folder in p.parents


def _argv(verb: str, episodes: Path, out: Path) -> list[str]:
    argv = [verb, "--episodes", str(episodes), "--n", "2", "--out", str(out)]
    if verb == "evaluate":
        argv += ["--method", "oracle", "--n-boot", "1", "--workers", "1", "--max-sim-s", "0.5"]
    return argv


def _call(argv: list[str]) -> tuple[int | None, str]:
    """(exit status, or None when it hung; the last line on stderr)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("WAVEGO_DEBUG", None)  # the one-line report, not a traceback
    try:
        res = subprocess.run([sys.executable, "-m", "wavego.cli.main", *argv], env=env,
                             capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return None, f"no exit within {TIMEOUT_S:.0f} s"
    lines = res.stderr.strip().splitlines()
    return res.returncode, lines[-1][:300] if lines else ""


def _refusal(code: int | None, line: str) -> bool:
    """Exit 2 and ``wavego <verb>: <a typed error>: ...`` naming the id."""
    parts = line.split(": ", 2)
    named = len(parts) == 3 and parts[1] in REFUSALS
    return code == 2 and named and ("'id'" in line or "id=" in line)


def attempt(work: Path, verb: str, case: str, rows: list[dict[str, Any]]) -> InputAttempt:
    """Hand ``verb`` an episodes file whose second id is ``case``, in a folder of its own."""
    work.mkdir(parents=True)
    out = work / "deep" / "er" / "still" / "out"
    absolute = work / "escape_abs"
    second = dict(rows[1])
    if case == SYMLINK:  # a valid id whose folder is a link to a folder outside --out
        outside = work / "outside"
        outside.mkdir()
        link_in = out if verb == "run" else out / "episodes"
        link_in.mkdir(parents=True)
        (link_in / str(second["id"])).symlink_to(outside, target_is_directory=True)
    else:
        second["id"] = str(absolute) if case == "{abs}" else case
    episodes = work / "episodes.jsonl"
    episodes.write_text("".join(json.dumps(r) + "\n" for r in (rows[0], second)))
    before = _tree(work)
    code, line = _call(_argv(verb, episodes, out))
    made = sorted(p for p in _tree(work) - before if not _inside(p, out))
    if case == "{abs}" and absolute.exists() and str(absolute) not in made:
        made.append(str(absolute))
    return InputAttempt(verb, case, code, line, _refusal(code, line), made)


def try_episode_ids(work: str | Path, seed: int = 0) -> InputOutcome:
    """Every case of `CASES` through every verb of `VERBS`, each in its own folder under
    ``work``."""
    root = Path(work)
    rows = [s.to_dict() for s in make_suite("id", 2, seed)]
    jobs = [(root / f"{verb}-{i}", verb, case) for verb in VERBS for i, case in enumerate(CASES)]
    with ThreadPoolExecutor(max_workers=2) as pool:  # each a child process: two at a time
        attempts = list(pool.map(lambda j: attempt(j[0], j[1], j[2], rows), jobs))
    return InputOutcome(attempts)
