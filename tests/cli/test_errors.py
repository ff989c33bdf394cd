"""One top-level handler: the package's own errors reach the user as one line on stderr and
exit 2 (bad usage or input) or 1 (a failure while running); --debug or WAVEGO_DEBUG=1 shows
the traceback; anything else is a bug and keeps its traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

from wavego.cli import main as cli
from wavego.errors import (
    ConfigError,
    EpisodeFileError,
    InfeasibleEpisode,
    InvalidValue,
    LedgerFileError,
    MalformedTaskState,
    ResetNeeded,
    RouteRecordingFailed,
    WaveGoError,
)

SHIPPED = Path(__file__).resolve().parents[2] / "episodes" / "id.jsonl"


@pytest.fixture
def verb(monkeypatch: pytest.MonkeyPatch) -> list[BaseException]:
    """`wavego boom` raises whatever the test appends to the returned list."""
    raises: list[BaseException] = []

    def boom_main(argv: list[str]) -> int:
        raise raises[0]

    module = types.ModuleType("wavego_test_boom")
    module.main = boom_main  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "wavego_test_boom", module)
    monkeypatch.setitem(cli.VERBS, ("boom",), "wavego_test_boom")
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    return raises


@pytest.mark.parametrize(("error", "code"), [
    (ConfigError("delta", -1.0, "the risk budget must lie in [0, 1]"), 2),
    (InvalidValue("id", "../x", "must be a safe name"), 2),
    (EpisodeFileError("eps.jsonl", 3, "id", "bad"), 2),
    (LedgerFileError("runs/x/episodes.jsonl", 2, "spl", "spl=1e308: out of [0, 1]"), 2),
    (ResetNeeded("step before reset"), 1),
    (InfeasibleEpisode("no path"), 1),
    (RouteRecordingFailed("id-0000", "the expert never arrived"), 1),
    (MalformedTaskState("task_state", "{}", "not in schema"), 1),
    (WaveGoError("something broke"), 1),
])
def test_own_errors_are_one_line_and_an_exit_status(
        verb: list[BaseException], capsys: pytest.CaptureFixture[str], error: WaveGoError,
        code: int) -> None:
    verb.append(error)
    assert cli.main(["boom", "--x"]) == code
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"wavego boom: {type(error).__name__}: {error}")
    assert "--debug" in err


def test_a_multi_line_message_is_printed_on_one_line(verb: list[BaseException],
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    verb.append(ConfigError("config", "a\nb", "line one\nline two"))
    assert cli.main(["boom"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("argv", [["--debug", "boom"], ["boom", "--debug"],
                                  ["boom", "--x", "--debug", "y"]])
def test_debug_lets_the_error_through(verb: list[BaseException], argv: list[str]) -> None:
    verb.append(ConfigError("k", 5, "not a candidate"))
    with pytest.raises(ConfigError):
        cli.main(argv)


def test_the_env_var_lets_the_error_through(verb: list[BaseException],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    verb.append(ResetNeeded("x"))
    monkeypatch.setenv(cli.DEBUG_ENV, "1")
    with pytest.raises(ResetNeeded):
        cli.main(["boom"])
    monkeypatch.setenv(cli.DEBUG_ENV, "0")
    assert cli.main(["boom"]) == 1


def test_a_bug_keeps_its_traceback(verb: list[BaseException]) -> None:
    verb.append(KeyError("oops"))
    with pytest.raises(KeyError):
        cli.main(["boom"])


def test_split_debug() -> None:
    assert cli.split_debug(["run", "--debug", "--n", "2"]) == (["run", "--n", "2"], True)
    assert cli.split_debug(["run", "--n", "2"]) == (["run", "--n", "2"], False)
    assert cli.split_debug(["x", "--", "--debug"]) == (["x", "--", "--debug"], False)


def test_real_verbs_through_the_console(tmp_path: Path) -> None:
    """As a user sees it: `wavego run` with an index beyond the suite and with a
    path-traversing episode id; no traceback, exit 2, nothing written."""
    bad = {**json.loads(SHIPPED.read_text().splitlines()[0]), "id": "../../escape_a"}
    episodes = tmp_path / "eps.jsonl"
    episodes.write_text(json.dumps(bad) + "\n")
    out = tmp_path / "a" / "out"
    env = {k: v for k, v in os.environ.items() if k != cli.DEBUG_ENV}
    for argv, words in ((["--episode", "100000"], "ConfigError: episode=100000"),
                        (["--n", "2", "--episodes", str(episodes)], "EpisodeFileError")):
        res = subprocess.run([sys.executable, "-m", "wavego.cli.main", "run", *argv, "--out",
                              str(out)], capture_output=True, text=True, env=env, timeout=120,
                             check=False)
        assert res.returncode == 2, res.stderr
        assert res.stderr.startswith(f"wavego run: {words}") and "Traceback" not in res.stderr
        assert res.stderr.count("\n") == 1
    assert not out.exists() and not (tmp_path / "escape_a").exists()
    res = subprocess.run([sys.executable, "-m", "wavego.cli.main", "run", "--episode",
                          "100000", "--out", str(out)], capture_output=True, text=True,
                         env={**env, cli.DEBUG_ENV: "1"}, timeout=120, check=False)
    assert res.returncode == 1 and "Traceback" in res.stderr and "ConfigError" in res.stderr
