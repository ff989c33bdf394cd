"""Parts of `wavego reproduce` that run without episodes: figures from trajectory files,
stale run folders moved aside."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wavego.eval.harness import prepare
from wavego.eval.reproduce import _episode_trajectories, _prepare, load_suite


def test_trajectory_figure_draws_the_methods_that_left_a_trace(tmp_path: Path) -> None:
    suites = {s: load_suite(s, 1)[0] for s in ("id", "scene_ood")}
    assert _episode_trajectories(tmp_path, suites) == []  # nothing ran: no figure
    assert not (tmp_path / "trajectories.png").exists()
    spec = suites["id"][0]
    folder = tmp_path / "runs" / "id" / "navwam" / "episodes" / spec.id
    folder.mkdir(parents=True)
    x, y, _ = spec.start
    (folder / "trajectory.json").write_text(json.dumps(
        {"every_ticks": 10, "trace": [[x, y], [x + 0.1, y], [x + 0.2, y + 0.1]]}))
    assert _episode_trajectories(tmp_path, suites) == ["trajectories.png"]
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000


def test_a_run_of_another_configuration_is_moved_aside_not_resumed(tmp_path: Path) -> None:
    episodes, sha = load_suite("id", 2)
    folder = tmp_path / "runs" / "id" / "oracle"
    first = prepare("oracle", episodes, folder, episodes_sha256=sha)
    assert len(first.tasks) == 2
    run_json = folder / "run.json"
    body = json.loads(run_json.read_text())
    body["key"] = "0" * 64  # as if a checkpoint had been retrained since
    run_json.write_text(json.dumps(body))
    (folder / "episodes.jsonl").write_text('{"episode_id": "id-0000"}\n')
    with pytest.warns(UserWarning, match="another configuration"):
        again = _prepare("oracle", episodes, folder, ".", sha)
    assert len(again.tasks) == 2  # nothing stale resumed
    aside = tmp_path / "runs" / "id" / "oracle.stale-000000000000"
    assert (aside / "episodes.jsonl").is_file()  # nothing deleted
    assert json.loads((folder / "run.json").read_text())["key"] != body["key"]


def test_one_pool_sends_each_row_to_the_run_of_its_task(tmp_path: Path) -> None:
    """The route and the image-goal run of one method on one suite share one call: each
    row lands in the ledger of the run whose task it answers (rows routed by (method,
    suite) once sent one setting's rows into the other's ledger, where they were dropped
    as duplicates)."""
    from wavego.eval.harness import run_prepared

    episodes, sha = load_suite("id", 2)
    runs = [prepare("action_only", episodes, tmp_path / setting, episodes_sha256=sha,
                    max_sim_s=0.3, setting=setting) for setting in ("route", "image")]
    run_prepared(runs, workers=1)
    for run in runs:
        rows = run.folder.rows(run.ids)
        assert [r["episode_id"] for r in rows] == run.ids
        for row in rows:  # the row is the one its own episode folder's result gives
            result = json.loads((run.folder.episode_dir(row["episode_id"])
                                 / "result.json").read_text())
            assert row["wall_s"] == result["wall_s"]
            assert result["config"]["setting"] == run.folder.root.name


def test_one_pool_refuses_two_runs_into_one_folder(tmp_path: Path) -> None:
    from wavego.errors import ConfigError
    from wavego.eval.harness import PreparedRun, run_prepared
    from wavego.eval.runs import RunFolder

    runs = [PreparedRun("wavego", "id", RunFolder(tmp_path / "same", {}), ["id-0000"], [], 0)
            for _ in range(2)]
    with pytest.raises(ConfigError) as info:
        run_prepared(runs)
    assert info.value.field == "runs" and info.value.value == str((tmp_path / "same").resolve())
    run_prepared(runs[:1])  # one of them alone is fine (nothing to run)


def test_the_header_names_the_commit_the_run_started_from() -> None:
    from wavego.eval import reproduce as rp
    from wavego.eval.report import Results

    res = Results(rows={}, not_run={}, settling=[], cancellation=[], cancellation_summary=[],
                  long_episode=None, calibration=None,
                  sizes={"episodes": 1, "probes": 1, "goals": 1, "image_episodes": 0},
                  n_boot=10, timing={"total_s": 1.0})
    now = rp.git_commit()
    same = rp._header(res, True, 2, "process", "wavego reproduce --quick", now)
    if now["commit"] is None:
        assert "Not run from a git checkout" in same
        return
    assert f"Commit {now['commit']} at the start of the run" in same
    assert "at its end" not in same  # nothing changed while it ran
    before = {"commit": "0" * 40, "dirty": False}
    moved = rp._header(res, True, 2, "process", "wavego reproduce --quick", before)
    assert f"Commit {'0' * 40} at the start of the run, working tree clean" in moved
    assert f"(at its end: commit {now['commit']}" in moved


def test_the_pool_starts_with_the_episodes_that_run_to_their_timeout() -> None:
    """Image-goal and NWM + CEM tasks first, the rest in the order given."""
    from wavego.eval.backends import Task
    from wavego.eval.harness import _longest_first

    tasks = [Task(m, {"id": f"e{i}"}, f"/o/{i}", setting=s) for i, (m, s) in enumerate(
        [("wavego", "route"), ("nwm_cem", "route"), ("fixed4", "route"),
         ("wavego", "image"), ("oracle", "route")])]
    assert [t.out_dir for t in _longest_first(tasks)] == ["/o/1", "/o/3", "/o/0", "/o/2",
                                                          "/o/4"]


def test_the_header_names_the_software_it_ran_on() -> None:
    from importlib import metadata

    from wavego.eval import reproduce as rp
    from wavego.eval.report import Results

    res = Results(rows={}, not_run={}, settling=[], cancellation=[], cancellation_summary=[],
                  long_episode=None, calibration=None,
                  sizes={"episodes": 1, "probes": 1, "goals": 1, "image_episodes": 0},
                  n_boot=10, timing={"total_s": 1.0})
    text = rp._header(res, True, 2, "process", "wavego reproduce --quick", rp.git_commit())
    line = next(t for t in text.splitlines() if t.startswith("Software: "))
    assert f"mujoco {metadata.version('mujoco')}" in line
    assert f"numpy {metadata.version('numpy')}" in line and "CPU " in line
