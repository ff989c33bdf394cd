"""The report's top-down trajectory figure is drawn from the episodes' trajectory files."""

from __future__ import annotations

import json
from pathlib import Path

from wavego.eval.reproduce import _episode_trajectories, load_suite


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
