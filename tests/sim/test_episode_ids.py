"""Episode ids are folder names: a path-traversing or absolute id is refused where an episode
spec is parsed, and every folder built from an id stays under the output folder."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from wavego.cli import run as run_cli
from wavego.errors import EpisodeFileError, InvalidValue
from wavego.eval.runs import RunFolder, child_path
from wavego.sim.episodes import EpisodeSpec, read_episodes, spec_from_dict

SHIPPED = Path(__file__).resolve().parents[2] / "episodes" / "id.jsonl"

BAD_IDS = ["../../escape_a", "/tmp/escape_b", "a/b", "..", "a..b", ".hidden", "", "-x",
           "x" * 129, "id-0000\n", "id 0000", "é", "a\\b"]
GOOD_IDS = ["id-0000", "home-id-0002", "id-0000-long-3", "A.b_c-1", "x" * 128]


@pytest.fixture(scope="module")
def spec() -> EpisodeSpec:
    return read_episodes(SHIPPED)[0]


def _file(path: Path, spec: EpisodeSpec, bad_id: object) -> Path:
    bad = {**spec.to_dict(), "id": bad_id}
    path.write_text(json.dumps(spec.to_dict()) + "\n" + json.dumps(bad) + "\n")
    return path


@pytest.mark.parametrize("bad_id", BAD_IDS)
def test_a_bad_id_in_a_file_names_line_field_and_value(tmp_path: Path, spec: EpisodeSpec,
                                                       bad_id: str) -> None:
    with pytest.raises(EpisodeFileError) as info:
        read_episodes(_file(tmp_path / "bad.jsonl", spec, bad_id))
    assert (info.value.line, info.value.field) == (2, "id")
    assert repr(bad_id)[:20] in str(info.value)


@pytest.mark.parametrize("bad_id", BAD_IDS)
def test_from_dict_and_the_constructor_refuse_a_bad_id(spec: EpisodeSpec, bad_id: str) -> None:
    with pytest.raises(InvalidValue) as info:
        spec_from_dict({**spec.to_dict(), "id": bad_id})
    assert (info.value.field, info.value.value) == ("id", bad_id)
    with pytest.raises(InvalidValue) as info:
        dataclasses.replace(spec, id=bad_id)
    assert (info.value.field, info.value.value) == ("id", bad_id)


def test_a_non_string_id_is_refused(spec: EpisodeSpec) -> None:
    with pytest.raises(InvalidValue) as info:
        spec_from_dict({**spec.to_dict(), "id": 7})
    assert info.value.field == "id"


@pytest.mark.parametrize("good_id", GOOD_IDS)
def test_safe_ids_are_kept(spec: EpisodeSpec, good_id: str) -> None:
    assert spec_from_dict({**spec.to_dict(), "id": good_id}).id == good_id


def test_the_shipped_episode_files_have_safe_ids() -> None:
    for path in sorted(SHIPPED.parent.glob("*.jsonl")):
        assert read_episodes(path)


def _smuggled(spec: EpisodeSpec, bad_id: str) -> EpisodeSpec:
    """A spec whose id got past validation (frozen fields set behind its back)."""
    other = dataclasses.replace(spec)
    object.__setattr__(other, "id", bad_id)
    return other


@pytest.mark.parametrize("bad_id", ["../escape", "/abs/escape", "..", ".", "", "a/../../b"])
def test_the_run_folder_refuses_an_episode_dir_outside_it(tmp_path: Path, bad_id: str) -> None:
    folder = RunFolder.open(tmp_path / "run", {"key": "k"})
    with pytest.raises(InvalidValue) as info:
        folder.episode_dir(bad_id)
    assert info.value.field == "id"
    assert folder.episode_dir("id-0000") == tmp_path / "run" / "episodes" / "id-0000"


def test_a_symlink_out_of_the_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "out" / "episodes").mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "out" / "episodes" / "id-0000").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(InvalidValue, match="would leave"):
        child_path(tmp_path / "out" / "episodes", "id-0000")


def test_wavego_run_checks_every_episode_folder_before_running(
        tmp_path: Path, spec: EpisodeSpec, monkeypatch: pytest.MonkeyPatch) -> None:
    smuggled = [spec, _smuggled(spec, "../../escape_a")]
    ran: list[object] = []
    monkeypatch.setattr(run_cli, "load_episodes", lambda args, start: smuggled)
    monkeypatch.setattr(run_cli, "run_episode", lambda *a: ran.append(a))
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(InvalidValue, match="would leave"):
        run_cli.main(["--n", "2", "--out", str(out)])
    assert ran == [] and not (tmp_path / "escape_a").exists() and not out.exists()


def test_wavego_run_refuses_a_traversing_id_in_the_file(tmp_path: Path, spec: EpisodeSpec
                                                         ) -> None:
    path = _file(tmp_path / "eps.jsonl", spec, "../../escape_a")
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(EpisodeFileError, match="field 'id'"):
        run_cli.main(["--n", "2", "--episodes", str(path), "--out", str(out)])
    assert not out.exists() and not (tmp_path / "escape_a").exists()
