"""Baseline checkpoints: the predictor's format with the method recorded.

A folder ``model.safetensors`` + ``config.json`` (`BaselineConfig`) + ``manifest.json``
(format tag, method, sha256 of both files, parameter count, training record). Loading checks
both hashes and refuses a mismatch, a pickle, or a folder of another method; the weights go
through `wavego.predictor.checkpoint.read_safetensors` (never unpickled) and `load_weights`
(a tensor that does not fit the config or holds NaN/inf is refused, named).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from torch import nn

from wavego import _json, paths
from wavego._atomic import sha256_file
from wavego.baselines.config import BaselineConfig
from wavego.baselines.registry import baseline_model
from wavego.predictor.checkpoint import (
    CheckpointError,
    fit_problem,
    load_weights,
    read_safetensors,
    write_safetensors,
    write_text,
)
from wavego.predictor.model import n_params

FORMAT = "wavego-baseline"
VERSION = 1
WEIGHTS, CONFIG, MANIFEST = "model.safetensors", "config.json", "manifest.json"


@dataclass(frozen=True)
class BaselineCheckpoint:
    model: nn.Module  # eval mode
    config: BaselineConfig
    manifest: dict[str, Any]

    @property
    def method(self) -> str:
        return self.config.method


def save_baseline(out: str | Path, model: nn.Module, config: BaselineConfig,
                  record: dict[str, Any] | None = None) -> Path:
    """Write the checkpoint folder ``out``; the manifest is written last."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    files = {
        WEIGHTS: write_safetensors(folder / WEIGHTS, dict(model.state_dict()),
                                   metadata={"format": FORMAT, "method": config.method}),
        CONFIG: write_text(folder / CONFIG, config.to_json()),
    }
    manifest = {"format": FORMAT, "version": VERSION, "method": config.method, "files": files,
                "n_params": n_params(model), "training": record or {}}
    write_text(folder / MANIFEST, json.dumps(manifest, indent=2, sort_keys=True))
    return folder


def load_baseline(path: str | Path, method: str | None = None) -> BaselineCheckpoint:
    """The model of a baseline checkpoint folder after every hash check.

    ``method``: when given, a checkpoint of another method is refused. A default name
    (`wavego.paths.DEFAULTS`) is opened under the project home.
    """
    folder = paths.locate(path)
    mpath = folder / MANIFEST
    if not mpath.is_file():
        raise CheckpointError(folder, f"no {MANIFEST}: not a baseline checkpoint folder")
    try:
        manifest: Any = _json.loads(mpath.read_bytes())
    except _json.JsonError as err:  # not UTF-8, malformed, too deep, a huge integer
        raise CheckpointError(mpath, f"malformed manifest JSON: {err}") from None
    if not isinstance(manifest, dict):
        raise CheckpointError(mpath, f"the manifest is a JSON {type(manifest).__name__}, "
                                     "not an object")
    if manifest.get("format") != FORMAT or manifest.get("version") != VERSION:
        raise CheckpointError(mpath, f"format {manifest.get('format')!r} version "
                                     f"{manifest.get('version')!r}; expected {FORMAT!r} {VERSION}")
    files = manifest.get("files")
    if not isinstance(files, dict) or set(files) != {WEIGHTS, CONFIG}:
        raise CheckpointError(mpath, f"'files' must hash exactly {WEIGHTS} and {CONFIG}")
    if not all(isinstance(v, str) for v in files.values()):
        raise CheckpointError(mpath, "'files' must map each file to its sha256 as a string")
    cpath = folder / CONFIG
    if not cpath.is_file() or sha256_file(cpath) != files[CONFIG]:
        raise CheckpointError(cpath, "missing or sha256 mismatch with the manifest; refusing")
    try:
        config = BaselineConfig.from_json(cpath.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise CheckpointError(cpath, f"not a valid baseline config: {err}") from None
    if method is not None and config.method != method:
        raise CheckpointError(folder, f"holds method {config.method!r}, expected {method!r}")
    state = read_safetensors(folder / WEIGHTS, files[WEIGHTS])
    builder = baseline_model(config.method)
    problem = fit_problem(lambda: builder.build(config, 0), state)  # before any allocation
    if problem is not None:
        raise CheckpointError(folder / WEIGHTS, problem)
    model = builder.build(config, 0)
    load_weights(folder / WEIGHTS, model, state)  # CheckpointError naming a misfit/NaN tensor
    model.eval()
    return BaselineCheckpoint(model, config, manifest)
