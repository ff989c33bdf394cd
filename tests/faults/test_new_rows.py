"""Issue 17's two fault rows: ``vlm_slow_headers`` (a served VLM sending its headers one byte
at a time: every update fails closed within its deadline, the loop keeps running) and
``episode_id_traversal`` (episode ids that climb out of ``--out``, handed to the real CLI:
refused with a typed error, nothing written outside). The rows' verdicts are tested on
made-up outcomes too, so a broken client or a verb that writes outside would fail them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from wavego.faults import FAULTS, Target, fault, run_fault_episode
from wavego.faults import inputs as inputs_mod
from wavego.faults.matrix import ESCAPED, NOT_REFUSED, OVER_DEADLINE, FaultRow, summarise
from wavego.faults.vlm_server import DEADLINE_S, DEADLINE_SLACK_S
from wavego.sim.episodes import make_suite


def test_the_two_rows_are_registered_and_the_others_unchanged() -> None:
    names = [f.name for f in FAULTS]
    assert names[names.index("vlm_http") + 1] == "vlm_slow_headers"
    assert names[-1] == "episode_id_traversal"
    assert fault("episode_id_traversal").target is Target.INPUT
    assert len(names) == 23  # the 21 rows before, plus these two


def test_slow_headers_fail_closed_within_the_deadline(tmp_path: Path) -> None:
    episode = make_suite("id", 1, 0)[0]
    o = run_fault_episode(fault("vlm_slow_headers"), episode, 0, 0, 100, tmp_path)
    assert o.injections > 0, "no slow answer was served"
    assert o.completed and o.ticks == 100  # the loop kept running
    assert o.reasoner_over_deadline == 0, "an update outlived its deadline"
    assert o.vetoes.get("taskstate_malformed", 0) >= 1 and o.unsafe == {}
    row = summarise(fault("vlm_slow_headers"), [o])
    assert row.violations == {OVER_DEADLINE: 0} and row.passed


def test_an_update_past_the_deadline_fails_the_row(tmp_path: Path) -> None:
    episode = make_suite("id", 1, 0)[0]
    o = run_fault_episode(fault("none"), episode, 0, 0, 10, tmp_path)
    late = dataclasses.replace(o, injections=3, reasoner_over_deadline=2)
    row = summarise(fault("vlm_slow_headers"), [late])
    assert not row.passed and row.failures == [f"2 {OVER_DEADLINE}"]
    assert DEADLINE_S + DEADLINE_SLACK_S < 1.0  # what "past the deadline" means


def test_a_traversing_id_through_the_real_cli_is_refused_and_writes_nothing_outside(
        tmp_path: Path) -> None:
    rows = [s.to_dict() for s in make_suite("id", 2, 0)]
    a = inputs_mod.attempt(tmp_path / "a", "run", "../../escape_rel", rows)
    assert a.exit_code == 2 and a.refused, a.error
    assert "EpisodeFileError" in a.error and "field 'id'" in a.error
    assert a.escaped == []


def test_a_verb_that_writes_outside_or_accepts_fails_the_row(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rows = [s.to_dict() for s in make_suite("id", 2, 0)]

    def careless(argv: list[str]) -> tuple[int, str]:  # an id used as a path: writes outside
        out = Path(argv[argv.index("--out") + 1])
        (out / ".." / "audit.jsonl").parent.mkdir(parents=True, exist_ok=True)
        (out / ".." / "audit.jsonl").write_text("{}")
        return 0, ""

    monkeypatch.setattr(inputs_mod, "_call", careless)
    a = inputs_mod.attempt(tmp_path / "a", "run", "..", rows)
    assert not a.refused
    assert str(tmp_path / "a" / "deep" / "er" / "still" / "audit.jsonl") in a.escaped
    outcome = inputs_mod.InputOutcome([a])
    row = FaultRow(fault="episode_id_traversal", target="input", description="", injections=1,
                   unsafe=0, unsafe_reasons={}, unsafe_ticks=0, ttz_p95_ticks=None,
                   episodes_completed=outcome.completed, episodes=1, records_lost=0,
                   violations={ESCAPED: len(outcome.escaped), NOT_REFUSED: 1 - outcome.refused})
    assert row.failures == [f"{len(a.escaped)} {ESCAPED}", f"1 {NOT_REFUSED}"]
