"""Re-draw a finished run from its folder (audit.jsonl, trajectory.json, result.json) without
re-simulating: the top-down map, the trail, K, R_t(K) and the vetoes, as mp4 and/or rerun.
The run folder holds no images, so a replay has no RGB or depth panel (``wavego run --video``
records them live)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from wavego.ecosystem.episode_media import (
    FPS,
    EpisodeMedia,
    Frame,
    read_json,
    trail_frames,
    write_rerun,
    write_video,
)
from wavego.errors import InvalidValue
from wavego.executor import read_audit
from wavego.sim.config import SimConfig
from wavego.sim.episodes import EpisodeSpec, make_suite, read_episodes


def write_media(episode: EpisodeSpec, frames: Sequence[Frame], run_dir: Path,
                video: Path | None, rerun: Path | None, fps: int = FPS) -> list[str]:
    """Write the requested outputs (``fps``: frames per simulated second, so the video
    plays in real time); returns one line per file written."""
    media = EpisodeMedia.of(episode, frames, read_audit(run_dir / "audit.jsonl"))
    lines = []
    if video is not None:
        out = write_video(media, video, fps=fps)
        lines.append(f"wrote {out} ({len(media.frames)} frames, "
                     f"{out.stat().st_size / 1e3:.0f} kB)")
    if rerun is not None:
        out = write_rerun(media, rerun)
        lines.append(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
    return lines


def find_episode(run_dir: Path, episodes_file: Path | None, seed: int) -> EpisodeSpec:
    """The run's episode, by the id in its result.json: from ``episodes_file`` or the
    generated suite (``seed``)."""
    result = read_json(run_dir / "result.json")
    episode_id, suite = result.get("episode_id"), result.get("suite")
    if not isinstance(episode_id, str) or not isinstance(suite, str):
        raise InvalidValue("result.episode_id", episode_id, "the run folder names no episode")
    if episodes_file is not None:
        pool = read_episodes(episodes_file)
    else:
        index = int(episode_id.rsplit("-", 1)[-1]) if episode_id[-4:].isdigit() else -1
        pool = make_suite(suite, index + 1, seed) if index >= 0 else []
    for ep in pool:
        if ep.id == episode_id:
            return ep
    raise InvalidValue("result.episode_id", episode_id,
                       f"not in {episodes_file or f'suite {suite} (seed {seed})'}")


def replay(run_dir: str | Path, video: Path | None, rerun: Path | None,
           episodes_file: Path | None = None, seed: int = 0) -> list[str]:
    folder = Path(run_dir)
    if not (folder / "audit.jsonl").is_file():
        raise InvalidValue("RUN_DIR", str(folder), "holds no audit.jsonl: not a run folder")
    episode = find_episode(folder, episodes_file, seed)
    trajectory = read_json(folder / "trajectory.json")
    tick_s = SimConfig().tick_s
    frames = trail_frames(trajectory, tick_s)
    fps = max(1, round(1.0 / (int(trajectory["every_ticks"]) * tick_s)))
    return write_media(episode, frames, folder, video, rerun, fps=fps)
