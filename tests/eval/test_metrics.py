"""Each metric against hand-computed cases."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from wavego.errors import InvalidValue
from wavego.eval.metrics import aggregate, command_variation, drive_limits, episode_row


def _row(eid: str, success: bool, spl: float, path: float, coll: int, replans: int,
         lat: list[float] | None = None, cv: float | None = None, **kw: Any) -> dict[str, Any]:
    base = {"episode_id": eid, "success": success, "spl": spl, "path_length": path,
            "collisions": coll, "replans": replans, "latencies": lat or [],
            "cmd_variation": cv, "reaction_events": len(lat or []), "reaction_unanswered": 0,
            "reaction_preempted": 0, "reaction_contact": 0,
            "transitions_dispatched": 0, "transitions_failed": 0, "transitions_rejected": 0,
            "completion_time": 10.0, "deadlock": False, "timed_out": not success,
            "sim_s": 10.0, "selection_rounds": 4}
    base.update(kw)
    return base


def test_spl_sr_and_per_100m_by_hand() -> None:
    # l* = 5: a success on 5 m (1.0), a success with a detour on 10 m (0.5), a failure
    rows = [_row("a", True, 1.0, 5.0, 1, 10), _row("b", True, 0.5, 10.0, 0, 20),
            _row("c", False, 0.0, 5.0, 3, 30)]
    a = aggregate(rows)
    assert a["sr"] == pytest.approx(200 / 3)
    assert a["spl"] == pytest.approx(50.0)  # (1 + 0.5 + 0) / 3
    assert a["coll_100m"] == pytest.approx(100 * 4 / 20)  # failed episode included
    assert a["replans_100m"] == pytest.approx(100 * 60 / 20)
    assert a["selection_rate_hz"] == pytest.approx(12 / 30)


def test_zero_distance_gives_undefined_rates() -> None:
    a = aggregate([_row("a", False, 0.0, 0.0, 0, 5)])
    assert a["coll_100m"] is None and a["replans_100m"] is None


def test_reaction_p95_pools_latencies_and_transitions() -> None:
    lat = [0.01 * i for i in range(1, 21)]  # 0.01 .. 0.20
    rows = [_row("a", True, 1, 1, 0, 1, lat[:10], transitions_dispatched=4,
                 transitions_failed=1, transitions_rejected=2),
            _row("b", True, 1, 1, 0, 1, lat[10:], transitions_dispatched=0)]
    a = aggregate(rows)
    # numpy linear: position 0.95 * 19 = 18.05 -> 0.19 + 0.05 * 0.01
    assert a["reaction_p95"] == pytest.approx(0.1905)
    assert a["transition_failure_rate"] == pytest.approx(0.25)
    assert a["transitions_rejected"] == 2


def test_command_variation_by_hand() -> None:
    lim = (2.0, 1.0, 1.0)
    # held commands sampled at 0.0, 0.1, 0.2, 0.3: vx = 0, 1, 1, 0 (normalised 0, .5, .5, 0)
    times = [0.0, 0.1, 0.3]
    drives = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    v, m = command_variation(times, drives, lim, end=0.35)
    # second differences: .5 - 0 - 0 = ... u2-2u1+u0 = .5-1+0 = -.5 ; u3-2u2+u1 = 0-1+.5 = -.5
    assert m == 4 and v == pytest.approx(0.5)
    # a constant ramp has no second difference
    v2, _ = command_variation([0.0, 0.1, 0.2, 0.3], [[0.2 * i, 0, 0] for i in range(4)], lim, 0.4)
    assert v2 == pytest.approx(0.0, abs=1e-12)
    # channels with a zero limit are left out; fewer than 3 samples: undefined
    assert command_variation([0.0], [[1.0, 5.0, 0.0]], (1.0, 0.0, 1.0), 0.15) == (None, 2)
    with pytest.raises(InvalidValue):
        command_variation([0.1, 0.0], [[0, 0, 0], [0, 0, 0]], lim, 1.0)


def test_drive_limits_are_the_largest_bound_over_modes() -> None:
    lim = drive_limits()
    assert lim[0] == pytest.approx(1.5) and all(v >= 0 for v in lim)


def test_episode_row_reads_result_and_audit(tmp_path: Path) -> None:
    audit = tmp_path / "audit.jsonl"
    recs = [{"t": 0.0, "kind": "drive", "rejected": False, "a_exec": [1.5, 0.0, 0.0]},
            {"t": 0.05, "kind": "drive", "rejected": True, "a_exec": [0.0, 0.0, 1.0]},
            {"t": 0.2, "kind": "stop", "rejected": False, "a_exec": [9.0, 0.0, 0.0]}]
    audit.write_text("".join(json.dumps(r) + "\n" for r in recs))
    result = {"episode_id": "id-0001", "suite": "id", "predictor": "p", "selector": "s",
              "interruption": True, "replans": 7, "sim_s": 0.4,
              "metrics": {"success": True, "spl": 0.8, "path_length": 3.0, "l_star": 2.4,
                          "collisions": 1, "completion_time": 12.0, "timed_out": False,
                          "deadlock": False, "head_strikes": 0, "final_goal_distance": 0.2,
                          "transitions_dispatched": 1, "transitions_failed": 0,
                          "transitions_rejected": 2},
              "runtime": {"predictions_used": 5, "k_selected": {"8": 5}},
              "reactions": [{"latency": 0.04}, {"latency": None},
                            {"latency": 0.0, "preempted": True, "at_contact": False},
                            {"latency": 0.5, "at_contact": True},
                            {"latency": None, "at_contact": True}], "wall_s": 1.0}
    row = episode_row(result, audit, "m")
    # events opened in contact are collisions: counted apart, in no other reaction figure
    assert row["latencies"] == [0.04, 0.0] and row["reaction_unanswered"] == 1
    assert row["reaction_events"] == 3 and row["reaction_preempted"] == 1
    assert row["reaction_contact"] == 2
    # samples 0.0, 0.1 (vx 1.5 -> 1.0 normalised), 0.2, 0.3 (stop -> 0): 1, 1, 0, 0
    assert row["cmd_samples"] == 4
    assert row["cmd_variation"] == pytest.approx(1.0)  # |0-2+1| = 1, |0-0+1| = 1
    assert row["replans"] == 7 and row["selection_rounds"] == 5
