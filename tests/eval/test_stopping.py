"""The stopping probes: settling grows with speed; interruption removes the prefix wait."""

from __future__ import annotations

from wavego.eval.stopping import (
    cancellation_probe,
    monotone_in_speed,
    settling_trial,
    summarize_cancellation,
)


def test_settling_is_longer_from_a_higher_speed() -> None:
    slow = settling_trial(0.4, drive_s=1.5, observe_s=2.5)
    fast = settling_trial(1.4, drive_s=1.5, observe_s=2.5)
    assert slow.settling_s is not None and fast.settling_s is not None
    assert fast.speed_at_zero > slow.speed_at_zero
    assert fast.settling_s > slow.settling_s
    assert monotone_in_speed([slow, fast])
    assert fast.trace[-1][1] < 0.05


def test_interruption_cancels_at_once_and_waiting_runs_the_prefix_out() -> None:
    on = cancellation_probe(16, True, 0.0)
    off = cancellation_probe(16, False, 0.0)
    assert on.preempted or (on.delay_s is not None and on.delay_s <= 0.02 + 1e-9)
    assert off.delay_s is not None and off.delay_s > 0.3
    rows = summarize_cancellation([on, off])
    assert [r["interruption"] for r in rows] == [True, False]
    assert rows[0]["mean_s"] < rows[1]["mean_s"]
