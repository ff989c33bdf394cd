"""Predictor checkpoints: safetensors weights + JSON config + a manifest of sha256 hashes.

A checkpoint is a folder::

    model.safetensors   the model's state dict (float32), safetensors format
    config.json         the `TrainConfig` that built it (`TrainConfig.to_json`)
    manifest.json       format tag, sha256 of each file above, parameter count, and the
                        training record (command, seed, data size, wall time, losses ...)

`load_checkpoint` recomputes every hash and refuses a mismatch, and refuses anything that
is not a safetensors file (a pickle, a ``torch.save`` zip, a ``.pt``) with a clear error, and
weights that do not fit the config or hold NaN/inf (`load_weights`, naming the tensor).
Nothing here ever unpickles: no ``torch.load``. `read_safetensors` is the single place a
weights file is opened, so the training-state files share the same checks.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from wavego import _atomic, _json, paths
from wavego._atomic import sha256_file
from wavego.errors import WaveGoError
from wavego.predictor.config import TrainConfig
from wavego.predictor.model import WorldActionModel, n_params

FORMAT = "wavego-predictor"
VERSION = 1
WEIGHTS, CONFIG, MANIFEST = "model.safetensors", "config.json", "manifest.json"
_PICKLE_SUFFIXES = (".pt", ".pth", ".pkl", ".pickle", ".ckpt", ".bin", ".tar")


class CheckpointError(WaveGoError, ValueError):
    """A checkpoint is missing, tampered with, or not in the safe format."""

    exit_code = 2  # the checkpoint the invocation names is unusable

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


def _sniff(path: Path) -> None:
    """Refuse a file that is not safetensors, naming what it looks like."""
    if path.suffix in _PICKLE_SUFFIXES:
        raise CheckpointError(path, f"refusing a '{path.suffix}' file: pickled checkpoints are "
                                    "never loaded; use a safetensors checkpoint folder")
    with open(path, "rb") as f:
        head = f.read(9)
    if len(head) == 9 and head[8:9] == b"{":  # u64 header length, then the JSON header
        return  # (a length byte of 0x80 is no pickle: test the safetensors layout first)
    if head[:1] == b"\x80" or head[:2] == b"PK":
        raise CheckpointError(path, "looks like a pickle / torch.save archive; refusing to load "
                                    "it (only safetensors weights are accepted)")
    if len(head) < 9 or head[8:9] != b"{":
        raise CheckpointError(path, "is not a safetensors file (bad header)")


def read_safetensors(path: Path, sha256: str | None) -> dict[str, torch.Tensor]:
    """Tensors of a safetensors file after the format sniff and, if given, the hash check."""
    if not path.is_file():
        raise CheckpointError(path, "file not found")
    _sniff(path)
    if sha256 is not None:
        got = sha256_file(path)
        if got != sha256:
            raise CheckpointError(path, f"sha256 mismatch: manifest says {sha256[:16]}..., file "
                                        f"is {got[:16]}... (tampered or corrupt); refusing")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(path, f"unreadable safetensors: {err}") from None


def weights_problem(state: Mapping[str, torch.Tensor],
                    want: Mapping[str, torch.Tensor]) -> str | None:
    """Why the tensors ``state`` must not be loaded into a model whose state dict is ``want``,
    naming the first offending tensor, or None: a shape other than the model's (the config
    and the weights disagree) or a NaN/inf value (a model that loads but never acts)."""
    for name, tensor in state.items():
        if name in want and tuple(tensor.shape) != tuple(want[name].shape):
            return (f"tensor {name!r} has shape {tuple(tensor.shape)}, the config's model "
                    f"wants {tuple(want[name].shape)}: the weights do not fit the config")
    for name, tensor in state.items():
        if tensor.is_floating_point() or tensor.is_complex():
            bad = int((~torch.isfinite(tensor)).sum())
            if bad:
                return (f"tensor {name!r} holds {bad} non-finite value(s) (NaN/inf) of "
                        f"{tensor.numel()}; refusing")
    return None


def fit_problem(build: Callable[[], nn.Module],
                state: Mapping[str, torch.Tensor]) -> str | None:
    """Why the model ``build()`` makes cannot take the tensors ``state``, before a byte of it
    is allocated: it is built on torch's meta device (shapes only, no memory, no random draws)
    and its tensors compared by name and shape. A config that asks for a model of any size
    the weights do not have is refused here, not by an allocation of 50 GB. None: it fits."""
    try:
        with torch.device("meta"):
            ghost = build()
    except (RuntimeError, ValueError, TypeError, OverflowError) as err:
        return f"the config's model cannot be built: {err}"
    want = ghost.state_dict()
    if set(state) != set(want):
        return (f"weights do not fit the config: missing {sorted(set(want) - set(state))[:3]}, "
                f"unexpected {sorted(set(state) - set(want))[:3]}")
    for name, tensor in state.items():
        if tuple(tensor.shape) != tuple(want[name].shape):
            return (f"tensor {name!r} has shape {tuple(tensor.shape)}, the config's model "
                    f"wants {tuple(want[name].shape)}: the weights do not fit the config")
    return None


def load_weights(path: Path, model: nn.Module, state: Mapping[str, torch.Tensor]) -> None:
    """Load ``state`` (read from the weights file ``path``) into ``model``: `CheckpointError`
    naming the tensor on a shape mismatch or a non-finite value (`weights_problem`), and
    naming what is missing or unexpected when the names differ."""
    problem = weights_problem(state, model.state_dict())
    if problem is not None:
        raise CheckpointError(path, problem)
    try:
        missing, unexpected = model.load_state_dict(state, strict=False)
    except RuntimeError as err:  # (shapes are checked above: whatever else torch refuses)
        raise CheckpointError(path, f"weights do not fit the config: {err}") from None
    if missing or unexpected:
        raise CheckpointError(path, f"weights do not fit the config: missing "
                                    f"{list(missing)[:3]}, unexpected {list(unexpected)[:3]}")


def write_safetensors(path: Path, tensors: dict[str, torch.Tensor],
                      metadata: dict[str, str] | None = None) -> str:
    """Write atomically (temp file + rename); returns the file's sha256."""
    clean = {k: v.detach().contiguous().clone() for k, v in tensors.items()}
    tmp = _tmp_path(path)
    save_file(clean, str(tmp), metadata=metadata)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    return sha256_file(path)


def write_text(path: Path, text: str) -> str:
    """Write atomically; returns the file's sha256."""
    _atomic.write_text(path, text)
    return sha256_file(path)


def _tmp_path(path: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    return Path(name)


@dataclass(frozen=True)
class Checkpoint:
    model: WorldActionModel
    config: TrainConfig
    manifest: dict[str, Any]


def save_checkpoint(out: str | Path, model: WorldActionModel, config: TrainConfig,
                    record: dict[str, Any] | None = None) -> Path:
    """Write the checkpoint folder ``out``; the manifest is written last."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    files = {
        WEIGHTS: write_safetensors(folder / WEIGHTS, dict(model.state_dict()),
                                   metadata={"format": FORMAT}),
        CONFIG: write_text(folder / CONFIG, config.to_json()),
    }
    manifest = {"format": FORMAT, "version": VERSION, "files": files,
                "n_params": n_params(model), "training": record or {}}
    write_text(folder / MANIFEST, json.dumps(manifest, indent=2, sort_keys=True))
    return folder


def read_manifest(folder: Path) -> dict[str, Any]:
    path = folder / MANIFEST
    if not path.is_file():
        raise CheckpointError(folder, f"no {MANIFEST}: not a predictor checkpoint folder")
    try:
        manifest: dict[str, Any] = _json.loads(path.read_bytes())
    except _json.JsonError as err:  # not UTF-8, malformed, too deep, a huge integer
        raise CheckpointError(path, f"malformed manifest JSON: {err}") from None
    if not isinstance(manifest, dict):
        raise CheckpointError(path, f"the manifest is a JSON {type(manifest).__name__}, "
                                    "not an object")
    if manifest.get("format") != FORMAT or manifest.get("version") != VERSION:
        raise CheckpointError(path, f"format {manifest.get('format')!r} version "
                                    f"{manifest.get('version')!r}; expected {FORMAT!r} {VERSION}")
    files = manifest.get("files")
    if not isinstance(files, dict) or set(files) != {WEIGHTS, CONFIG}:
        raise CheckpointError(path, f"'files' must hash exactly {WEIGHTS} and {CONFIG}")
    if not all(isinstance(v, str) for v in files.values()):
        raise CheckpointError(path, "'files' must map each file to its sha256 as a string")
    return manifest


def load_checkpoint(path: str | Path) -> Checkpoint:
    """The model (eval mode) of a checkpoint folder, after checking every hash.

    ``path`` is the folder or any file in it; a lone pickle file is refused. A default name
    (`wavego.paths.DEFAULTS`) is opened under the project home (`wavego.paths.locate`).
    """
    p = paths.locate(path)
    if p.is_file():
        if p.name not in (WEIGHTS, CONFIG, MANIFEST):
            _sniff(p)  # a stray .pt / pickle gets the clear refusal
        p = p.parent
    manifest = read_manifest(p)
    files: dict[str, str] = manifest["files"]
    cfg_path = p / CONFIG
    if not cfg_path.is_file() or sha256_file(cfg_path) != files[CONFIG]:
        raise CheckpointError(cfg_path, "missing or sha256 mismatch with the manifest; refusing")
    try:
        config = TrainConfig.from_json(cfg_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, TypeError, ValueError) as err:
        if isinstance(err, WaveGoError):
            raise
        raise CheckpointError(cfg_path, f"not a valid training config: {err}") from None
    state = read_safetensors(p / WEIGHTS, files[WEIGHTS])
    problem = fit_problem(lambda: WorldActionModel(config.model), state)
    if problem is not None:
        raise CheckpointError(p / WEIGHTS, problem)
    model = WorldActionModel(config.model)
    load_weights(p / WEIGHTS, model, state)
    model.eval()
    return Checkpoint(model, config, manifest)
