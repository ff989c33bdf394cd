"""The risk artifact: the calibrated hazard model as JSON plus a manifest with its sha256.

    art = load_risk_artifact("checkpoints/risk")      # hash-checked, validated
    est = CalibratedRiskEstimator(art)                 # the executor's RiskEstimator

A folder holds ``risk.json`` (model, feature names, cue and failure configs, the predictor it
was calibrated for, the thresholds chosen on ``calib``, the report's headline figures) and
``manifest.json`` (format and the sha256 of ``risk.json``). Loading checks the hash and every
field; a tampered, truncated or foreign file raises `RiskArtifactError` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wavego import _json, paths
from wavego._atomic import sha256_file, write_json
from wavego.errors import InvalidValue
from wavego.risk.cues import SCALAR_CUES, STEP_CUES, CueConfig, CueTracker
from wavego.risk.labels import FailureConfig
from wavego.risk.model import FEATURES, HazardModel, design
from wavego.types import F64, HORIZON, Observation, Prediction, TaskState

FORMAT = "wavego-risk/1"
MODEL_FILE, MANIFEST = "risk.json", "manifest.json"
DEFAULT_RISK_ARTIFACT = paths.RISK


class RiskArtifactError(InvalidValue):
    """A risk artifact is missing, tampered with or malformed."""


@dataclass(frozen=True, eq=False)
class RiskArtifact:
    model: HazardModel
    cues: CueConfig
    failure: FailureConfig
    predictor_id: str  # sha256 of the predictor checkpoint's manifest.json
    thresholds: dict[str, float]  # delta, entropy_threshold, uncertainty_threshold
    info: dict[str, Any] = field(default_factory=dict)  # report figures, provenance
    # the features the model was fitted on, in `FEATURES` order: all of them for a fit made
    # by this code, the earlier list for an artifact made before cues were added
    features: tuple[str, ...] = FEATURES

    def __post_init__(self) -> None:
        if list(self.features) != [f for f in FEATURES if f in self.features] or (
                len(self.features) != self.model.weights.shape[0]):
            raise RiskArtifactError("features", list(self.features),
                                    f"must be {self.model.weights.shape[0]} names of "
                                    f"{list(FEATURES)}, in that order")

    @property
    def columns(self) -> list[int]:
        """The columns of `design`'s output the model reads."""
        return [FEATURES.index(f) for f in self.features]


def save_risk_artifact(folder: str | Path, art: RiskArtifact) -> Path:
    """Write ``risk.json`` then ``manifest.json`` (each atomically)."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    m = art.model
    body = {"format": FORMAT, "features": list(art.features), "step_cues": list(STEP_CUES),
            "scalar_cues": list(SCALAR_CUES), "horizon": HORIZON,
            "model": {"base": m.base.tolist(), "weights": m.weights.tolist(),
                      "mean": m.mean.tolist(), "std": m.std.tolist(),
                      "calib_a": m.calib_a, "calib_b": m.calib_b,
                      **({} if m.calib_offsets is None else
                         {"calib_offsets": m.calib_offsets.tolist()})},
            "cues": art.cues.__dict__, "failure": art.failure.to_dict(),
            "predictor_id": art.predictor_id, "thresholds": art.thresholds, "info": art.info}
    write_json(out / MODEL_FILE, body, indent=1, allow_nan=False)
    write_json(out / MANIFEST, {"format": FORMAT,
                                "files": {MODEL_FILE: sha256_file(out / MODEL_FILE)}}, indent=1)
    return out


def _vector(body: dict[str, Any], name: str, n: int) -> F64:
    raw = body.get(name)
    try:
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise RiskArtifactError(f"model.{name}", raw, "not a list of numbers") from None
    if arr.shape != (n,) or not bool(np.isfinite(arr).all()):
        raise RiskArtifactError(f"model.{name}", arr.shape, f"must be {n} finite numbers")
    return arr


def _number(body: dict[str, Any], name: str) -> float:
    v = body.get(name)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise RiskArtifactError(name, v, "must be a finite number")
    return float(v)


def load_risk_artifact(folder: str | Path) -> RiskArtifact:
    """The artifact in ``folder`` after checking its hash and fields (a default name,
    `wavego.paths.DEFAULTS`, is opened under the project home)."""
    p = paths.locate(folder)
    try:
        manifest = _json.loads((p / MANIFEST).read_bytes())
        expected = manifest["files"][MODEL_FILE]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RiskArtifactError("manifest", str(p / MANIFEST), f"unreadable: {exc}") from exc
    path = p / MODEL_FILE
    if not path.is_file() or sha256_file(path) != expected:
        raise RiskArtifactError(MODEL_FILE, str(path), "missing or sha256 differs from the "
                                "manifest: refusing a changed artifact")
    try:
        body = _json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise RiskArtifactError(MODEL_FILE, str(path), f"not JSON: {exc}") from exc
    if not isinstance(body, dict) or body.get("format") != FORMAT:
        raise RiskArtifactError("format", body.get("format") if isinstance(body, dict) else
                                type(body).__name__, f"must be {FORMAT}")
    if body.get("horizon") != HORIZON:
        raise RiskArtifactError("horizon", body.get("horizon"), f"this code expects {HORIZON}")
    # cues and features are only ever appended: an artifact of an earlier list is read on
    # the columns it names, whose values this code computes as that code did
    for name, known in (("step_cues", STEP_CUES), ("scalar_cues", SCALAR_CUES)):
        got = body.get(name)
        if not isinstance(got, list) or not got or list(known[: len(got)]) != got:
            raise RiskArtifactError(name, got, f"must be a leading part of {list(known)}")
    feats = body.get("features")  # their order and count: `RiskArtifact` checks them
    if not isinstance(feats, list) or not feats or not all(isinstance(x, str) for x in feats):
        raise RiskArtifactError("features", feats, f"must be names of {list(FEATURES)}")
    mb = body.get("model")
    if not isinstance(mb, dict):
        raise RiskArtifactError("model", mb, "must be an object")
    f = len(feats)
    # calib_offsets: the banded calibration's shifts (absent in an artifact of the plain one)
    offsets = _vector(mb, "calib_offsets", HORIZON) if "calib_offsets" in mb else None
    model = HazardModel(_vector(mb, "base", HORIZON), _vector(mb, "weights", f),
                        _vector(mb, "mean", f), _vector(mb, "std", f),
                        _number(mb, "calib_a"), _number(mb, "calib_b"), offsets)
    if bool((model.std <= 0).any()):
        raise RiskArtifactError("model.std", model.std.tolist(), "must be positive")
    thresholds = body.get("thresholds")
    if not isinstance(thresholds, dict):
        raise RiskArtifactError("thresholds", thresholds, "must be an object")
    th = {k: _number(thresholds, k) for k in ("delta", "entropy_threshold",
                                                "uncertainty_threshold")}
    if not 0 <= th["delta"] <= 1:
        raise RiskArtifactError("thresholds.delta", th["delta"], "must lie in [0, 1]")
    try:
        cues = CueConfig(**body["cues"])
        failure = FailureConfig.from_dict(body["failure"])
    except (KeyError, TypeError, InvalidValue) as exc:
        raise RiskArtifactError("cues/failure", str(exc)[:80], "malformed config") from exc
    pid = body.get("predictor_id")
    if not isinstance(pid, str) or len(pid) != 64:
        raise RiskArtifactError("predictor_id", pid, "must be a sha256 hex string")
    info = body.get("info", {})
    return RiskArtifact(model, cues, failure, pid, th, info if isinstance(info, dict) else {},
                        tuple(feats))


class CalibratedRiskEstimator:
    """r̂_{t+j} from the calibrated hazard model (the executor's `RiskEstimator`).

    Stateful over one episode: it keeps the previous call's LiDAR scan for the dynamic-scene
    cue, so make one per episode."""

    name = "calibrated"

    def __init__(self, artifact: RiskArtifact) -> None:
        self.artifact = artifact
        self._tracker = CueTracker(artifact.cues)
        self._columns = artifact.columns

    def step_risk(self, observation: Observation, prediction: Prediction) -> F64:
        """Without c_t: as in the image-goal setting (no next node)."""
        return self.step_risk_for(observation, prediction, None)

    def step_risk_for(self, observation: Observation, prediction: Prediction,
                      task_state: TaskState | None) -> F64:
        """`TaskAwareRisk`: the runtime's c_t gives the progress cue its next node."""
        node = task_state.next_node if task_state is not None else None
        cues = self._tracker(observation, prediction, node)
        # C order, as `design` returns it: the hazard's matmul then sums in the same order
        # (a column-gathered array is strided, and its products round differently)
        x = np.ascontiguousarray(design(cues.step[None], cues.scalar[None])[0][:, self._columns])
        out: F64 = self.artifact.model.hazard(x)
        return out
