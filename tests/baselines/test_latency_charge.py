"""A planner's compute is charged from its benchmark (`latency.json`), the same in every run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wavego.baselines.factory import load_predictor
from wavego.baselines.latency import (
    LATENCY_FILE,
    ChargedPredictor,
    LatencyCharge,
    load_charge,
)
from wavego.errors import InvalidValue
from wavego.executor.protocols import call_latency
from wavego.predictor.synthetic import synthetic_context


def _charge(seconds: float = 0.3) -> LatencyCharge:
    return LatencyCharge(seconds=seconds, calls=20, threads=1, statistic="median thread CPU",
                         machine="test", load_avg=0.5, command="python bench")


def test_the_charge_round_trips_and_a_missing_file_is_none(tmp_path: Path) -> None:
    assert load_charge(tmp_path) is None
    _charge().write(tmp_path)
    assert load_charge(tmp_path) == _charge()


@pytest.mark.parametrize(("edit", "field"), [
    ({"seconds": 0.0}, "seconds"), ({"seconds": 1e9}, "seconds"),
    ({"seconds": "0.3"}, "seconds"), ({"calls": 0}, "calls"), ({"threads": True}, "threads"),
    ({"machine": 3}, "machine"), ({"load_avg": -1.0}, "load_avg"),
    ({"format": "other"}, "format")])
def test_a_bad_charge_file_names_the_field(tmp_path: Path, edit: dict[str, object],
                                           field: str) -> None:
    path = _charge().write(tmp_path)
    raw = json.loads(path.read_text())
    raw.update(edit)
    path.write_text(json.dumps(raw))
    with pytest.raises(InvalidValue) as info:
        load_charge(tmp_path)
    assert info.value.field == field


def test_a_missing_key_and_broken_json_are_named(tmp_path: Path) -> None:
    path = _charge().write(tmp_path)
    raw = json.loads(path.read_text())
    del raw["calls"]
    path.write_text(json.dumps(raw))
    with pytest.raises(InvalidValue) as info:
        load_charge(tmp_path)
    assert info.value.field == "calls"
    path.write_text("{")
    with pytest.raises(InvalidValue) as info:
        load_charge(tmp_path)
    assert info.value.field == LATENCY_FILE


def test_every_call_is_charged_the_benchmark_not_its_wall_time(
        tiny_ckpts: dict[str, Path]) -> None:
    inner = load_predictor(str(tiny_ckpts["nwm_cem"]), "nwm_cem")
    ctx = synthetic_context(np.random.default_rng(0), 2, 1)
    slow = ChargedPredictor(inner, _charge(0.3), floor=0.12)
    assert slow.simulated_latency is None and call_latency(slow, 0.12) == 0.12
    for _ in range(2):
        slow.predict(ctx)
        assert slow.simulated_latency == 0.3 and call_latency(slow, 0.12) == 0.3
    fast = ChargedPredictor(inner, _charge(0.01), floor=0.12)  # the floor every method gets
    fast.predict(ctx)
    assert fast.simulated_latency == 0.12 and fast.calls == 1


def test_the_runner_charges_the_shipped_benchmark(tmp_path: Path,
                                                  tiny_ckpts: dict[str, Path]) -> None:
    import shutil

    from wavego.assembly.build import _baseline_predictor
    from wavego.assembly.config import RunConfig
    from wavego.sim.episodes import make_suite

    folder = Path(shutil.copytree(tiny_ckpts["nwm_cem"], tmp_path / "nwm_cem"))
    episode = make_suite("id", 1, 0)[0]  # the image setting: no teach run needed
    with pytest.warns(UserWarning, match=LATENCY_FILE):
        measured = _baseline_predictor(RunConfig(predictor="nwm_cem", checkpoint=str(folder),
                                                 goal_head=None, setting="image"), episode)
    assert type(measured).__name__ == "MeasuredPredictor"
    _charge(0.25).write(folder)
    charged = _baseline_predictor(RunConfig(predictor="nwm_cem", checkpoint=str(folder),
                                            goal_head=None, setting="image"), episode)
    assert isinstance(charged, ChargedPredictor) and charged.charge.seconds == 0.25
