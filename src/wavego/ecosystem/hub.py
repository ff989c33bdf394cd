"""The shipped checkpoints in the Hugging Face hub layout, loaded with no network.

    from wavego.ecosystem.hub import WaveGoCheckpoint
    ck = WaveGoCheckpoint.from_pretrained("checkpoints/predictor")   # a local folder
    ck = WaveGoCheckpoint.from_pretrained("you/wavego-predictor", local_files_only=True)
    ck.kind, ck.loaded                                               # "predictor", Checkpoint

Every folder under ``checkpoints/`` is already a hub repository: ``README.md`` (the model card,
with its metadata block), ``config.json`` and the weights as safetensors, plus our
``manifest.json`` of sha256 hashes. `WaveGoCheckpoint` is a `huggingface_hub.ModelHubMixin`:
``from_pretrained`` takes a folder (never touching the network) or a hub id, which resolves
through ``snapshot_download`` (``local_files_only=True`` or ``HF_HUB_OFFLINE=1``: from the
local cache only); either way the folder then goes through the project's own loader, so every
hash is checked and nothing is unpickled. ``save_pretrained`` copies the folder, its card
included (the mixin writes a generic card only where a folder has none).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from wavego import _json
from wavego.errors import DependencyNotInstalled, InvalidValue

try:
    from huggingface_hub import ModelHubMixin, snapshot_download
except ImportError as _exc:  # the hub extra is optional; the loaders below are not
    raise DependencyNotInstalled("huggingface_hub", "hub",
                                 "loading in the hub layout") from _exc

CARD = "README.md"
# manifest "format" -> the kind of checkpoint (each has its own loader, hash checks included)
KINDS: dict[str, str] = {"wavego-predictor": "predictor", "wavego-baseline": "baseline",
                         "wavego-goal-head": "goal_head", "wavego-risk/1": "risk"}


def checkpoint_kind(folder: Path) -> str:
    """The kind of the checkpoint folder, from its manifest's ``format``."""
    path = folder / "manifest.json"
    if not path.is_file():
        raise InvalidValue("folder", str(folder), "holds no manifest.json: not a checkpoint")
    fmt = _json.loads(path.read_bytes()).get("format")
    if fmt not in KINDS:
        raise InvalidValue("manifest.format", fmt, f"expected one of {sorted(KINDS)}")
    return KINDS[fmt]


def load_folder(folder: Path) -> tuple[str, Any]:
    """``(kind, loaded)``: the folder through the project's loader of its kind."""
    kind = checkpoint_kind(folder)
    if kind == "predictor":
        from wavego.predictor.checkpoint import load_checkpoint

        return kind, load_checkpoint(folder)
    if kind == "baseline":
        from wavego.baselines.checkpoint import load_baseline

        return kind, load_baseline(folder)
    if kind == "goal_head":
        from wavego.predictor import goal_head

        return kind, goal_head.load(folder)
    from wavego.risk.artifact import load_risk_artifact

    return kind, load_risk_artifact(folder)


class WaveGoCheckpoint(ModelHubMixin, library_name="wavego", license="apache-2.0",
                       repo_url="https://github.com/wavego/wavego",
                       tags=["robotics", "navigation", "world-model", "mujoco"]):
    """One shipped checkpoint: ``kind`` (predictor, baseline, goal_head, risk), ``loaded``
    (what the project's loader returns) and the ``folder`` it came from."""

    def __init__(self, kind: str, loaded: Any, folder: Path) -> None:
        self.kind, self.loaded, self.folder = kind, loaded, folder

    @classmethod
    def _from_pretrained(cls, *, model_id: str, revision: str | None, cache_dir: Any,
                         force_download: bool, local_files_only: bool, token: Any,
                         **model_kwargs: Any) -> WaveGoCheckpoint:
        folder = Path(model_id)
        if not folder.is_dir():
            folder = Path(snapshot_download(
                repo_id=model_id, revision=revision, cache_dir=cache_dir,
                force_download=force_download, token=token,
                local_files_only=local_files_only or _offline()))
        kind, loaded = load_folder(folder)
        return cls(kind, loaded, folder)

    def _save_pretrained(self, save_directory: Path) -> None:
        save_directory.mkdir(parents=True, exist_ok=True)
        for f in sorted(self.folder.iterdir()):
            if f.is_file():
                shutil.copy2(f, save_directory / f.name)


def _offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")
