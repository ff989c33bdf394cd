"""Issue 17: what the console says instead of staying silent — `wavego run` when the reasoner
failed task-state updates and when an episode folder already held a run (`runs/latest`),
`wavego sim show` when it creates the folder of ``--out``.

The episode itself is replaced by a stand-in that writes what `run_episode` writes: these
are tests of the verb's reporting, not of the loop (tests/eval covers that).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from wavego.cli import run as run_cli
from wavego.cli import sim_show
from wavego.eval.closed_loop import EpisodeResult
from wavego.sim.episodes import EpisodeSpec, read_episodes, write_episodes
from wavego.sim.groundtruth import EpisodeMetrics

SHIPPED = Path(__file__).resolve().parents[2] / "episodes" / "id.jsonl"


def _result(episode: EpisodeSpec, runtime: dict[str, Any]) -> EpisodeResult:
    metrics = EpisodeMetrics(success=False, spl=0.0, path_length=0.0, l_star=5.0,
                             collisions=0, completion_time=1.0, timed_out=True, deadlock=False,
                             head_strikes=0, transitions_dispatched=0, transitions_failed=0,
                             transitions_rejected=0, final_goal_distance=3.0).as_dict()
    runtime = {"predictions_used": 0, "k_selected": {}, **runtime}
    return EpisodeResult(
        episode_id=episode.id, suite=episode.suite, predictor="reference", selector="risk",
        interruption=True, metrics=metrics, runtime=runtime, plant={}, predictor_calls=0,
        replans=0, path_replans=0, reactions=[], reaction_p95=None, reaction_checks=0,
        reaction_needless={}, invalidation="x", done_declared=False, ticks=1, sim_s=1.0, wall_s=0.0,
        audit_records=0, config={})


def _fake_run(runtime: dict[str, Any], audit: bytes = b"") -> Any:
    def run_episode(episode: EpisodeSpec, config: Any, out: Path) -> EpisodeResult:
        out.mkdir(parents=True, exist_ok=True)
        (out / "audit.jsonl").write_bytes(audit)
        (out / "result.json").write_text("{}")
        (out / "trajectory.json").write_text("{}")
        return _result(episode, runtime)
    return run_episode


REFUSAL = json.dumps({"seq": 3, "veto": "taskstate_malformed",
                      "note": "response='[[[[...': body is not JSON (nested more than 64 "
                              "levels deep) [vlm malformed, 1 attempt(s), 0.004 s]"}).encode()


def test_reasoner_failures_are_said_on_the_console(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    runtime = {"taskstate_malformed": 144, "reasoner_calls": 150}
    monkeypatch.setattr(run_cli, "run_episode", _fake_run(runtime, b"{}\n" + REFUSAL + b"\n"))
    assert run_cli.main(["--episodes", str(SHIPPED), "--n", "2", "--out",
                         str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.splitlines()
    notes = [line for line in err if "the reasoner failed" in line]
    assert len(notes) == 2  # once per episode
    assert "id-0000: the reasoner failed 144 of 150 task-state update(s)" in notes[0]
    assert "nested more than 64 levels deep" in notes[0]  # the first reason
    assert "taskstate_malformed" in notes[0]


def test_no_note_when_the_reasoner_never_failed(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(run_cli, "run_episode",
                        _fake_run({"taskstate_malformed": 0, "reasoner_calls": 9}))
    assert run_cli.main(["--episodes", str(SHIPPED), "--out", str(tmp_path / "o")]) == 0
    assert capsys.readouterr().err == ""


def test_replacing_a_previous_run_is_said(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(run_cli, "run_episode", _fake_run({"taskstate_malformed": 0}))
    out = tmp_path / "latest"
    argv = ["--episodes", str(SHIPPED), "--out", str(out)]
    assert run_cli.main(argv) == 0
    assert "previous run" not in capsys.readouterr().err  # a fresh folder: nothing replaced
    assert run_cli.main(argv) == 0
    err = capsys.readouterr().err
    assert f"{out} held a previous run" in err and "replaced" in err
    assert run_cli.main([*argv[:2], "--n", "2", "--out", str(tmp_path / "many")]) == 0
    assert run_cli.main([*argv[:2], "--n", "3", "--out", str(tmp_path / "many")]) == 0
    assert "2 of the 3 episode folders" in capsys.readouterr().err


def test_the_default_out_is_runs_latest_and_says_so_too(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(run_cli, "run_episode", _fake_run({"taskstate_malformed": 0}))
    for _ in range(2):
        assert run_cli.main(["--episodes", str(SHIPPED)]) == 0
    assert "runs/latest held a previous run" in capsys.readouterr().err


def test_sim_show_says_which_folders_it_created(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    def figure(path: Path, *args: Any) -> Path:  # the real one: mkdir + matplotlib
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"png")
        return path

    monkeypatch.setattr(sim_show, "episode_figure", figure)
    episodes = tmp_path / "one.jsonl"
    write_episodes(episodes, read_episodes(SHIPPED)[:1])
    out = tmp_path / "nonexistent" / "dir" / "x.png"
    argv = ["--episodes", str(episodes), "--no-expert", "--out", str(out)]
    assert sim_show.main(argv) == 0
    text = capsys.readouterr().out
    assert f"created the folder {tmp_path / 'nonexistent'} (and {out.parent} in it)" in text
    assert sim_show.main(argv) == 0
    assert "created" not in capsys.readouterr().out  # it exists now
    assert sim_show.missing_folder(tmp_path / "a" / "x.png") == tmp_path / "a"
    assert sim_show.missing_folder(tmp_path / "x.png") is None
