"""Collected episodes as a LeRobotDataset v3 (`codebase_version` "v3.0").

    wavego export lerobot --data data/train --data data/dagger1 --out out/lerobot

The layout is the one `lerobot` 0.4 reads (src/lerobot/datasets/utils.py, dataset_metadata.py;
written here with pyarrow and av, since `lerobot` itself does not install beside our torch):

* ``meta/info.json`` — version, fps, counts, chunk settings, path templates, every feature;
* ``meta/stats.json`` — per feature min, max, mean, std, count and q01 … q99 (images per
  channel in [0, 1], shape (3, 1, 1));
* ``meta/tasks.parquet`` — the task strings (index ``task``) and their ``task_index``;
* ``meta/episodes/chunk-000/file-000.parquet`` — one row per episode: length, its frame range
  (``dataset_from_index`` / ``dataset_to_index``), data/video file indices, video timestamps,
  the episode's own statistics (``stats/<feature>/<min|max|mean|std|count|q01…q99>``, as in
  stats.json) and the collection's own annotations (``wavego/*``: id, source folder,
  success, ...);
* ``data/chunk-000/file-000.parquet`` — one row per frame;
* ``videos/<key>/chunk-000/file-000.mp4`` — H.264 per camera (``observation.images.rgb`` and
  the goal image repeated on every frame, ``observation.images.goal``), episodes back to back.

A frame is one command step t of an episode (T per episode; the observation after the last
command has no action and is left out): the observation at t; the expert's label for t as
``action`` (vx, vy, wz, posture), its mode as ``label.mode`` / ``label.mode_event`` /
``label.done``; the command the robot actually got (``executed.action``,
``executed.mode_event``); the step's annotations. Only ``action`` starts with "action": LeRobot
takes every such key as a policy output, and every ``observation.*`` key as an input. Depth is
lossless: a float32 (S, S) feature in metres, not a video (a lossy 8-bit video would lose the
range). ``next.done`` marks an episode's last frame, ``next.success`` the last frame of a
successful episode.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wavego.ecosystem._v3_stats import Stats
from wavego.errors import ConfigError, DependencyNotInstalled
from wavego.predictor.batch import TASK_DIM
from wavego.predictor.shards import (
    EVENTS,
    NO_MODE,
    PHASES,
    ShardError,
    fill_optional,
    read_index,
    read_json,
    read_shard,
)
from wavego.robot_spec import MODES
from wavego.types import PROPRIO_FIELDS

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # LeRobot's defaults: files per chunk folder, MB per data / video file
DATA_FILE_MB, VIDEO_FILE_MB = 100, 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
CODES = "wavego_codes.json"  # in meta/: the integer codes of the mode, event, phase columns
ROBOT_TYPE = "wavego_wheel_legged"
TASK = "navigate to the place shown in observation.images.goal"
VIDEO_KEYS = ("observation.images.rgb", "observation.images.goal")
ACTION_NAMES = ["vx", "vy", "wz", "posture"]
VCODEC, PIX_FMT = "h264", "yuv420p"  # as LeRobot records the codec: its canonical name


@dataclass(frozen=True)
class LeRobotExport:
    """What `export_lerobot` wrote."""

    root: Path
    episodes: int
    frames: int
    fps: int
    bytes: int
    seconds: float


@dataclass(frozen=True)
class _Episode:
    """One episode's frame rows, cut from a shard's arrays (T rows each)."""

    columns: dict[str, np.ndarray]
    goal: np.ndarray  # (S, S, 3) uint8
    meta: dict[str, Any]


def _features(side: int, beams: int, fps: int) -> dict[str, dict[str, Any]]:
    video = {"video.height": side, "video.width": side, "video.codec": VCODEC,
             "video.pix_fmt": PIX_FMT, "video.is_depth_map": False, "video.fps": fps,
             "video.channels": 3, "has_audio": False}

    def f(dtype: str, shape: tuple[int, ...], names: Any = None) -> dict[str, Any]:
        return {"dtype": dtype, "shape": list(shape), "names": names}

    feats = {key: {**f("video", (side, side, 3), ["height", "width", "channels"]),
                   "info": dict(video)} for key in VIDEO_KEYS}
    feats.update({
        "observation.depth": f("float32", (side, side), ["height", "width"]),
        "observation.lidar": f("float32", (beams,)),
        "observation.state": f("float32", (len(PROPRIO_FIELDS),), list(PROPRIO_FIELDS)),
        "observation.mode": f("int64", (1,)),
        "observation.task_state": f("float32", (TASK_DIM,)),
        "observation.time": f("float64", (1,)),
        "action": f("float32", (4,), ACTION_NAMES),
        "label.mode": f("int64", (1,)),
        "label.mode_event": f("int64", (1,)),
        "label.done": f("bool", (1,)),
        "executed.action": f("float32", (4,), ACTION_NAMES),
        "executed.mode_event": f("int64", (1,)),
        "annotation.event": f("int64", (1,)),
        "annotation.collided": f("bool", (1,)),
        "annotation.phase": f("int64", (1,)),
        "next.done": f("bool", (1,)),
        "next.success": f("bool", (1,)),
        "timestamp": f("float32", (1,)),
        "frame_index": f("int64", (1,)),
        "episode_index": f("int64", (1,)),
        "index": f("int64", (1,)),
        "task_index": f("int64", (1,)),
    })
    return feats


_Shard = tuple[Path, str, tuple[str, ...]]  # path, sha256, episode ids


def _collections(data: Sequence[Path]) -> list[tuple[Path, list[_Shard]]]:
    """Each folder with its shards (path, sha256, episode ids); a non-collection refused."""
    if not data:
        raise ConfigError("data", list(data), "name at least one collection folder")
    out = []
    for folder in data:
        try:
            _, entries = read_index(folder)
        except ShardError as exc:
            raise ConfigError("data", str(folder), f"not a `wavego collect` folder: {exc}") \
                from exc
        if not entries:
            raise ConfigError("data", str(folder), "the collection's index lists no shards")
        out.append((folder, [(folder / e.file, e.sha256, e.episode_ids) for e in entries]))
    return out


def _episodes(data: Sequence[Path]) -> Iterator[_Episode]:
    for source, (folder, shards) in enumerate(_collections(data)):
        manifest = folder / "manifest.json"
        record = read_json(manifest).get("config", {}).get("record", {}) \
            if manifest.exists() else {}
        on_policy = record.get("policy") is not None  # `wavego collect --policy`
        for path, sha, ids in shards:
            ts = fill_optional(read_shard(path, sha))
            fo, so = ts["episode.frame_offset"], ts["episode.step_offset"]
            for e in range(len(ts["episode.goal_rgb"])):
                f0, s0, s1 = int(fo[e]), int(so[e]), int(so[e + 1])
                n = s1 - s0
                fr, st = slice(f0, f0 + n), slice(s0, s1)  # frames t = 0 .. T-1, steps t
                success = bool(ts["episode.success"][e])
                last = np.arange(n) == n - 1
                cols = {
                    "observation.images.rgb": ts["frame.rgb"][fr],
                    "observation.depth": ts["frame.depth"][fr].astype(np.float32),
                    "observation.lidar": ts["frame.lidar"][fr].astype(np.float32),
                    "observation.state": ts["frame.proprio"][fr],
                    "observation.mode": ts["frame.mode"][fr].astype(np.int64),
                    "observation.task_state": ts["step.task_state"][st],
                    "observation.time": ts["frame.time"][fr],
                    "action": ts["step.label_action"][st],
                    "label.mode": ts["step.label_mode"][st].astype(np.int64),
                    "label.mode_event": ts["step.label_event"][st].astype(np.int64),
                    "label.done": ts["step.label_done"][st].astype(bool),
                    "executed.action": ts["step.exec_action"][st],
                    "executed.mode_event": ts["step.exec_event"][st].astype(np.int64),
                    "annotation.event": ts["step.event"][st].astype(np.int64),
                    "annotation.collided": ts["step.collided"][st].astype(bool),
                    "annotation.phase": ts["step.phase"][st].astype(np.int64),
                    "next.done": last,
                    "next.success": last & success,
                }
                meta = {"wavego/episode_id": ids[e] if e < len(ids) else "",
                        "wavego/source": str(folder), "wavego/source_index": source,
                        "wavego/on_policy": on_policy,
                        "wavego/collection_index": int(ts["episode.index"][e]),
                        "wavego/scene_seed": int(ts["episode.scene_seed"][e]),
                        "wavego/success": success,
                        "wavego/aborted": bool(ts["episode.aborted"][e]),
                        "wavego/terminal_mode": int(ts["episode.terminal_mode"][e]),
                        "wavego/has_language": bool(ts["episode.has_language"][e]),
                        "wavego/language_tokens": ts["episode.language"][e].tolist()}
                yield _Episode(cols, ts["episode.goal_rgb"][e], meta)
            del ts


def _arrow_column(values: np.ndarray) -> Any:
    """A frame column as arrow: scalars as values, vectors and images as fixed-size lists
    (what `datasets.Sequence(length=n)` / `ArrayND` store)."""
    import pyarrow as pa

    arr = pa.array(values.reshape(-1))
    for dim in reversed(values.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, dim)
    return arr


class _VideoWriter:
    """One mp4 per video key, the episodes back to back at ``fps``."""

    def __init__(self, path: Path, side: int, fps: int) -> None:
        import av

        path.parent.mkdir(parents=True, exist_ok=True)
        self._box: Any = av.open(str(path), "w")
        # crf 18: near-lossless at 64 px; g 2: a keyframe every 2 frames (LeRobot's default
        # GOP, so a random frame decodes fast)
        self._stream: Any = self._box.add_stream("libx264", rate=fps,
                                                 options={"crf": "18", "g": "2"})
        self._stream.width = self._stream.height = side
        self._stream.pix_fmt = PIX_FMT
        self.frames = 0

    def write(self, frames: np.ndarray) -> None:
        import av

        for img in frames:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
            frame.pts = self.frames
            self._box.mux(self._stream.encode(frame))
            self.frames += 1

    def close(self) -> None:
        self._box.mux(self._stream.encode())
        self._box.close()


def export_lerobot(data: Sequence[str | Path], out: str | Path) -> LeRobotExport:
    """Write the episodes of the collection folders ``data`` (in order) as a LeRobotDataset
    v3 under ``out`` (which must not exist or be empty)."""
    try:
        import av  # noqa: F401
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise DependencyNotInstalled(exc.name or "pyarrow", "lerobot",
                                     "writing a LeRobotDataset") from exc
    t0 = time.perf_counter()
    root = Path(out)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise ConfigError("out", str(root), "exists and is not an empty folder")
    folders = [Path(d) for d in data]
    _collections(folders)  # refuse a bad folder before writing anything
    root.mkdir(parents=True, exist_ok=True)
    writer: Any = None
    videos: dict[str, _VideoWriter] = {}
    stats = Stats()
    rows: list[dict[str, Any]] = []
    feats: dict[str, dict[str, Any]] = {}
    fps = 0
    frames = 0
    for ep_index, ep in enumerate(_episodes(folders)):
        cols = dict(ep.columns)
        n = len(cols["action"])
        side, beams = cols["observation.images.rgb"].shape[1], cols["observation.lidar"].shape[1]
        if not feats:
            fps = _fps(cols["observation.time"])
            feats = _features(side, beams, fps)
            videos = {k: _VideoWriter(root / VIDEO_PATH.format(
                video_key=k, chunk_index=0, file_index=0), side, fps) for k in VIDEO_KEYS}
        goal = np.broadcast_to(ep.goal, (n, *ep.goal.shape))
        ep_stats = Stats()
        row = {"episode_index": ep_index, "tasks": [TASK], "length": n,
               "dataset_from_index": frames, "dataset_to_index": frames + n,
               "data/chunk_index": 0, "data/file_index": 0,
               "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}
        for key, imgs in (("observation.images.rgb", cols.pop("observation.images.rgb")),
                          ("observation.images.goal", goal)):
            v = videos[key]
            row |= {f"videos/{key}/chunk_index": 0, f"videos/{key}/file_index": 0,
                    f"videos/{key}/from_timestamp": v.frames / fps,
                    f"videos/{key}/to_timestamp": (v.frames + n) / fps}
            v.write(imgs)
            ep_stats.add_image(key, imgs)
        t = np.arange(n, dtype=np.int64)
        cols |= {"timestamp": (t / fps).astype(np.float32), "frame_index": t,
                 "episode_index": np.full(n, ep_index, np.int64),
                 "index": frames + t, "task_index": np.zeros(n, np.int64)}
        for key, values in cols.items():
            ep_stats.add(key, values)
        stats.merge(ep_stats)  # the dataset's figures: every episode's inputs, once each
        # the episode's own figures, as LeRobot's `flatten_dict({"stats": ...})` names them
        row |= {f"stats/{key}/{name}": value for key, figs in ep_stats.to_dict().items()
                for name, value in figs.items()}
        table = pa.table({k: _arrow_column(cols[k]) for k in feats if k in cols})
        if writer is None:
            path = root / DATA_PATH.format(chunk_index=0, file_index=0)
            path.parent.mkdir(parents=True, exist_ok=True)
            writer = pq.ParquetWriter(path, table.schema)
        writer.write_table(table)
        rows.append(row | ep.meta)
        frames += n
    if writer is None:
        raise ConfigError("data", [str(f) for f in folders], "the collections hold no episodes")
    writer.close()
    for v in videos.values():
        v.close()
    _write_meta(root, feats, fps, rows, frames, stats)
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    return LeRobotExport(root, len(rows), frames, fps, size, time.perf_counter() - t0)


def _fps(times: np.ndarray) -> int:
    """Frames per second from the observation times (one frame a command step)."""
    if len(times) < 2:
        raise ConfigError("observation.time", times.tolist(), "an episode needs two frames")
    step = float(np.median(np.diff(times)))
    fps = round(1.0 / step)
    if fps < 1 or abs(fps * step - 1.0) > 1e-6:
        raise ConfigError("command step", step, "LeRobot needs a whole number of frames a second")
    return int(fps)


def _write_meta(root: Path, feats: dict[str, dict[str, Any]], fps: int,
                rows: list[dict[str, Any]], frames: int, stats: Stats) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = root / "meta"
    (meta / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": ROBOT_TYPE,
            "total_episodes": len(rows), "total_frames": frames, "total_tasks": 1,
            "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
            "video_files_size_in_mb": VIDEO_FILE_MB, "fps": fps,
            "splits": {"train": f"0:{len(rows)}"}, "data_path": DATA_PATH,
            "video_path": VIDEO_PATH, "features": feats}
    (meta / "info.json").write_text(json.dumps(info, indent=2) + "\n")
    # what the integer codes mean (LeRobot's feature `names` are for vector entries)
    codes = {"mode": [m.value for m in MODES], "no_mode_event": NO_MODE,
             "annotation.event": list(EVENTS), "annotation.phase": [p.value for p in PHASES],
             "action": ACTION_NAMES, "task": TASK}
    (meta / CODES).write_text(json.dumps(codes, indent=2) + "\n")
    (meta / "stats.json").write_text(json.dumps(stats.to_dict(), indent=2) + "\n")
    # pandas reads `task` back as the index (LeRobot's `load_tasks`); the pandas metadata
    # below is what `DataFrame.to_parquet` writes for a string index named "task"
    tasks = pa.table({"task_index": pa.array([0], pa.int64()), "task": pa.array([TASK])})
    pandas_meta = {"index_columns": ["task"], "column_indexes": [], "columns": [
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
         "numpy_type": "int64", "metadata": None},
        {"name": "task", "field_name": "task", "pandas_type": "unicode",
         "numpy_type": "object", "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}}
    tasks = tasks.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})
    pq.write_table(tasks, meta / "tasks.parquet")
    pq.write_table(pa.Table.from_pylist(rows), root / EPISODES_PATH)
