"""`wavego route make` and `wavego route show` on one short episode."""

from __future__ import annotations

from pathlib import Path

import pytest

from wavego.cli import route as cli
from wavego.sim.episodes import make_suite, write_episodes


def test_make_then_show(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    episodes = tmp_path / "short.jsonl"
    write_episodes(episodes, make_suite("id", 4, 0)[3:])
    cache = tmp_path / "routes"
    base = ["--episodes", str(episodes), "--cache", str(cache)]
    assert cli.main(["make", *base]) == 0
    out = capsys.readouterr().out
    assert "routes            1  (1 recorded, 0 cached)" in out and "drift at goal" in out
    assert cli.main(["make", *base]) == 0
    assert "(0 recorded, 1 cached)" in capsys.readouterr().out
    png = tmp_path / "route.png"
    assert cli.main(["show", *base, "--episode", "0", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli.main(["show", *base, "--episode", "3", "--out", str(png)]) == 2
