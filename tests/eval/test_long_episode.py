"""The long multi-goal episode: legs in one scene, run back to back in one world."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np

from wavego.assembly import method_config
from wavego.eval.long_episode import LEG_LENGTH, make_legs, run_long_episode
from wavego.sim.episodes import make_suite


def test_legs_chain_in_one_scene_and_run_in_one_world(tmp_path: Path) -> None:
    base = make_suite("id", 1, 0)[0]
    legs = make_legs(base, 3, np.random.default_rng(0))
    assert len(legs) == 3 and len({(leg.family, leg.scene_seed) for leg in legs}) == 1
    for prev, leg in itertools.pairwise(legs):
        assert leg.start[:2] == prev.goal
        assert LEG_LENGTH[0] - 1e-6 <= leg.l_star <= LEG_LENGTH[1] * 1.5
    short = [dataclasses.replace(leg, timeout_s=2.0) for leg in legs]
    s = run_long_episode(short, method_config("oracle"), tmp_path)
    assert s["goals"] == 3 and len(s["legs"]) == 3
    assert abs(s["duration_s"] - 6.0) < 0.05  # three capped legs, back to back
    assert s["rounds"] == sum(leg["rounds"] for leg in s["legs"]) > 0
    assert s["rate_hz"] == s["rounds"] / s["duration_s"]
    assert all((tmp_path / f"audit-leg{i}.jsonl").is_file() for i in range(3))
