"""`wavego run --episode N` is bounded by the suite size and refused, with the valid range,
before a single episode is generated or any output is created."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wavego.cli import _common
from wavego.cli import run as run_cli
from wavego.errors import ConfigError
from wavego.sim.episodes import SUITE_SIZE, read_episodes

SHIPPED = Path(__file__).resolve().parents[2] / "episodes" / "id.jsonl"


class Reached(Exception):
    """The range check passed: the verb went on to draw its episodes."""


def _no_drawing(*args: object, **kwargs: object) -> object:
    raise Reached


@pytest.mark.parametrize(("argv", "field", "valid"), [
    (["--episode", "100000"], "episode", "0..98"),
    (["--episode", "99"], "episode", "0..98"),
    (["--episode", "98", "--n", "2"], "episode", "0..97"),
    (["--suite", "scene_ood", "--episode", "500", "--n", "3"], "episode", "0..96"),
    (["--n", "100"], "n", "1..99"),
])
def test_an_index_beyond_the_suite_is_refused_before_anything(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv: list[str], field: str,
        valid: str) -> None:
    monkeypatch.setattr(_common, "make_suite", _no_drawing)
    out = tmp_path / "out"
    with pytest.raises(ConfigError) as info:
        run_cli.main([*argv, "--out", str(out)])
    assert info.value.field == field and valid in str(info.value)
    assert "--episodes" in str(info.value)  # says how to run others
    assert not out.exists()


@pytest.mark.parametrize("argv", [["--episode", str(SUITE_SIZE - 1)],
                                  ["--episode", "0", "--n", str(SUITE_SIZE)],
                                  ["--episode", "90", "--n", "9"]])
def test_the_last_episodes_of_the_suite_are_still_allowed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> None:
    monkeypatch.setattr(_common, "make_suite", _no_drawing)
    with pytest.raises(Reached):
        run_cli.main([*argv, "--out", str(tmp_path / "out")])


def test_an_episode_file_is_bounded_by_its_length(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "two.jsonl"
    path.write_text("".join(json.dumps(e.to_dict()) + "\n" for e in read_episodes(SHIPPED)[:2]))
    for argv, held in ((["--episode", "1", "--n", "3"], "holds 2"),
                       (["--episode", "5"], "holds at most 5")):
        with pytest.raises(SystemExit) as info:
            run_cli.main([*argv, "--episodes", str(path), "--out", str(tmp_path / "out")])
        assert info.value.code == 2 and held in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
