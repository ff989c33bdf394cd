"""Numbers `wavego evaluate` / `wavego run` would only trip over after episodes ran (or once
the output was made) are refused first: exit 2, the flag and the value named, nothing run."""

from __future__ import annotations

from pathlib import Path

import pytest

from wavego.cli import _common
from wavego.cli import evaluate as evaluate_cli
from wavego.cli import run as run_cli
from wavego.errors import ConfigError
from wavego.eval import harness


class Reached(Exception):
    """The checks passed: the verb went on to read episodes or run them."""


def _reached(*args: object, **kwargs: object) -> object:
    raise Reached


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    for module, name in ((evaluate_cli, "load_suite"), (evaluate_cli, "read_episodes"),
                         (evaluate_cli, "evaluate"), (_common, "make_suite"),
                         (_common, "read_episodes"), (run_cli, "run_episode")):
        monkeypatch.setattr(module, name, _reached)


@pytest.mark.parametrize(("argv", "flag", "value"), [
    (["--n-boot", "0"], "--n-boot", "0"),
    (["--n-boot", "-3"], "--n-boot", "-3"),
    (["--workers", "0"], "--workers", "0"),
    (["--max-sim-s", "0"], "--max-sim-s", "0.0"),
    (["--max-sim-s", "nan"], "--max-sim-s", "nan"),
    (["--seed", "-1"], "--seed", "-1"),
])
def test_evaluate_refuses_a_bad_number_before_any_episode(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        flag: str, value: str) -> None:
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        evaluate_cli.main(["--method", "oracle", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert f"{flag} must be" in err and f"got {value}" in err
    assert not out.exists()


def test_evaluate_with_good_numbers_goes_on(no_work: None, tmp_path: Path) -> None:
    with pytest.raises(Reached):
        evaluate_cli.main(["--method", "oracle", "--out", str(tmp_path / "out"), "--n-boot",
                           "1", "--workers", "1", "--max-sim-s", "2", "--seed", "0"])


@pytest.mark.parametrize("delta", ["-1", "1.5", "nan", "inf"])
def test_run_refuses_a_risk_budget_outside_0_1_before_any_episode(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str], delta: str) -> None:
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        run_cli.main(["--delta", delta, "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "--delta" in err and f"got {float(delta)}" in err
    assert not out.exists()


def test_run_with_a_valid_delta_goes_on(no_work: None, tmp_path: Path) -> None:
    with pytest.raises(Reached):
        run_cli.main(["--delta", "0.1", "--out", str(tmp_path / "out")])


def test_the_library_refuses_n_boot_before_opening_the_run_folder(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(harness, "prepare", _reached)
    with pytest.raises(ConfigError) as info:
        harness.evaluate("oracle", [], tmp_path / "out", n_boot=0)
    assert info.value.field == "n_boot" and info.value.value == 0


def test_run_warns_that_a_selector_without_a_budget_ignores_delta(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(Reached):
        run_cli.main(["--delta", "0.1", "--selector", "fixed8", "--out", str(tmp_path / "o")])
    assert "--delta 0.1 is ignored" in capsys.readouterr().err
    with pytest.raises(Reached):
        run_cli.main(["--delta", "0.1", "--selector", "risk", "--out", str(tmp_path / "o")])
    assert "ignored" not in capsys.readouterr().err


def test_a_missing_episodes_file_is_a_typed_error(tmp_path: Path) -> None:
    from wavego.errors import EpisodeFileError
    from wavego.sim.episodes import read_episodes

    for path in (tmp_path / "nope.jsonl", tmp_path):
        with pytest.raises(EpisodeFileError, match="<file>") as info:
            read_episodes(path)
        assert info.value.path == str(path)


def test_evaluate_runs_every_episode_of_a_file_unless_told_otherwise(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """An --episodes file is run whole (its first 99 once, silently); --n still cuts it, and a
    suite still defaults to its 99."""
    from wavego.sim.episodes import make_suite, write_episodes

    path = tmp_path / "eps.jsonl"
    write_episodes(path, make_suite("id", 101, 0))
    got: list[int] = []

    def counting(method: str, episodes: list[object], *args: object, **kwargs: object
                 ) -> object:
        got.append(len(episodes))
        raise Reached

    monkeypatch.setattr(evaluate_cli, "evaluate", counting)
    for argv in (["--episodes", str(path)], ["--episodes", str(path), "--n", "3"], []):
        with pytest.raises(Reached):
            evaluate_cli.main(["--method", "oracle", "--out", str(tmp_path / "o"), *argv])
    assert got == [101, 3, 99]
