"""Frozen, validated configuration of the world–action predictor: model, loss weights, trainer.

Every field is checked in ``__post_init__``; an error names the field and quotes the value.
`TrainConfig.to_json` / `TrainConfig.from_json` round-trip exactly (tuples come back as
tuples), so a checkpoint's JSON rebuilds the same model.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from wavego import _json
from wavego.errors import ConfigError
from wavego.predictor.batch import ACTION_DIM, HISTORY, LANG_LEN
from wavego.types import HORIZON


def _pos_int(name: str, value: Any, lo: int = 1) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(name, value, f"must be an integer >= {lo}")


def _pos_float(name: str, value: Any, allow_zero: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ConfigError(name, value, "must be a finite number " + (">= 0" if allow_zero
                                                                      else "> 0"))


@dataclass(frozen=True)
class ModelConfig:
    """Shape of W_θ. Images are average-pooled by ``image_downsample`` inside the model."""

    image_size: int = 64  # S of the dataset's square images
    image_downsample: int = 2  # 64 -> 32 before the conv trunk (speed; see model docstring)
    conv_channels: tuple[int, ...] = (24, 48, 96)  # one stride-2 3x3 conv each
    lidar_beams: int = 360
    lidar_sectors: int = 36  # LiDAR min-pooled into this many equal sectors
    lidar_max_range: float = 8.0  # m, normalises LiDAR
    depth_max: float = 10.0  # m, normalises depth
    history: int = HISTORY  # h: T = h + 1 observations
    horizon: int = HORIZON
    latent_dim: int = 32  # D of z (the per-observation latent the future loss predicts)
    d_model: int = 96  # token width of the fusion
    n_heads: int = 4
    fusion_layers: int = 2
    mlp_ratio: int = 2
    motion_dim: int = 64  # μ_t ∈ R^64 (eq:motion-token)
    motion_hidden: int = 128
    tracking_dim: int = 0  # τ features per history step (0: none supplied)
    vocab_size: int = 64  # language token ids (0 = padding; `language.VOCAB` has 27)
    lang_len: int = LANG_LEN
    head_hidden: int = 192
    ensemble: int = 5  # latent heads; disagreement = their variance
    ensemble_hidden: int = 64
    inverse_hidden: int = 128
    action_std_min: float = 0.02  # σ floor in normalised action units
    # chunk-level mixture of the action head: M whole-chunk Gaussians and their weights (the
    # expert's turn-left-or-right choices are multimodal; one Gaussian averages them to ~0)
    action_modes: int = 1
    # route memory (issue 15): the next node of c_t as a context token and in the pooled
    # vector the heads read (False: the architecture of the checkpoints before it, which
    # then keep loading unchanged; their configs have no such field)
    node_input: bool = False
    # the paper's auxiliary "target displacement" head: the next node's and the goal's
    # true (dx, dy) in the body frame, predicted from the fused context
    displacement_head: bool = False
    # a_norm = (a - action_offset) / action_scale for (vx, vy, wz, posture)
    action_offset: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.27)
    action_scale: tuple[float, float, float, float] = (1.5, 0.4, 1.5, 0.1)
    # proprio (vx, vy, wz, body_height, roll, pitch) normalisation
    proprio_offset: tuple[float, ...] = (0.0, 0.0, 0.0, 0.27, 0.0, 0.0)
    proprio_scale: tuple[float, ...] = (1.5, 0.4, 1.5, 0.1, 0.2, 0.2)

    def __post_init__(self) -> None:
        for name in ("image_size", "image_downsample", "lidar_beams", "lidar_sectors",
                     "horizon", "latent_dim", "d_model", "n_heads", "fusion_layers", "mlp_ratio",
                     "motion_dim", "motion_hidden", "vocab_size", "lang_len", "head_hidden",
                     "ensemble", "ensemble_hidden", "inverse_hidden", "action_modes"):
            _pos_int(name, getattr(self, name))
        _pos_int("history", self.history, lo=1)
        _pos_int("tracking_dim", self.tracking_dim, lo=0)
        for name in ("node_input", "displacement_head"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(name, getattr(self, name), "must be true or false")
        for name in ("lidar_max_range", "depth_max", "action_std_min"):
            _pos_float(name, getattr(self, name))
        if not self.conv_channels or any(
            isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in self.conv_channels
        ):
            raise ConfigError("conv_channels", self.conv_channels, "must be positive integers")
        side = self.image_size // self.image_downsample
        if self.image_size % self.image_downsample or side % (2 ** len(self.conv_channels)):
            raise ConfigError("image_downsample", self.image_downsample,
                              f"image_size {self.image_size} / downsample must be divisible by "
                              f"2**{len(self.conv_channels)} (one stride-2 conv per channel)")
        if self.lidar_beams % self.lidar_sectors:
            raise ConfigError("lidar_sectors", self.lidar_sectors,
                              f"must divide lidar_beams={self.lidar_beams}")
        if self.d_model % self.n_heads:
            raise ConfigError("n_heads", self.n_heads, f"must divide d_model={self.d_model}")
        if self.horizon != HORIZON:
            raise ConfigError("horizon", self.horizon, f"the executor expects H={HORIZON}")
        if self.ensemble < 2:
            raise ConfigError("ensemble", self.ensemble, "disagreement needs >= 2 latent heads")
        for name, n in (("action_offset", ACTION_DIM), ("action_scale", ACTION_DIM),
                        ("proprio_offset", 6), ("proprio_scale", 6)):
            value = getattr(self, name)
            if len(value) != n or not all(math.isfinite(float(v)) for v in value):
                raise ConfigError(name, value, f"must be {n} finite numbers")
        for name in ("action_scale", "proprio_scale"):
            if any(float(v) <= 0 for v in getattr(self, name)):
                raise ConfigError(name, getattr(self, name), "scales must be positive")

    @property
    def steps(self) -> int:
        """T = h + 1 observations in the history."""
        return self.history + 1

    @property
    def grid(self) -> int:
        """Side of the conv trunk's output feature map."""
        return self.image_size // self.image_downsample // (1 << len(self.conv_channels))


@dataclass(frozen=True)
class LossWeights:
    """λ of eq:loss, plus the auxiliary cue objectives (§Multimodal Context)."""

    future: float = 1.0
    inverse: float = 0.5
    action: float = 1.0
    mode: float = 1.0
    consistency: float = 0.1
    aux: float = 0.2
    variance: float = 0.0  # anti-collapse hinge on the latent's spread (0: off, as trained v1)
    displacement: float = 0.0  # target displacement (needs `ModelConfig.displacement_head`)

    def __post_init__(self) -> None:
        for f in fields(self):
            _pos_float(f.name, getattr(self, f.name), allow_zero=True)


@dataclass(frozen=True)
class TrainConfig:
    """The trainer: optimisation, EMA target encoder, validation, checkpointing, threads."""

    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossWeights = field(default_factory=LossWeights)
    seed: int = 0
    steps: int = 4000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 0.01
    warmup_steps: int = 200
    grad_clip: float = 1.0
    ema_decay: float = 0.99  # target encoder of the future-latent loss
    future_steps: int = 8  # future observations encoded per sample per step (<= horizon)
    val_fraction: float = 0.1  # fraction of scenes held out for validation
    val_every: int = 250
    val_batches: int = 4
    ckpt_every: int = 250  # resumable training-state checkpoint period (steps)
    log_every: int = 25
    num_threads: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.model, ModelConfig):
            raise ConfigError("model", type(self.model).__name__, "must be a ModelConfig")
        if not isinstance(self.loss, LossWeights):
            raise ConfigError("loss", type(self.loss).__name__, "must be LossWeights")
        _pos_int("seed", self.seed, lo=0)
        for name in ("steps", "batch_size", "val_every", "val_batches", "ckpt_every",
                     "log_every", "num_threads", "future_steps"):
            _pos_int(name, getattr(self, name))
        _pos_int("warmup_steps", self.warmup_steps, lo=0)
        for name in ("lr", "grad_clip"):
            _pos_float(name, getattr(self, name))
        _pos_float("weight_decay", self.weight_decay, allow_zero=True)
        if not (isinstance(self.ema_decay, float) and 0.0 <= self.ema_decay < 1.0):
            raise ConfigError("ema_decay", self.ema_decay, "must be a float in [0, 1)")
        if not (isinstance(self.val_fraction, float) and 0.0 < self.val_fraction < 1.0):
            raise ConfigError("val_fraction", self.val_fraction, "must be a float in (0, 1)")
        if self.ckpt_every % self.log_every:
            raise ConfigError("ckpt_every", self.ckpt_every,
                              f"must be a multiple of log_every={self.log_every} (exact resume)")
        if self.loss.displacement > 0 and not self.model.displacement_head:
            raise ConfigError("loss.displacement", self.loss.displacement,
                              "needs model.displacement_head = true")
        if self.future_steps > self.model.horizon:
            raise ConfigError("future_steps", self.future_steps,
                              f"must be <= horizon={self.model.horizon}")

    # ------------------------------------------------------------ JSON

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, raw: Any) -> TrainConfig:
        if not isinstance(raw, dict):
            raise ConfigError("config", type(raw).__name__, "must be a JSON object")
        raw = dict(raw)
        model = _build(ModelConfig, raw.pop("model", {}), "model")
        loss = _build(LossWeights, raw.pop("loss", {}), "loss")
        out: TrainConfig = _build(cls, raw, "", model=model, loss=loss)
        return out

    @classmethod
    def from_json(cls, text: str) -> TrainConfig:
        try:
            raw = _json.loads(text)
        except _json.JsonError as err:  # malformed, nested too deeply, a huge integer
            raise ConfigError("config", str(err), "is not valid JSON") from None
        return cls.from_dict(raw)

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        return cls.from_json(Path(path).read_text())


def _build(kind: Any, raw: Any, prefix: str, **extra: Any) -> Any:
    """``kind(**raw)`` with unknown keys refused and lists turned back into tuples."""
    if not isinstance(raw, dict):
        raise ConfigError(prefix or "config", type(raw).__name__, "must be a JSON object")
    known = {f.name for f in fields(kind)}
    for key in raw:
        if key not in known:
            raise ConfigError(f"{prefix}.{key}" if prefix else key, raw[key], "unknown field")
    args = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    return kind(**args, **extra)
