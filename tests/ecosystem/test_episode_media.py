"""Episode video, rerun recording and replay: a short real episode through the runner with
the `Recorder` observer, then the files decoded back (frame count, size, content)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wavego.assembly import RunConfig
from wavego.cli.main import main
from wavego.ecosystem.episode_media import EpisodeMedia, Recorder, project, write_video
from wavego.ecosystem.replay import replay
from wavego.errors import InvalidValue
from wavego.eval.closed_loop import run_episode
from wavego.executor import read_audit
from wavego.sim.episodes import make_suite, spec_from_dict

av = pytest.importorskip("av")
pytest.importorskip("rerun")


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Recorder]:
    """id-0000 with the reference predictor, cut to 4 s (a fast, real closed-loop run)."""
    ep = make_suite("id", 1, 0)[0]
    short = spec_from_dict({**ep.to_dict(), "timeout_s": 4.0})
    out = tmp_path_factory.mktemp("run") / "id-0"
    rec = Recorder()
    run_episode(short, RunConfig(predictor="reference", selector="fixed8"), out, observer=rec)
    return out, rec


def _decoded(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def test_project_integrates_the_pending_commands() -> None:
    path = project(0.0, 0.0, 0.0, [((1.0, 0.0, 0.0), 0.5), ((0.0, 1.0, 0.0), 0.2)])
    np.testing.assert_allclose(path[-1], [0.5, 0.2], atol=1e-9)


def test_video_has_one_frame_per_command_step_with_the_camera_in_it(
        short_run: tuple[Path, Recorder], tmp_path: Path) -> None:
    out, rec = short_run
    ep = make_suite("id", 1, 0)[0]
    media = EpisodeMedia.of(ep, rec.frames, read_audit(out / "audit.jsonl"))
    assert len(rec.frames) >= 35  # ~4 s at 10 Hz (after the sensor warm-up)
    video = write_video(media, tmp_path / "v.mp4")
    frames = _decoded(video)
    assert len(frames) == len(rec.frames)
    assert frames[0].shape[0] % 2 == 0 and frames[0].std() > 10  # drawn, not blank
    assert any(media.state_at(f.t)["k"] == 8 for f in rec.frames)  # fixed8 prefixes seen
    # the video changes as the robot drives
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 1.0


def test_run_video_and_rerun_flags_then_replay(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    eps = tmp_path / "eps.jsonl"
    ep = make_suite("id", 1, 0)[0]
    eps.write_text(json.dumps({**ep.to_dict(), "timeout_s": 3.0}) + "\n")
    run = tmp_path / "run"
    assert main(["run", "--episodes", str(eps), "--predictor", "reference", "--selector",
                 "fixed8", "--out", str(run), "--video", str(tmp_path / "a.mp4"),
                 "--rerun", str(tmp_path / "a.rrd")]) == 0
    assert (tmp_path / "a.rrd").read_bytes()[:4] == b"RRF2"  # rerun's file header
    assert len(_decoded(tmp_path / "a.mp4")) >= 25
    capsys.readouterr()
    lines = replay(run, tmp_path / "r.mp4", tmp_path / "r.rrd", episodes_file=eps)
    assert len(lines) == 2 and all(line.startswith("wrote ") for line in lines)
    trace = json.loads((run / "trajectory.json").read_text())["trace"]
    assert len(_decoded(tmp_path / "r.mp4")) == len(trace)
    assert (tmp_path / "r.rrd").stat().st_size > 1000


def test_replay_refuses_a_folder_that_is_not_a_run(tmp_path: Path) -> None:
    with pytest.raises(InvalidValue, match="audit"):
        replay(tmp_path, tmp_path / "x.mp4", None)


def test_video_flags_need_one_episode(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--suite", "id", "--n", "2", "--video", "x.mp4"])
    assert "--video and --rerun show one episode" in capsys.readouterr().err
