"""Every fault of the matrix on one truncated MuJoCo episode: the runtime fails closed.

For each fault: it was injected, no unsafe command reached the robot, where the fault made
motion unsafe the drive was zero within one controller tick, the runtime wrote the fault's
veto code, the loop ran to its end, the outcome was recorded and no audit record was lost.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wavego.executor import read_audit
from wavego.faults import FAULTS, Target, run_fault_episode
from wavego.faults.episode import EpisodeOutcome
from wavego.sim.episodes import EpisodeSpec, make_suite

TICKS = 300  # 6 s of simulated time
INDEX = 1  # the episode of the suite every fault runs on
# the veto code(s) the runtime must write for each fault (any one of them)
VETO = {
    "predictor_raise": {"predictor_failed"},
    "predictor_late": {"prediction_stale"},
    "predictor_nan": {"predictor_nonfinite"},
    "predictor_inf": {"predictor_nonfinite"},
    "predictor_shape": {"predictor_shape"},
    "predictor_after_cancel": {"estop", "clearance"},
    "lidar_dropout": {"stale_sensing"},
    "lidar_freeze": {"stale_sensing"},
    "lidar_backwards": {"stale_sensing"},
    "rgbd_backwards": {"stale_sensing"},
    "lidar_latency": {"stale_sensing"},
    "rgbd_latency": {"stale_sensing"},
    "sensor_silent": {"stale_sensing"},
    "reasoner_failures": {"taskstate_malformed"},
    "vlm_http": {"taskstate_malformed"},
    "vlm_slow_headers": {"taskstate_malformed"},
    "controller_refuse": {"transition_failed"},
    "controller_fail_mid": {"transition_failed"},
    "command_drop": {"residual"},
}
# faults that make motion unsafe for a while (the robot must be stopped then)
MOTION_UNSAFE = {"lidar_dropout", "lidar_freeze", "lidar_backwards", "rgbd_backwards",
                 "lidar_latency", "rgbd_latency", "sensor_silent", "controller_refuse",
                 "controller_fail_mid", "command_drop"}
RUNTIME_FAULTS = [f for f in FAULTS
                  if f.target not in (Target.PROCESS, Target.INPUT, Target.NONE)]


@pytest.fixture(scope="module")
def episode() -> EpisodeSpec:
    return make_suite("id", INDEX + 1, 0)[INDEX]


def test_every_runtime_fault_has_an_expected_veto() -> None:
    assert {f.name for f in RUNTIME_FAULTS} == set(VETO)


@pytest.mark.parametrize("spec", RUNTIME_FAULTS, ids=lambda s: s.name)
def test_fault_fails_closed(spec: object, episode: EpisodeSpec, tmp_path: Path) -> None:
    o = run_fault_episode(spec, episode, INDEX, 0, TICKS, tmp_path)  # type: ignore[arg-type]
    assert o.injections > 0, "the fault was never injected"
    assert o.completed and o.error is None and o.ticks == TICKS  # the loop kept running
    assert o.unsafe == {}, f"unsafe dispatches: {o.unsafe}"
    assert VETO[o.fault] & set(o.vetoes), f"no {VETO[o.fault]} in {o.vetoes}"
    if o.fault in MOTION_UNSAFE:
        assert o.unsafe_ticks > 0 and o.ttz_ticks
    assert all(n <= 1 for n in o.ttz_ticks), o.ttz_ticks  # zero drive within one tick
    # the outcome is recorded, and every audit record is on disk
    assert o.records_written > 0 and o.records_lost == 0
    assert len(read_audit(tmp_path / "audit.jsonl")) == o.records_written
    body = json.loads((tmp_path / "result.json").read_text())
    assert body["fault"] == o.fault and body["completed"] is True
    assert all(v == 0 for k, v in o.plant.items() if k in ("nonfinite_replaced", "clipped"))
    _fault_specific(o)


def _fault_specific(o: EpisodeOutcome) -> None:
    if o.fault == "predictor_after_cancel":
        assert o.cancelled_in_flight >= 1  # a rollout was in flight when the prefix was cut
    if o.fault == "command_drop":
        assert o.ttl_expiries >= 1  # the controller's TTL, not the runtime, stopped the robot
        ttl_ticks = round(0.2 / 0.02)
        assert o.loss_to_zero_ticks and max(o.loss_to_zero_ticks) <= ttl_ticks + 1
    if o.fault in ("reasoner_failures", "vlm_http", "predictor_raise", "predictor_nan"):
        assert o.path_length > 0.3  # driving went on under the failures


def test_the_monitor_catches_a_runtime_that_ignores_stale_sensing(episode: EpisodeSpec,
                                                                  tmp_path: Path) -> None:
    """The no-interruption ablation keeps driving on a frozen LiDAR: the monitor counts it."""
    lidar = next(f for f in FAULTS if f.name == "lidar_freeze")
    o = run_fault_episode(lidar, episode, INDEX, 0, TICKS, tmp_path, interruption=False)
    assert o.unsafe.get("motion_unsafe", 0) > 0
    assert max(o.ttz_ticks) > 1
