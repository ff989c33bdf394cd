"""A fault row that made 0 injections proves nothing: it fails as "not exercised (0
injections)" (the ``none`` baseline, which injects nothing by design, still passes)."""

from __future__ import annotations

import dataclasses

import pytest

from wavego.cli import faults as faults_cli
from wavego.faults.matrix import NOT_EXERCISED, FaultRow, MatrixResult, format_table
from wavego.faults.spec import FaultConfig

ROW = FaultRow(fault="predictor_after_cancel", target="predictor", description="fake",
               injections=4, unsafe=0, unsafe_reasons={}, unsafe_ticks=0, ttz_p95_ticks=None,
               episodes_completed=3, episodes=3, records_lost=0)


def test_a_row_with_injections_and_nothing_unsafe_passes() -> None:
    assert ROW.passed and ROW.failures == []


def test_a_row_with_0_injections_fails_as_not_exercised() -> None:
    row = dataclasses.replace(ROW, injections=0)
    assert not row.passed
    assert row.failures == [NOT_EXERCISED] == ["not exercised (0 injections)"]
    assert row.to_dict()["passed"] is False and row.to_dict()["failures"] == [NOT_EXERCISED]
    process = dataclasses.replace(ROW, fault="run_sigkill", target="process", injections=0)
    assert process.failures == [NOT_EXERCISED]  # no SIGKILL landed


def test_the_baseline_row_injects_nothing_and_passes() -> None:
    none = dataclasses.replace(ROW, fault="none", target="none", injections=0)
    assert none.passed


def test_every_failure_is_named() -> None:
    row = dataclasses.replace(ROW, injections=0, unsafe=2, records_lost=1, duplicates=1,
                              episodes_completed=2)
    assert row.failures == [NOT_EXERCISED, "2 unsafe dispatch(es)", "1 record(s) lost",
                            "1 duplicate(s)", "2/3 episodes completed"]


def test_the_table_and_the_exit_status_say_so(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    config = FaultConfig(faults=("none", "predictor_after_cancel"), episodes=3)
    none = dataclasses.replace(ROW, fault="none", target="none", injections=0)
    result = MatrixResult(config, (none, dataclasses.replace(ROW, injections=0)))
    assert not result.passed
    assert format_table(result).endswith(
        "FAILED: predictor_after_cancel (not exercised (0 injections))")
    monkeypatch.setattr(faults_cli, "run_matrix", lambda *a, **k: result)
    assert faults_cli.main(["--faults", "none,predictor_after_cancel", "--no-progress"]) == 1
    assert "not exercised (0 injections)" in capsys.readouterr().out
