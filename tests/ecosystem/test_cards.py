"""Model cards and the hub layout: every shipped checkpoint has a card whose metadata parses,
whose training facts are its manifest's and whose figures are the docs' (never typed in);
each folder loads offline through `WaveGoCheckpoint`, as a folder and as a cached hub id."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

hub = pytest.importorskip("wavego.ecosystem.hub", exc_type=ImportError)
from huggingface_hub import ModelCard  # noqa: E402  (after the optional-extra skip)

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINTS = sorted(p for p in (ROOT / "checkpoints").iterdir() if p.is_dir())
NUMBER = re.compile(r"\d[\d,]*(?:\.\d+)?")


def _training(folder: Path) -> dict[str, object]:
    manifest = json.loads((folder / "manifest.json").read_text())
    record = manifest.get("training") or manifest.get("record") or {}
    return {"n_params": manifest.get("n_params"), **record}


@pytest.mark.parametrize("folder", CHECKPOINTS, ids=[p.name for p in CHECKPOINTS])
def test_card_metadata_parses_and_names_license_tags_datasets_metrics(folder: Path) -> None:
    card = ModelCard.load(folder / "README.md")
    data = card.data.to_dict()
    assert data["license"] == "apache-2.0" and data["library_name"] == "wavego"
    for key in ("tags", "datasets", "metrics"):
        assert isinstance(data[key], list) and data[key], key
    for heading in ("## Measured figures", "## Intended use and limits", "## Load it"):
        assert heading in card.text


@pytest.mark.parametrize("folder", CHECKPOINTS, ids=[p.name for p in CHECKPOINTS])
def test_card_training_facts_are_the_manifests(folder: Path) -> None:
    text = (folder / "README.md").read_text()
    facts = _training(folder)
    if "command" in facts:
        assert f"```\n{facts['command']}\n```" in text
        assert f"seed: {facts['seed']};" in text
    else:  # the risk artifact: its command lives in the generated calibration.md
        assert "(calibration.md)" in text and (folder / "calibration.md").is_file()
    if facts["n_params"] is not None:
        assert f"({facts['n_params']:,} parameters" in text


@pytest.mark.parametrize("folder", CHECKPOINTS, ids=[p.name for p in CHECKPOINTS])
def test_every_measured_figure_is_in_the_doc_it_cites(folder: Path) -> None:
    text = (folder / "README.md").read_text()
    section = text.split("## Measured figures", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "](" in r]
    assert rows
    for row in rows:
        value, source = (c.strip() for c in row.strip("|").split(" | ")[1:3])
        doc = (folder / re.search(r"\]\(([^)]+)\)", source).group(1)).resolve()  # type: ignore[union-attr]
        doc_text = doc.read_text()
        for number in NUMBER.findall(value):
            assert number in doc_text, f"{folder.name}: {number} ({value}) not in {doc.name}"


@pytest.mark.parametrize(("name", "kind"), [("predictor", "predictor"), ("nwm_cem", "baseline"),
                                            ("goal_head", "goal_head"), ("risk", "risk")])
def test_from_pretrained_loads_a_local_folder_offline(name: str, kind: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    ck = hub.WaveGoCheckpoint.from_pretrained(ROOT / "checkpoints" / name)
    assert ck.kind == kind and ck.folder == ROOT / "checkpoints" / name


def test_from_pretrained_resolves_a_hub_id_from_the_local_cache(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The hub's cache layout (models--owner--name/snapshots/<rev>, refs/main), no network."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    repo = tmp_path / "models--someone--wavego-goal-head"
    shutil.copytree(ROOT / "checkpoints" / "goal_head", repo / "snapshots" / "0123abcd")
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text("0123abcd")
    ck = hub.WaveGoCheckpoint.from_pretrained("someone/wavego-goal-head", cache_dir=tmp_path)
    assert ck.kind == "goal_head" and ck.loaded[0].__class__.__name__ == "GoalHead"


def test_save_pretrained_keeps_the_card_and_reloads(tmp_path: Path) -> None:
    ck = hub.WaveGoCheckpoint.from_pretrained(ROOT / "checkpoints" / "goal_head")
    ck.save_pretrained(tmp_path / "copy")
    card = (ROOT / "checkpoints" / "goal_head" / "README.md").read_text()
    assert (tmp_path / "copy" / "README.md").read_text() == card
    assert hub.WaveGoCheckpoint.from_pretrained(tmp_path / "copy").kind == "goal_head"


def test_a_folder_without_a_manifest_is_refused(tmp_path: Path) -> None:
    with pytest.raises(hub.InvalidValue, match=r"manifest\.json"):
        hub.WaveGoCheckpoint.from_pretrained(tmp_path)
