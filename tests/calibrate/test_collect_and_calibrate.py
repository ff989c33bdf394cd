"""Risk collections are crash-safe and resumable; `calibrate` runs end to end on them.

The rollout itself (MuJoCo + the learned predictor, seconds per episode) is replaced by a
synthetic one here; `wavego risk collect` runs the real one (scripts/make_risk.sh)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import wavego.calibrate.collect as rc
from wavego.calibrate.pipeline import CalibrateConfig, calibrate
from wavego.calibrate.rollout import EpisodeRecords, RolloutConfig
from wavego.errors import ConfigError
from wavego.predictor.shards import ShardError
from wavego.risk.artifact import load_risk_artifact
from wavego.risk.cues import SCALAR_CUES, STEP_CUES
from wavego.types import HORIZON


def _fake_rollout(spec: SimpleNamespace, cfg: RolloutConfig) -> EpisodeRecords:
    """Records whose failures follow the proximity cue (gap) with a known hazard."""
    del cfg
    rng = np.random.default_rng(spec.seed)
    r = 40
    step = np.abs(rng.normal(size=(r, HORIZON, len(STEP_CUES)))).astype(np.float32)
    gap = rng.uniform(-0.1, 1.5, size=(r, 1)) - 0.05 * np.arange(HORIZON)[None, :]
    step[..., STEP_CUES.index("gap")] = gap
    scalar = np.abs(rng.normal(size=(r, len(SCALAR_CUES)))).astype(np.float32)
    hazard = 1 / (1 + np.exp(-(-3.0 + 4.0 * np.exp(-np.maximum(gap, 0) / 0.25))))
    causes = (rng.random((r, HORIZON)) < hazard).astype(np.uint8)
    return EpisodeRecords(np.arange(r, dtype=np.int64) * 10, np.arange(r) * 0.2, step, scalar,
                          np.ones(r, np.uint8), causes, np.ones((r, HORIZON), np.uint8),
                          bool(spec.seed % 2), 0, 400, r)


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []

    def suite(split: str, n: int, seed: int) -> list[SimpleNamespace]:
        base = {"train": 0, "calib": 1000}.get(split, 2000) + seed
        return [SimpleNamespace(id=f"{split}-{i:04d}", seed=base + i) for i in range(n)]

    def rollout(spec: SimpleNamespace, cfg: RolloutConfig) -> EpisodeRecords:
        calls.append(spec.seed)
        return _fake_rollout(spec, cfg)

    monkeypatch.setattr(rc, "make_suite", suite)
    monkeypatch.setattr(rc, "rollout", rollout)
    return calls


def _cfg(split: str = "train", episodes: int = 6) -> rc.RiskCollectConfig:
    return rc.RiskCollectConfig(split=split, episodes=episodes, episodes_per_shard=2)


def test_collect_resumes_and_rebuilds_a_corrupted_shard(tmp_path: Path, fake: list[int]) -> None:
    out = tmp_path / "train"
    first = rc.collect(out, _cfg(), progress=False)
    assert first["complete"] and first["episodes"] == 6 and len(fake) == 6
    data = rc.load_collection(out)
    assert data["step"].shape == (240, HORIZON, len(STEP_CUES))
    shard = out / "shard-00001.safetensors"
    shard.write_bytes(shard.read_bytes()[:-7] + b"garbage")  # a damaged file
    (out / ".shard-00002.safetensors.x.tmp").write_bytes(b"half")  # an interrupted write
    fake.clear()
    again = rc.collect(out, _cfg(), progress=False)
    assert fake == [2, 3] and again["removed_temp_files"]  # only the damaged shard redone
    np.testing.assert_array_equal(rc.load_collection(out)["step"], data["step"])


def test_a_folder_of_another_config_is_refused(tmp_path: Path, fake: list[int]) -> None:
    rc.collect(tmp_path, _cfg(episodes=2), progress=False)
    with pytest.raises(ConfigError, match="another config"):
        rc.collect(tmp_path, _cfg("calib", 2), progress=False)


def test_a_changed_shard_fails_the_load(tmp_path: Path, fake: list[int]) -> None:
    rc.collect(tmp_path, _cfg(episodes=2), progress=False)
    p = tmp_path / "shard-00000.safetensors"
    raw = bytearray(p.read_bytes())
    raw[-1] ^= 0xFF
    p.write_bytes(bytes(raw))
    with pytest.raises(ShardError, match="sha256"):
        rc.load_collection(tmp_path)


def test_calibrate_writes_the_artifact_report_and_figures(tmp_path: Path,
                                                          fake: list[int]) -> None:
    rc.collect(tmp_path / "train", _cfg(episodes=6), progress=False)
    rc.collect(tmp_path / "calib", _cfg("calib", 6), progress=False)
    rc.collect(tmp_path / "id", _cfg("id", 2), progress=False)
    out = calibrate(CalibrateConfig(tmp_path / "train", tmp_path / "calib", tmp_path / "art",
                                    (tmp_path / "id",), sweep_episodes=0), progress=False)
    art = load_risk_artifact(out)
    report = (out / "calibration.md").read_text()
    assert "sustained lack of goal progress" in report and "observed on id" in report
    # the shipped calibration is the banded one; the report states ECE and AUC per collection
    assert art.info["calibration"] == "banded" and art.model.calib_offsets is not None
    assert "| banded / id |" in report and "ECE, Brier, AUC" in report
    assert "banded / calib-held: ECE " in report and "banded / id: ECE " in report
    assert "a perfectly calibrated model: <= " in report
    for k in (4, 8, 16):
        assert (out / f"reliability_k{k}.png").stat().st_size > 1000
        assert art.info["prefix_ece"][str(k)] < 0.15  # a learnable hazard (120 held-out records)


def test_delta_and_theta_sweeps_run_on_their_own_episode_counts(
        tmp_path: Path, fake: list[int], monkeypatch: pytest.MonkeyPatch) -> None:
    import wavego.calibrate.pipeline as pl
    from wavego.calibrate.sweep import SweepRow

    calls: list[tuple[tuple[str, ...], list[str]]] = []

    def fake_sweep(base: object, grid: dict[str, list[float]], episodes: list[object],
                   out: Path, workers: int = 1, progress: bool = True) -> list[SweepRow]:
        ids = [e.id for e in episodes]  # type: ignore[attr-defined]
        calls.append((tuple(grid), ids))
        return [SweepRow(sel, float(v), len(ids), 0.5, 1.0, 10.0, 5.0, 10.0, {})
                for sel, vs in grid.items() for v in vs]

    monkeypatch.setattr(pl, "run_sweep", fake_sweep)
    rc.collect(tmp_path / "train", _cfg(episodes=6), progress=False)
    rc.collect(tmp_path / "calib", _cfg("calib", 6), progress=False)
    out = calibrate(CalibrateConfig(tmp_path / "train", tmp_path / "calib", tmp_path / "art",
                                    sweep_episodes=5, theta_sweep_episodes=2), progress=False)
    assert [c[0] for c in calls] == [("risk",), ("entropy", "uncertainty")]
    assert len(calls[0][1]) == 5 and calls[1][1] == calls[0][1][:2]  # θ: the first 2 of δ's
    assert "δ: 5 episodes a value, θ: 2" in (out / "calibration.md").read_text()
    calls.clear()
    calibrate(CalibrateConfig(tmp_path / "train", tmp_path / "calib", tmp_path / "art2",
                              sweep_episodes=3), progress=False)
    assert [c[0] for c in calls] == [("risk", "entropy", "uncertainty")]  # one sweep, as before
    with pytest.raises(ConfigError, match="theta_sweep_episodes"):
        CalibrateConfig(tmp_path, tmp_path, tmp_path, theta_sweep_episodes=0)
