"""The resumable training state on disk, shared by the predictor's and the baselines' trainers.

``OUT/train_state/state.json`` names one ``state-<step>.safetensors`` (model, optional EMA
target, optimiser slots, torch generator) with its sha256 and holds the rest as JSON (step,
wall time, config, optimiser param groups, numpy generator state, loss histories). The JSON
is replaced atomically after the tensors are written, then older tensor files are removed,
so an interruption at any point leaves one consistent state.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from wavego.predictor.checkpoint import read_safetensors, write_safetensors, write_text

STATE_DIR, STATE_JSON = "train_state", "state.json"


class _Target(Protocol):
    def state_dict(self) -> dict[str, Any]: ...
    def load_state_dict(self, state: dict[str, Any]) -> Any: ...


class Resumable(Protocol):
    """What a trainer's state holds (`TrainState`, the baselines' state)."""

    opt: torch.optim.Optimizer
    gen: torch.Generator
    rng: np.random.Generator
    step: int
    wall_s: float
    history: list[dict[str, float]]
    val_history: list[dict[str, float]]

    @property
    def model(self) -> nn.Module: ...

    @property
    def target(self) -> _Target | None: ...


def save_state_files(folder: Path, st: Resumable, config: dict[str, Any]) -> None:
    """Write ``st`` (and the ``config`` it was trained with) into ``folder/train_state``."""
    d = folder / STATE_DIR
    d.mkdir(parents=True, exist_ok=True)
    tensors: dict[str, torch.Tensor] = {f"model.{k}": v for k, v in st.model.state_dict().items()}
    if st.target is not None:
        tensors.update({f"target.{k}": v for k, v in st.target.state_dict().items()})
    osd = st.opt.state_dict()
    for idx, slots in osd["state"].items():
        for key, val in slots.items():
            tensors[f"optim.{idx}.{key}"] = torch.as_tensor(val)
    tensors["rng.torch"] = st.gen.get_state()
    name = f"state-{st.step:07d}.safetensors"
    sha = write_safetensors(d / name, tensors)
    meta = {"file": name, "sha256": sha, "step": st.step, "wall_s": st.wall_s,
            "config": config, "param_groups": osd["param_groups"],
            "rng_numpy": st.rng.bit_generator.state, "history": st.history,
            "val_history": st.val_history}
    write_text(d / STATE_JSON, json.dumps(meta))
    for old in d.glob("state-*.safetensors"):  # the JSON now names the new file
        if old.name != name:
            old.unlink()


def read_state_files(folder: Path) -> tuple[dict[str, Any], dict[str, torch.Tensor]] | None:
    """(meta, tensors) of ``folder/train_state``, or None when there is no state."""
    path = folder / STATE_DIR / STATE_JSON
    if not path.is_file():
        return None
    meta: dict[str, Any] = json.loads(path.read_text())
    return meta, read_safetensors(folder / STATE_DIR / meta["file"], meta["sha256"])


def restore_state(st: Resumable, meta: dict[str, Any], tensors: dict[str, torch.Tensor]
                  ) -> None:
    """Load what `save_state_files` wrote into a fresh state of the same config."""
    st.model.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
    if st.target is not None:
        st.target.load_state_dict({k[7:]: v for k, v in tensors.items()
                                   if k.startswith("target.")})
    slots: dict[int, dict[str, torch.Tensor]] = {}
    for k, v in tensors.items():
        if k.startswith("optim."):
            _, idx, key = k.split(".", 2)
            slots.setdefault(int(idx), {})[key] = v
    groups = meta["param_groups"]
    for g in groups:
        g["betas"] = tuple(g["betas"])
    st.opt.load_state_dict({"state": slots, "param_groups": groups})
    st.gen.set_state(tensors["rng.torch"])
    st.rng.bit_generator.state = meta["rng_numpy"]
    st.step, st.wall_s = int(meta["step"]), float(meta["wall_s"])
    st.history, st.val_history = meta["history"], meta["val_history"]
