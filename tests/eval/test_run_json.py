"""A run folder whose run.json is truncated or not a run record is refused with a typed error
naming the file, not a raw JSONDecodeError / AttributeError."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wavego.cli.main import main as cli_main
from wavego.eval.runs import RunFileError, RunFolder, read_run_json

MANIFEST = {"version": 1, "key": "k" * 64, "method": "oracle", "suite": "id"}


@pytest.mark.parametrize(("text", "says"), [
    (json.dumps(MANIFEST, indent=2)[:40], "not valid JSON"),  # torn
    ("", "not valid JSON"),
    ("[1, 2]", "JSON list, not an object"),
    ("\xff\xfe", "unreadable"),
])
def test_a_bad_run_json_is_a_typed_error_naming_the_file(tmp_path: Path, text: str,
                                                          says: str) -> None:
    (tmp_path / "run.json").write_bytes(text.encode("latin-1"))
    with pytest.raises(RunFileError, match=says) as info:
        RunFolder.open(tmp_path, MANIFEST)
    assert info.value.field == "run.json" and info.value.value == str(tmp_path / "run.json")
    assert str(tmp_path / "run.json") in str(info.value)


def test_a_good_run_json_is_resumed(tmp_path: Path) -> None:
    (tmp_path / "run.json").write_text(json.dumps(MANIFEST))
    assert RunFolder.open(tmp_path, MANIFEST).manifest == MANIFEST
    assert read_run_json(tmp_path / "run.json") == MANIFEST


def test_the_cli_says_which_file_and_exits_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text('{"version": 1, "key": "ab')
    code = cli_main(["evaluate", "--method", "oracle", "--n", "1", "--n-boot", "1",
                     "--workers", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert "RunFileError" in err and str(out / "run.json") in err
    assert not (out / "episodes.jsonl").exists()  # nothing ran
