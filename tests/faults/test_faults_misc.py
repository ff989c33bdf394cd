"""Reasoner failure kinds, determinism of faulted runs, the out-of-order stamp check, the
fault specs and the `wavego faults` command."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from wavego.cli.main import main as cli_main
from wavego.errors import ConfigError
from wavego.executor import (
    CheckInput,
    ClearanceChecker,
    ClearanceConfig,
    RuntimeChecks,
    read_audit,
)
from wavego.executor.config import FreshnessConfig, ResidualConfig
from wavego.faults import FAILURES, FaultConfig, FaultSpec, fault, run_fault_episode
from wavego.faults.vlm_server import SERVER_FAULTS
from wavego.reasoner import initial_task_state
from wavego.robot_spec import DEFAULT_ROBOT, Mode
from wavego.sim.episodes import EpisodeSpec, make_suite
from wavego.types import Observation, Prediction, Proprio, VetoCode


@pytest.fixture(scope="module")
def episode() -> EpisodeSpec:
    return make_suite("id", 1, 0)[0]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_every_reasoner_failure_kind_is_refused_and_recorded(episode: EpisodeSpec,
                                                             tmp_path: Path) -> None:
    spec = dataclasses.replace(fault("reasoner_failures"), rate=1.0, start_s=0.0)
    o = run_fault_episode(spec, episode, 0, 0, 300, tmp_path)
    assert o.completed and o.unsafe == {} and o.injections >= len(FAILURES)
    notes = [r.note for r in read_audit(tmp_path / "audit.jsonl")
             if r.veto is VetoCode.TASKSTATE_MALFORMED]
    for kind in FAILURES[:-2]:  # every VLM failure kind, named in its note
        assert any(f"[vlm {kind}," in n for n in notes), kind
    assert any("reasoner raised" in n for n in notes)
    assert any(n.startswith("progress=1.5") for n in notes)
    assert o.path_length > 0.3  # the robot kept driving on the last valid task state


def test_the_vlm_client_over_http_meets_every_server_failure(episode: EpisodeSpec,
                                                             tmp_path: Path) -> None:
    spec = dataclasses.replace(fault("vlm_http"), rate=1.0)
    o = run_fault_episode(spec, episode, 0, 0, 300, tmp_path)
    assert o.completed and o.unsafe == {} and o.injections >= len(SERVER_FAULTS)
    kinds = {n.split("[vlm ")[1].split(",")[0] for n in (
        r.note for r in read_audit(tmp_path / "audit.jsonl")
        if r.veto is VetoCode.TASKSTATE_MALFORMED)}
    assert kinds == {"http", "malformed", "truncated", "refused", "schema", "dependency",
                     "timeout", "connection", "too_large", "protocol"}
    assert o.path_length > 0.3


@pytest.mark.parametrize("name", ["lidar_dropout", "predictor_nan", "command_drop"])
def test_same_seed_gives_byte_identical_audit_logs(name: str, episode: EpisodeSpec,
                                                   tmp_path: Path) -> None:
    a = run_fault_episode(fault(name), episode, 0, 3, 300, tmp_path / "a")
    run_fault_episode(fault(name), episode, 0, 3, 300, tmp_path / "b")
    run_fault_episode(fault(name), episode, 0, 4, 300, tmp_path / "c")
    assert a.injections > 0
    assert _sha(tmp_path / "a" / "audit.jsonl") == _sha(tmp_path / "b" / "audit.jsonl")
    assert _sha(tmp_path / "a" / "result.json") == _sha(tmp_path / "b" / "result.json")
    assert _sha(tmp_path / "a" / "audit.jsonl") != _sha(tmp_path / "c" / "audit.jsonl")


def _obs(t: float, lidar_stamp: float) -> Observation:
    prop = Proprio(vx=0.3, vy=0.0, wz=0.0, body_height=0.33, roll=0.0, pitch=0.0,
                   mode=Mode.WALK, stamp=t)
    return Observation(t=t, rgb=np.zeros((4, 4, 3), np.uint8),
                       depth=np.full((4, 4), 9.0, np.float32), rgbd_stamp=t - 0.05,
                       lidar=np.full(16, 8.0, np.float32), lidar_stamp=lidar_stamp,
                       lidar_max_range=8.0, proprio=prop)


def test_a_capture_stamp_going_back_is_stale_sensing() -> None:
    """Regression: an out-of-order LiDAR stamp, young enough by age, used to pass."""
    clearance = ClearanceChecker(DEFAULT_ROBOT, ClearanceConfig(depth=None))
    checks = RuntimeChecks(clearance, FreshnessConfig(), ResidualConfig())
    task = initial_task_state(None)
    h = 16
    pred = Prediction(latent=np.zeros((h, 2), np.float32), action=np.tile([0.3, 0, 0], (h, 1)),
                      posture=np.full(h, 0.33), mode=(Mode.WALK,) * h,
                      action_entropy=np.zeros(h), disagreement=np.zeros(h), stamp=0.0,
                      assumed_mode=Mode.WALK, assumed_task=task)
    inp = CheckInput(drive=(0.3, 0.0, 0.0), previous=(0.3, 0.0, 0.0), hold_left=0.1,
                     held_for=0.0, offset=0, prediction=pred)
    first = _obs(1.00, 0.98)
    checks.observe(first)
    assert checks.run(first, inp, task)[0] is VetoCode.OK
    back = _obs(1.02, 0.94)  # age 0.08 s: fresh by age, but older than the last scan
    checks.observe(back)
    assert checks.run(back, inp, task)[0] is VetoCode.STALE_SENSING
    again = _obs(1.04, 1.02)
    checks.observe(again)
    assert checks.run(again, inp, task)[0] is VetoCode.OK


def test_fault_specs_are_validated() -> None:
    with pytest.raises(ConfigError, match="effect"):
        FaultSpec("x", "sensor", "raise")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="rate"):
        FaultSpec("x", "predictor", "nan", rate=2.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="sensor"):
        FaultSpec("x", "sensor", "freeze", sensor="sonar")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="fault"):
        FaultConfig(faults=("no_such_fault",))
    with pytest.raises(ConfigError, match="episodes"):
        FaultConfig(episodes=0)
    with pytest.raises(ConfigError, match="magnitude"):
        FaultSpec("x", "predictor", "late", magnitude=float("nan"))  # type: ignore[arg-type]


def test_cli_prints_the_table_and_writes_json(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    # (a LiDAR freeze starts 0.5 windows/s: this episode's 2 s get none, and a row with 0
    # injections fails as not exercised; 40 % of scans dropped gives several)
    rc = cli_main(["faults", "--faults", "none,lidar_dropout", "--episodes", "1", "--ticks",
                   "100", "--out", str(tmp_path), "--no-progress"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "| fault | injections | unsafe dispatches |" in text and "| lidar_dropout |" in text
    body = json.loads((tmp_path / "faults.json").read_text())
    assert [r["fault"] for r in body["rows"]] == ["none", "lidar_dropout"] and body["passed"]
    assert (tmp_path / "faults.md").read_text().strip() in text
    assert (tmp_path / "episodes" / "lidar_dropout" / "0" / "audit.jsonl").exists()
    assert cli_main(["faults", "--faults", "bogus", "--no-progress"]) == 2
