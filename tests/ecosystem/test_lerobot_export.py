"""`wavego export lerobot`: collected episodes as a LeRobotDataset v3 that round-trips.

`lerobot` itself does not install beside torch 2.13 (0.4.4 pins torch 2.10), so the export
is read back the way LeRobot reads it — the v3 layout of its `datasets/utils.py` and
`dataset_metadata.py` — with pyarrow (parquet tables) and av (the mp4 files).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wavego.cli.main import main
from wavego.predictor.shards import read_index, read_shard

av = pytest.importorskip("av")
pq = pytest.importorskip("pyarrow.parquet")

VIDEO_KEYS = ("observation.images.rgb", "observation.images.goal")
DEFAULT = ("timestamp", "frame_index", "episode_index", "index", "task_index")


@pytest.fixture(scope="module")
def export(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """3 expert episodes and 1 on-policy episode, collected for real, exported together."""
    tmp = tmp_path_factory.mktemp("lerobot")
    expert, policy, out = tmp / "expert", tmp / "policy", tmp / "lerobot"
    common = ["--split", "train", "--workers", "1", "--setting", "image", "--no-progress"]
    assert main(["collect", *common, "--episodes", "3", "--max-steps", "40",
                 "--out", str(expert)]) == 0
    assert main(["collect", *common, "--episodes", "1", "--max-steps", "30", "--seed", "1",
                 "--policy", "checkpoints/predictor", "--out", str(policy)]) == 0
    assert main(["export", "lerobot", "--data", str(expert), "--data", str(policy),
                 "--out", str(out)]) == 0
    return {"expert": expert, "policy": policy, "out": out}


def _shards(folder: Path) -> list[dict[str, np.ndarray]]:
    return [read_shard(folder / e.file, e.sha256) for e in read_index(folder)[1]]


def _source_frames(paths: dict[str, Path]) -> dict[str, np.ndarray]:
    """Frame rows t = 0 .. T-1 and step rows of every episode, straight from the shards."""
    out: dict[str, list[np.ndarray]] = {}
    for folder in (paths["expert"], paths["policy"]):
        for ts in _shards(folder):
            fo, so = ts["episode.frame_offset"], ts["episode.step_offset"]
            for e in range(len(fo) - 1):
                n = int(so[e + 1] - so[e])
                fr, st = slice(int(fo[e]), int(fo[e]) + n), slice(int(so[e]), int(so[e + 1]))
                for key in ("frame.rgb", "frame.depth", "frame.lidar", "frame.proprio",
                            "frame.mode"):
                    out.setdefault(key, []).append(ts[key][fr])
                for key in ("step.label_action", "step.exec_action", "step.label_mode",
                            "step.label_done", "step.task_state"):
                    out.setdefault(key, []).append(ts[key][st])
                out.setdefault("goal", []).append(np.repeat(ts["episode.goal_rgb"][e:e + 1], n, 0))
    return {k: np.concatenate(v) for k, v in out.items()}


def _column(table: Any, key: str) -> np.ndarray:
    return np.array(table.column(key).to_pylist())


def _decode(path: Path) -> np.ndarray:
    with av.open(str(path)) as box:
        return np.stack([f.to_ndarray(format="rgb24") for f in box.decode(video=0)])


def test_info_describes_every_column_and_file(export: dict[str, Path]) -> None:
    root = export["out"]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (4, 150, 1)
    assert info["splits"] == {"train": "0:4"}
    data = pq.read_table(root / info["data_path"].format(chunk_index=0, file_index=0))
    assert data.num_rows == info["total_frames"]
    feats = info["features"]
    assert set(DEFAULT) <= set(feats)
    for key, ft in feats.items():
        assert {"dtype", "shape", "names"} <= set(ft), key
        if ft["dtype"] == "video":
            assert key in VIDEO_KEYS and key not in data.column_names
            assert ft["shape"] == [64, 64, 3] and ft["info"]["video.fps"] == 10
            video = root / info["video_path"].format(video_key=key, chunk_index=0, file_index=0)
            assert video.is_file()
            continue
        # a (1,) feature is a plain column, others fixed-size lists of the feature's shape
        value = np.array(data.column(key)[0].as_py())
        assert list(value.shape or (1,)) == ft["shape"], key
        assert value.dtype.kind == {"float32": "f", "float64": "f", "int64": "i",
                                    "bool": "b"}[ft["dtype"]], key
    assert set(data.column_names) == {k for k, f in feats.items() if f["dtype"] != "video"}
    assert feats["action"]["names"] == ["vx", "vy", "wz", "posture"]
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert set(stats) == set(feats)
    action = np.array(data.column("action").to_pylist())
    assert np.allclose(stats["action"]["mean"], action.mean(0))
    assert np.allclose(stats["action"]["q50"], np.quantile(action, 0.5, axis=0))
    assert np.array(stats["observation.images.rgb"]["mean"]).shape == (3, 1, 1)
    tasks = pq.read_table(root / "meta" / "tasks.parquet")
    assert tasks.column("task_index").to_pylist() == [0]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]


def test_frames_round_trip(export: dict[str, Path]) -> None:
    src = _source_frames(export)
    data = pq.read_table(export["out"] / "data" / "chunk-000" / "file-000.parquet")
    assert np.array_equal(_column(data, "action"), src["step.label_action"])
    assert np.array_equal(_column(data, "executed.action"), src["step.exec_action"])
    assert np.array_equal(_column(data, "label.mode"), src["step.label_mode"])
    assert np.array_equal(_column(data, "label.done"), src["step.label_done"].astype(bool))
    assert np.array_equal(_column(data, "observation.state"), src["frame.proprio"])
    assert np.array_equal(_column(data, "observation.task_state"), src["step.task_state"])
    assert np.array_equal(_column(data, "observation.mode"), src["frame.mode"])
    assert np.array_equal(_column(data, "observation.lidar"), src["frame.lidar"])  # f16 -> f32
    assert np.array_equal(_column(data, "observation.depth"), src["frame.depth"])
    for key, orig in (("observation.images.rgb", src["frame.rgb"]),
                      ("observation.images.goal", src["goal"])):
        frames = _decode(export["out"] / "videos" / key / "chunk-000" / "file-000.mp4")
        assert frames.shape == orig.shape == (150, 64, 64, 3)
        # H.264 is lossy: close in every frame, not equal
        err = np.abs(frames.astype(np.int16) - orig).mean(axis=(1, 2, 3))
        assert err.max() < 6.0, (key, err.max())


def test_episode_table_matches_the_frames(export: dict[str, Path]) -> None:
    root = export["out"]
    eps = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    data = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    rows = eps.to_pylist()
    assert [r["episode_index"] for r in rows] == [0, 1, 2, 3]
    assert [r["length"] for r in rows] == [40, 40, 40, 30]
    assert [r["wavego/on_policy"] for r in rows] == [False, False, False, True]
    assert [r["wavego/episode_id"] for r in rows] == ["train-0000", "train-0001", "train-0002",
                                                       "train-0000"]
    ep, idx = _column(data, "episode_index"), _column(data, "index")
    fi, ts = _column(data, "frame_index"), _column(data, "timestamp")
    done = _column(data, "next.done")
    assert np.array_equal(idx, np.arange(150))
    end = 0
    for r in rows:
        lo, hi = r["dataset_from_index"], r["dataset_to_index"]
        assert lo == end and hi - lo == r["length"]
        end = hi
        assert np.all(ep[lo:hi] == r["episode_index"])
        assert np.array_equal(fi[lo:hi], np.arange(r["length"]))
        assert np.allclose(ts[lo:hi], np.arange(r["length"]) / 10)
        assert done[lo:hi].tolist() == [False] * (r["length"] - 1) + [True]
        for key in VIDEO_KEYS:  # the episode's span in the shared video file
            assert r[f"videos/{key}/from_timestamp"] == pytest.approx(lo / 10)
            assert r[f"videos/{key}/to_timestamp"] == pytest.approx(hi / 10)
        assert r["tasks"] == [pq.read_table(root / "meta" / "tasks.parquet")
                              .column("task").to_pylist()[0]]
    assert end == data.num_rows


def test_episode_rows_carry_their_own_stats(export: dict[str, Path]) -> None:
    root = export["out"]
    rows = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
                         ).to_pylist()
    data = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    action, state = _column(data, "action"), _column(data, "observation.state")
    whole = json.loads((root / "meta" / "stats.json").read_text())
    for r in rows:
        lo, hi = r["dataset_from_index"], r["dataset_to_index"]
        assert np.allclose(r["stats/action/mean"], action[lo:hi].mean(0))
        assert np.allclose(r["stats/action/q90"], np.quantile(action[lo:hi], 0.9, axis=0))
        assert np.allclose(r["stats/observation.state/max"], state[lo:hi].max(0))
        assert r["stats/action/count"] == [hi - lo]
        assert np.array(r["stats/observation.images.rgb/mean"]).shape == (3, 1, 1)
        assert {k.split("/")[1] for k in r if k.startswith("stats/")} == set(whole)
    # every episode's extremes lie inside the dataset's
    assert min(min(r["stats/action/min"]) for r in rows) == min(whole["action"]["min"])


def test_export_refuses_a_folder_that_is_not_a_collection(
        tmp_path: Path, export: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "lerobot", "--data", str(tmp_path), "--out",
                 str(tmp_path / "out")]) == 2
    assert f"ConfigError: data='{tmp_path}'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    # an output folder with something in it is not overwritten
    assert main(["export", "lerobot", "--data", str(export["expert"]), "--out",
                 str(export["out"])]) == 2
    assert f"ConfigError: out='{export['out']}'" in capsys.readouterr().err
