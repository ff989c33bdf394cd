"""The resumable training state and the training loop, shared by the predictor's and the
baselines' trainers (each supplies its own step, validation and checkpoint writer).

``OUT/train_state/state.json`` names one ``state-<step>.safetensors`` (model, optional EMA
target, optimiser slots, torch generator) with its sha256 and holds the rest as JSON (step,
wall time, config, optimiser param groups, numpy generator state, loss histories). The JSON
is replaced atomically after the tensors are written, then older tensor files are removed,
so an interruption at any point leaves one consistent state.

`run_loop` steps a state to its budget: loss windows averaged every ``log_every`` steps,
validation every ``val_every`` (not counted as training time), state files every
``ckpt_every``, a progress bar; `load_matching` resumes only a state of the same config;
`manifest_record` is what both trainers' manifests record about the run.

**Which weights ship: the best held-out validation, one rule for every method.** At the
7,500-step budget the baselines' held-out action NLL climbed from ~8–9 (steps 2.5k–4.5k) to
26–34 while the training NLL fell, so the last step is not what a run should ship.
`BestWeights` keeps, in ``train_state/best.safetensors``, the weights of the validation with
the lowest `selection_key` — the held-out action NLL where the method has an action head,
its total held-out loss otherwise (NWM + CEM) — with that step and value in the file's
metadata; the finished checkpoint is those weights (the last step's when no validation ran),
and the manifest's ``selected`` says which step, which figure and its value. The rule is
fixed in code, before any closed-loop run, and the same for the main predictor and every
baseline.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np
import torch
from safetensors import safe_open
from torch import nn
from tqdm import tqdm

from wavego.errors import ConfigError
from wavego.predictor.checkpoint import read_safetensors, write_safetensors, write_text

STATE_DIR, STATE_JSON = "train_state", "state.json"
BEST_FILE = "best.safetensors"  # in STATE_DIR: the weights of the best validation so far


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


S = TypeVar("S", bound=Resumable)


def load_matching(folder: Path, same_config: Callable[[dict[str, Any]], bool],
                  fresh: Callable[[], S]) -> S | None:
    """The interrupted run's state in ``folder`` restored into ``fresh()``; None when there is
    none; `ConfigError` when it was trained with another config (``same_config`` says)."""
    found = read_state_files(folder)
    if found is None:
        return None
    meta, tensors = found
    if not same_config(meta["config"]):
        raise ConfigError("config", str(folder / STATE_DIR / STATE_JSON), "differs from the "
                          "config of the interrupted run; resume with the same config or start "
                          "a fresh --out")
    st = fresh()
    restore_state(st, meta, tensors)
    return st


def remove_state(folder: Path) -> None:
    """Delete ``folder/train_state`` (after the checkpoint is written)."""
    for f in (folder / STATE_DIR).glob("*"):
        f.unlink()
    (folder / STATE_DIR).rmdir()


@dataclass(frozen=True)
class LoopSpec:
    steps: int
    batch_size: int
    log_every: int
    val_every: int
    ckpt_every: int


@dataclass(frozen=True)
class LoopOutcome:
    done: bool
    final_train: dict[str, float]  # the last logged window's mean losses
    final_val: dict[str, float]  # the last validation (with its step)
    samples_per_s: float


def _mean(rows: list[dict[str, float]]) -> dict[str, float]:
    keys = rows[0].keys() if rows else ()
    return {k: float(np.mean([r[k] for r in rows])) for k in keys}


def run_loop(st: S, spec: LoopSpec, *, step: Callable[[], dict[str, float]],
             validate: Callable[[], dict[str, float]] | None, save: Callable[[], None],
             desc: str, progress: bool = True,
             postfix: Callable[[dict[str, float]], dict[str, str]] | None = None,
             on_step: Callable[[S], None] | None = None,
             stop_after: int | None = None,
             on_validate: Callable[[dict[str, float]], None] | None = None) -> LoopOutcome:
    """Call ``step`` until ``st.step`` reaches ``spec.steps`` (or ``stop_after``);
    ``on_validate`` gets each validation row (with its step) as it is made."""
    window: list[dict[str, float]] = []
    bar = tqdm(total=spec.steps, initial=st.step, disable=not progress, unit="step",
               desc=desc, dynamic_ncols=True)
    t_last = time.perf_counter()
    while st.step < spec.steps:
        window.append(step())
        now = time.perf_counter()
        st.wall_s += now - t_last
        t_last = now
        bar.update(1)
        if st.step % spec.log_every == 0 or st.step == spec.steps:
            row = {"step": float(st.step), **_mean(window)}
            st.history.append(row)
            window = []
            bar.set_postfix(postfix(row) if postfix else {"loss": f"{row['loss']:.3f}"})
        if validate is not None and (st.step % spec.val_every == 0 or st.step == spec.steps):
            st.val_history.append({"step": float(st.step), **validate()})
            if on_validate is not None:
                on_validate(st.val_history[-1])
            t_last = time.perf_counter()  # validation time is not training time
        if st.step % spec.ckpt_every == 0 or st.step == spec.steps:
            save()
            t_last = time.perf_counter()
        if on_step is not None:
            on_step(st)
        if stop_after is not None and st.step >= stop_after:
            break
    bar.close()
    final = {k: v for k, v in st.history[-1].items() if k != "step"} if st.history else {}
    last_val = dict(st.val_history[-1]) if st.val_history else {}
    sps = st.step * spec.batch_size / max(st.wall_s, 1e-9)
    return LoopOutcome(st.step >= spec.steps, final, last_val, sps)


def manifest_record(st: Resumable, spec: LoopSpec, out: LoopOutcome, *, seed: int,
                    threads: int, n_params: int, loss_terms: list[str]) -> dict[str, Any]:
    """What a finished run's manifest records about its training."""
    return {"seed": seed, "steps": st.step, "batch_size": spec.batch_size,
            "samples_seen": st.step * spec.batch_size, "wall_s": round(st.wall_s, 1),
            "samples_per_s": round(out.samples_per_s, 1), "final_train": out.final_train,
            "final_val": out.final_val, "n_params": n_params, "torch": torch.__version__,
            "threads": threads, "machine": platform.processor() or platform.machine(),
            "loss_terms": loss_terms}


def selection_key(row: dict[str, float]) -> str:
    """The held-out figure a run's weights are chosen by: the action NLL ("action") where the
    method has an action head, else its total loss ("loss")."""
    return "action" if "action" in row else "loss"


@dataclass(frozen=True)
class Selected:
    """Which weights a finished run shipped (the manifest's ``selected``)."""

    step: int
    key: str | None  # None: no validation ran, the last step ships
    value: float | None

    def record(self) -> dict[str, Any]:
        rule = ("lowest held-out " + ("action NLL" if self.key == "action" else "total loss")
                if self.key is not None else "last step (no held-out validation)")
        return {"rule": rule, "key": self.key, "step": self.step, "value": self.value}


class BestWeights:
    """The weights of the best validation of a run so far (see the module docstring)."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / STATE_DIR / BEST_FILE

    def current(self) -> Selected | None:
        """Step, key and value of the kept weights (None when nothing is kept)."""
        if not self.path.is_file():
            return None
        with safe_open(str(self.path), framework="pt") as f:
            meta = f.metadata() or {}
        return Selected(int(meta["step"]), meta["key"], float(meta["value"]))

    def offer(self, model: nn.Module, row: dict[str, float]) -> None:
        """Keep ``model``'s weights if ``row`` (a validation) beats the kept one."""
        key = selection_key(row)
        value = float(row[key])
        kept = self.current()
        if not np.isfinite(value) or (kept is not None and kept.key == key
                                      and kept.value is not None and value >= kept.value):
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_safetensors(self.path, dict(model.state_dict()),
                          {"step": str(int(row["step"])), "key": key, "value": repr(value)})

    def restore(self, model: nn.Module, last_step: int) -> Selected:
        """Load the kept weights into ``model`` (the last step's stay when none is kept)."""
        kept = self.current()
        if kept is None:
            return Selected(last_step, None, None)
        model.load_state_dict(read_safetensors(self.path, None))
        return kept
