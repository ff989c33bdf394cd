"""Progress toward the next node: the plan's displacement projected on the bearing of c_t's
next node; the runtime hands a task-aware estimator its c_t; an artifact fitted on the earlier
cue list still loads and gives the hazard it gave."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from risk_helpers import TASK, observation, prediction, ring_scan

from wavego.executor.protocols import TaskAwareRisk
from wavego.executor.risk import call_step_risk
from wavego.risk.artifact import (
    CalibratedRiskEstimator,
    RiskArtifact,
    RiskArtifactError,
    load_risk_artifact,
    save_risk_artifact,
)
from wavego.risk.cues import SCALAR_CUES, STEP_CUES, CueConfig, compute_cues
from wavego.risk.labels import FailureConfig
from wavego.risk.model import FEATURES, HazardModel, design
from wavego.robot_spec import Mode
from wavego.types import HORIZON, NodeRef, TaskState

EARLIER = 20  # the features of the artifacts made before the progress cue
P, K = STEP_CUES.index("progress"), SCALAR_CUES.index("node_known")


def _node(dx: float, dy: float) -> NodeRef:
    return NodeRef(index=3, dx=dx, dy=dy, dyaw=0.0, mode=Mode.WHEEL, last=False)


def _cues(node: NodeRef | None, vx: float = 0.5):  # type: ignore[no-untyped-def]
    obs = observation(1.0, ring_scan([]), lidar_age=0.0)
    return compute_cues(obs, prediction(1.0, vx=vx), None, CueConfig(), node=node)


@pytest.mark.parametrize(("dx", "dy", "sign"), [(4.0, 0.0, 1.0), (-3.0, 0.0, -1.0),
                                                 (0.0, 2.0, 0.0)])
def test_progress_is_the_planned_path_along_the_bearing_of_the_next_node(
        dx: float, dy: float, sign: float) -> None:
    c = _cues(_node(dx, dy))
    path = c.step[:, STEP_CUES.index("path")]
    np.testing.assert_allclose(c.step[:, P], sign * path, atol=1e-9)
    assert c.scalar[K] == 1.0
    assert path[-1] == pytest.approx(0.5 * 0.1 * HORIZON)  # 0.5 m/s for 1.6 s


def test_without_a_next_node_progress_is_zero_and_unknown() -> None:
    for node in (None, _node(0.0, 0.0)):  # none, or at the node: no bearing
        c = _cues(node)
        assert not c.step[:, P].any() and c.scalar[K] == 0.0


def test_the_earlier_features_do_not_depend_on_the_new_cues() -> None:
    toward, away, none = _cues(_node(4.0, 0.0)), _cues(_node(-4.0, 0.0)), _cues(None)
    xs = [design(c.step[None], c.scalar[None])[0] for c in (toward, away, none)]
    for x in xs[1:]:
        np.testing.assert_array_equal(x[:, :EARLIER], xs[0][:, :EARLIER])
    un = FEATURES.index("unprogress")
    assert xs[0][:, un].max() < 0.01 and xs[1][:, un].min() == 1.0  # away: no progress
    progress = [FEATURES.index(n) for n in ("progress", "unprogress", "unprogress_late",
                                            "node_known", "progress_first",
                                            "unprogress_first")]
    assert not xs[2][:, progress].any()  # no node: every progress feature 0


def _model(f: int) -> HazardModel:
    rng = np.random.default_rng(0)
    return HazardModel(np.linspace(-4, -2, HORIZON), rng.normal(scale=0.3, size=f),
                       np.zeros(f), np.ones(f), 1.1, -0.2)


def _thresholds() -> dict[str, float]:
    return {"delta": 0.07, "entropy_threshold": 4.5, "uncertainty_threshold": 0.002}


def test_an_artifact_of_the_earlier_cues_loads_and_reads_its_own_columns(
        tmp_path: Path) -> None:
    import json

    old = RiskArtifact(_model(EARLIER), CueConfig(), FailureConfig(), "0" * 64, _thresholds(),
                       features=FEATURES[:EARLIER])
    save_risk_artifact(tmp_path, old)
    body = json.loads((tmp_path / "risk.json").read_text())
    body["step_cues"], body["scalar_cues"] = list(STEP_CUES[:6]), list(SCALAR_CUES[:6])
    from wavego._atomic import sha256_file, write_json

    write_json(tmp_path / "risk.json", body, indent=1)
    write_json(tmp_path / "manifest.json", {"format": body["format"], "files": {
        "risk.json": sha256_file(tmp_path / "risk.json")}}, indent=1)
    art = load_risk_artifact(tmp_path)
    assert art.features == FEATURES[:EARLIER] and art.columns == list(range(EARLIER))
    obs, pred = observation(1.0, ring_scan([(1.5, 0.4, 0.3)])), prediction(1.0)
    task = dataclasses.replace(TASK, next_node=_node(-2.0, 1.0))
    est = CalibratedRiskEstimator(art)
    c = compute_cues(obs, pred, None, art.cues, node=task.next_node)
    # the earlier code's input: a C-ordered (H, 20) array, bit for bit what this code reads
    x = np.ascontiguousarray(design(c.step[None], c.scalar[None])[0][:, :EARLIER])
    np.testing.assert_array_equal(est.step_risk_for(obs, pred, task), art.model.hazard(x))


def test_a_feature_list_out_of_order_or_unknown_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RiskArtifactError, match="features"):
        RiskArtifact(_model(2), CueConfig(), FailureConfig(), "0" * 64, _thresholds(),
                     features=(FEATURES[1], FEATURES[0]))
    with pytest.raises(RiskArtifactError, match="features"):
        RiskArtifact(_model(3), CueConfig(), FailureConfig(), "0" * 64, _thresholds(),
                     features=FEATURES[:2])  # 3 weights, 2 names


class _Seen:
    """A task-aware estimator that remembers what the runtime handed it."""

    def __init__(self) -> None:
        self.tasks: list[TaskState] = []

    def step_risk(self, observation: object, prediction: object) -> np.ndarray:
        raise AssertionError("a task-aware estimator is called with c_t")

    def step_risk_for(self, observation: object, prediction: object,
                      task_state: TaskState) -> np.ndarray:
        self.tasks.append(task_state)
        return np.zeros(HORIZON)


class _Plain:
    def step_risk(self, observation: object, prediction: object) -> np.ndarray:
        return np.full(HORIZON, 0.01)


def test_the_runtime_hands_a_task_aware_estimator_its_task_state() -> None:
    obs, pred = observation(1.0, ring_scan([])), prediction(1.0)
    task = dataclasses.replace(TASK, next_node=_node(2.0, 0.0))
    seen = _Seen()
    assert isinstance(seen, TaskAwareRisk) and not isinstance(_Plain(), TaskAwareRisk)
    out = call_step_risk(seen, obs, pred, task)  # type: ignore[arg-type]
    assert not isinstance(out, Exception) and seen.tasks == [task]
    plain = call_step_risk(_Plain(), obs, pred, task)  # type: ignore[arg-type]
    assert not isinstance(plain, Exception) and plain[0] == 0.01
