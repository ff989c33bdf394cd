"""Risk-label rollouts run in the benchmark's setting: route memory by default, so the
route-trained predictor gets its next node (without it, it never leaves `explore` and every
label of the collection was a stall: 0 of 100 train episodes reached the goal)."""

from __future__ import annotations

from typing import Any

import pytest

import wavego.calibrate.rollout as ro
from wavego.assembly import Setting
from wavego.reasoner import BuiltinReasoner
from wavego.sim.episodes import make_suite


class _Built(Exception):
    pass


def _capture(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    seen: dict[str, Any] = {}

    def runtime(**kwargs: Any) -> None:
        seen.update(kwargs)
        raise _Built

    monkeypatch.setattr(ro, "Runtime", runtime)
    monkeypatch.setattr(ro, "make_predictor", lambda run, world, episode: object())
    return seen


@pytest.mark.parametrize("setting", [Setting.ROUTE, Setting.IMAGE])
def test_the_rollout_gives_the_runtime_the_route_of_its_setting(
        monkeypatch: pytest.MonkeyPatch, setting: Setting) -> None:
    seen = _capture(monkeypatch)
    ep = make_suite("calib", 1, 0)[0]
    with pytest.raises(_Built):
        ro.rollout(ep, ro.RolloutConfig(setting=setting))
    reasoner = seen["reasoner"]
    assert isinstance(reasoner, BuiltinReasoner)
    if setting is Setting.ROUTE:
        assert seen["task_state"].next_node is not None and reasoner.route is not None
    else:
        assert seen["task_state"].next_node is None and reasoner.route is None
    assert ro.RolloutConfig().setting is Setting.ROUTE
