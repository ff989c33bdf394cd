"""Issue 17: an episode file's physically bounded fields, huge integers and deep nesting get
a clear typed error naming the field and the value (`wavego.sim.episode_limits`), and every
valid episode (the shipped files, generated suites) reads exactly as before."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from wavego.errors import EpisodeFileError, InvalidValue
from wavego.sim.episodes import read_episodes, spec_from_dict, write_episodes

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "episodes").glob("*.jsonl"))
ID = ROOT / "episodes" / "id.jsonl"


@pytest.fixture(scope="module")
def row() -> dict[str, Any]:
    """A shipped episode with movers, as its JSON object."""
    spec = next(s for s in read_episodes(ID) if len(s.obstacles) >= 2)
    return spec.to_dict()


def _set(key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        d[key] = value
    return mutate


def _mover(key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        d["obstacles"][1][key] = value
    return mutate


BAD = [
    (_set("goal_radius", 1e9), "goal_radius", "1000000000.0", "(0, 2] m"),
    (_set("goal_radius", 2.5), "goal_radius", "2.5", "(0, 2] m"),
    (_set("goal", [1e6, 1e6]), "goal[0]", "1000000.0", "[-100, 100] m"),
    (_set("start", [3.0, -100.5, 0.0]), "start[1]", "-100.5", "[-100, 100] m"),
    (_set("start", [3.0, 3.0, 40.0]), "start[2]", "40.0", "rad"),
    (_set("goal_image_pose", [3.0, 300.0, 0.0]), "goal_image_pose[1]", "300.0", "m"),
    (_set("timeout_s", 1e7), "timeout_s", "10000000.0", "(0, 3600] s"),
    (_set("l_star", 1e9), "l_star", "1000000000.0", "(0, 1000] m"),
    (_mover("radius", 1000.0), "obstacles[1].radius", "1000.0", "(0, 1] m"),
    (_mover("height", 50.0), "obstacles[1].height", "50.0", "(0, 3] m"),
    (_mover("speed", 99.0), "obstacles[1].speed", "99.0", "(0, 5] m/s"),
    (_mover("start_time", 1e9), "obstacles[1].start_time", "1000000000.0", "[0, 3600] s"),
    (_mover("waypoints", [[1.0, 1.0], [1e6, 1.0]]), "obstacles[1].waypoints[1][0]",
     "1000000.0", "[-100, 100] m"),
    (_mover("waypoints", [[float(i), 1.0] for i in range(65)]), "obstacles[1].waypoints",
     "65", "at most 64"),
]


@pytest.mark.parametrize(("mutate", "field", "value", "rule"), BAD,
                         ids=[b[1] + "=" + b[2][:12] for b in BAD])
def test_an_out_of_bounds_field_names_line_field_value_and_range(
        tmp_path: Path, row: dict[str, Any], mutate: Callable[[dict[str, Any]], None],
        field: str, value: str, rule: str) -> None:
    bad = json.loads(json.dumps(row))
    mutate(bad)
    path = tmp_path / "bad.jsonl"
    path.write_text(json.dumps(row) + "\n" + json.dumps(bad) + "\n")
    with pytest.raises(EpisodeFileError) as info:
        read_episodes(path)
    assert (info.value.line, info.value.field) == (2, field)
    assert value in str(info.value) and rule in str(info.value)
    with pytest.raises(InvalidValue) as direct:
        spec_from_dict(bad)
    assert direct.value.field == field


def test_the_constructor_checks_the_bounds_too(row: dict[str, Any]) -> None:
    spec = spec_from_dict(row)
    with pytest.raises(InvalidValue) as info:
        dataclasses.replace(spec, goal_radius=1e9)
    assert (info.value.field, info.value.value) == ("goal_radius", 1e9)
    mover = dataclasses.replace(spec.obstacles[0], radius=1000.0)
    with pytest.raises(InvalidValue) as info:
        dataclasses.replace(spec, obstacles=(mover,))
    assert info.value.field == "obstacles[0].radius"


def test_the_bounds_themselves_are_allowed(row: dict[str, Any]) -> None:
    ok = json.loads(json.dumps(row))
    ok.update(goal_radius=2.0, timeout_s=3600, goal=[100.0, -100.0])
    spec = spec_from_dict(ok)
    assert (spec.goal_radius, spec.goal) == (2.0, (100.0, -100.0))


@pytest.mark.parametrize(("line", "reason"), [
    (b'{"version": 1, "goal_radius": 1' + b"0" * 5000 + b"}", "5001 digits"),
    (b"[" * 100_000, "nested more than 64 levels deep"),
    (b'{"a": ' + b"{" * 100_000, "nested more than 64 levels deep"),
])
def test_huge_integers_and_deep_nesting_are_typed_errors(tmp_path: Path, row: dict[str, Any],
                                                         line: bytes, reason: str) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_bytes(json.dumps(row).encode() + b"\n" + line + b"\n")
    with pytest.raises(EpisodeFileError) as info:
        read_episodes(path)
    assert (info.value.line, info.value.field) == (2, "<json>")
    assert reason in str(info.value)


def test_an_integer_beyond_the_float_range_is_a_typed_error(row: dict[str, Any]) -> None:
    with pytest.raises(InvalidValue) as info:
        spec_from_dict({**row, "goal_radius": 10**400})
    assert info.value.field == "goal_radius"


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_episode_file_reads_and_writes_back_byte_for_byte(
        tmp_path: Path, path: Path) -> None:
    specs = read_episodes(path)
    assert specs
    write_episodes(tmp_path / "again.jsonl", specs)
    assert (tmp_path / "again.jsonl").read_bytes() == path.read_bytes()
    assert [spec_from_dict(s.to_dict()) for s in specs] == specs
