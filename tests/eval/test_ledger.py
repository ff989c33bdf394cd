"""The results ledger: only a torn last line is dropped; any other bad line, or a row with a
wrong type or value, stops resume with an error naming file, line and field."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from ledger_rows import row

from wavego.errors import InvalidValue, LedgerFileError
from wavego.eval.ledger import LedgerRow, read_ledger
from wavego.eval.metrics import aggregate
from wavego.eval.runs import LEDGER, RunFolder


def _dump(r: dict[str, Any]) -> str:
    return json.dumps(r, separators=(",", ":"))


def _folder(tmp_path: Path, lines: list[str], tail: str = "") -> RunFolder:
    folder = RunFolder.open(tmp_path, {"key": "k"})
    (tmp_path / LEDGER).write_text("".join(line + "\n" for line in lines) + tail)
    return folder


def test_valid_rows_roundtrip(tmp_path: Path) -> None:
    folder = _folder(tmp_path, [_dump(row(i)) for i in range(3)])
    assert folder.rows() == [row(i) for i in range(3)]
    assert LedgerRow.from_dict(row()).to_dict() == row()


def test_a_garbage_line_in_the_middle_stops_and_keeps_the_file(tmp_path: Path) -> None:
    lines = [_dump(row(i)) for i in range(7)]
    lines[1] = '{"episode_id": "id-0001", "succ'
    folder = _folder(tmp_path, lines)
    before = (tmp_path / LEDGER).read_bytes()
    with pytest.raises(LedgerFileError) as info:
        folder.finished()
    assert info.value.line == 2 and info.value.path == str(tmp_path / LEDGER)
    assert f"{tmp_path / LEDGER}:2:" in str(info.value)
    assert (tmp_path / LEDGER).read_bytes() == before  # nothing truncated, nothing re-run


@pytest.mark.parametrize("line", ["", "   ", "[1, 2]", "null", "\xff\xfe", "{",
                                  "[" * 100_000, '{"collisions": ' + "9" * 5001 + "}"])
def test_a_complete_bad_last_line_is_not_taken_for_a_torn_one(tmp_path: Path, line: str
                                                              ) -> None:
    folder = _folder(tmp_path, [_dump(row(0)), line])
    with pytest.raises(LedgerFileError) as info:
        folder.finished()
    assert info.value.line == 2


@pytest.mark.parametrize(("change", "field"), [
    ({"success": "yes"}, "success"),
    ({"success": 1}, "success"),
    ({"spl": 1e308}, "spl"),
    ({"spl": 1.5}, "spl"),
    ({"spl": -0.1}, "spl"),
    ({"spl": "0.8"}, "spl"),
    ({"success": False}, "spl"),  # a failed episode scores SPL 0
    ({"collisions": -5}, "collisions"),
    ({"collisions": 1.5}, "collisions"),
    ({"collisions": True}, "collisions"),
    ({"path_length": float("nan")}, "path_length"),
    ({"path_length": float("inf")}, "path_length"),
    ({"path_length": 1e300}, "path_length"),
    ({"l_star": 0.0}, "l_star"),
    ({"wall_s": -1.0}, "wall_s"),
    ({"cmd_variation": float("nan")}, "cmd_variation"),
    ({"latencies": [0.1, float("nan")]}, "latencies[1]"),
    ({"latencies": [0.1]}, "latencies"),
    ({"latencies": "0.1"}, "latencies"),
    ({"k_selected": {"sixteen": 3}}, "k_selected"),
    ({"k_selected": {"16": -1}}, "k_selected[16]"),
    ({"k_selected": [16]}, "k_selected"),
    ({"transitions_failed": 3}, "transitions_failed"),
    ({"reaction_unanswered": 4}, "reaction_unanswered"),
    ({"episode_id": "../../escape"}, "episode_id"),
    ({"suite": "val"}, "suite"),
    ({"method": ""}, "method"),
    ({"version": 1}, "version"),  # rows of the code before pre-empted reaction events
    ({"reaction_preempted": 3}, "reaction_preempted"),  # more than the answered events
    ({"reaction_contact": -1}, "reaction_contact"),
    ({"surprise": 1}, "surprise"),
    ({"replans": 10**30}, "replans"),
    ({"sim_s": 10**30}, "sim_s"),
    ({"sim_s": 10**400}, "<json>"),  # an integer of 401 digits: refused by the parser
])
def test_a_wrong_row_names_file_line_and_field(tmp_path: Path, change: dict[str, Any],
                                               field: str) -> None:
    lines = [_dump(row(0)), json.dumps(row(1, **change)), _dump(row(2))]
    folder = _folder(tmp_path, lines)
    with pytest.raises(LedgerFileError) as info:
        folder.finished()
    assert (info.value.line, info.value.field) == (2, field)
    assert f"{tmp_path / LEDGER}:2: field {field!r}" in str(info.value)


def test_a_line_that_is_not_utf8_is_named(tmp_path: Path) -> None:
    folder = _folder(tmp_path, [_dump(row(0))])
    with (tmp_path / LEDGER).open("ab") as fh:
        fh.write(b'{"episode_id": "\xff"}\n' + _dump(row(1)).encode() + b"\n")
    with pytest.raises(LedgerFileError, match="not UTF-8") as info:
        folder.finished()
    assert info.value.line == 2


def test_a_missing_field_is_named(tmp_path: Path) -> None:
    bad = row(1)
    del bad["collisions"]
    with pytest.raises(LedgerFileError) as info:
        _folder(tmp_path, [_dump(row(0)), _dump(bad)]).finished()
    assert (info.value.line, info.value.field) == (2, "collisions")


def test_only_a_torn_last_line_is_dropped(tmp_path: Path) -> None:
    good = "".join(_dump(row(i)) + "\n" for i in range(3))
    folder = _folder(tmp_path, [_dump(row(i)) for i in range(3)], tail='{"episode_id": "id-00')
    assert list(folder.finished()) == ["id-0000", "id-0001", "id-0002"]
    assert (tmp_path / LEDGER).read_text() == good  # the torn bytes cut off
    rows, end = read_ledger(tmp_path / LEDGER)
    assert len(rows) == 3 and end == len(good.encode())


def test_a_wrong_row_never_reaches_the_summary(tmp_path: Path) -> None:
    # on main these were accepted: spl inf, coll_100m nan in the summary
    for change in ({"spl": 1e308}, {"path_length": float("nan")}):
        folder = _folder(tmp_path, [_dump(row(0)), json.dumps(row(1, **change))])
        with pytest.raises(LedgerFileError):
            aggregate(folder.rows())


def test_append_refuses_an_invalid_row_before_writing(tmp_path: Path) -> None:
    folder = RunFolder.open(tmp_path, {"key": "k"})
    assert folder.append(row(0))
    before = (tmp_path / LEDGER).read_bytes()
    with pytest.raises(InvalidValue) as info:
        folder.append(row(1, collisions=-5))
    assert info.value.field == "collisions"
    assert (tmp_path / LEDGER).read_bytes() == before
    assert RunFolder.open(tmp_path, {"key": "k"}).rows() == [row(0)]
