"""`Batch` (numpy, the data contract) -> torch tensors for the model and the losses."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from wavego.predictor.batch import Batch
from wavego.predictor.encoding import CONTEXT_FIELDS, model_arrays
from wavego.predictor.model import ModelInputs


class Targets(NamedTuple):
    """What the losses compare against (j = 1..H)."""

    action: Tensor  # float32 (B, H, 4) expert labels for t .. t+H-1 (physical units)
    mode: Tensor  # int64 (B, H)
    future_rgb: Tensor  # uint8 (B, H, S, S, 3) observations at t+1 .. t+H
    future_depth: Tensor  # float32 (B, H, S, S)
    future_lidar: Tensor  # float32 (B, H, N)
    valid: Tensor  # bool (B, H)
    displacement: Tensor  # float32 (B, 4) true next-node / goal offsets, m
    displacement_valid: Tensor  # bool (B, 2)
    weight: Tensor  # float32 (B,)


def _t(a: np.ndarray, dtype: torch.dtype) -> Tensor:
    return torch.from_numpy(np.ascontiguousarray(a)).to(dtype)


def input_tensors(arrays: dict[str, np.ndarray]) -> ModelInputs:
    """`encoding.model_arrays` output -> `ModelInputs` (no copy, no cast: those are done)."""
    return ModelInputs(**{k: torch.from_numpy(arrays[k]) for k in ModelInputs._fields})


def batch_inputs(b: Batch) -> ModelInputs:
    """The model's inputs of a training batch, through the encoding run time uses."""
    return input_tensors(model_arrays({k: getattr(b, k) for k in CONTEXT_FIELDS}))


def batch_targets(b: Batch) -> Targets:
    return Targets(
        action=_t(b.target_action, torch.float32),
        mode=_t(b.target_mode, torch.int64),
        future_rgb=_t(b.future_rgb, torch.uint8),
        future_depth=_t(b.future_depth, torch.float32),
        future_lidar=_t(b.future_lidar, torch.float32),
        valid=_t(b.valid, torch.bool),
        displacement=_t(b.displacement, torch.float32),
        displacement_valid=_t(b.displacement_valid, torch.bool),
        weight=_t(b.weight, torch.float32),
    )
