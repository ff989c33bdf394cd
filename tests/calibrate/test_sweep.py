"""The rule that picks each selector's default threshold from the closed-loop sweep."""

from __future__ import annotations

from wavego.calibrate.sweep import SweepRow, choose


def test_the_default_threshold_is_not_bought_by_standing_still() -> None:
    def row(value: float, sr: float, coll: float, path: float) -> SweepRow:
        return SweepRow("risk", value, 10, sr, coll, None, 100.0, path, {})

    still = row(0.002, 0.0, 0.0, 1.2)  # never collides because it never moves
    rows = [still, row(0.05, 0.0, 1.85, 54.0), row(0.5, 0.0, 1.44, 69.4)]
    assert choose(rows, "risk").value == 0.5
    assert choose([*rows, row(0.1, 0.2, 9.0, 30.0)], "risk").value == 0.1  # SR comes first
