"""Terminal-event head ("goal recognizer"): P(the robot is in the goal region now).

The paper's predictor adaptation: "goal images and terminal-event annotations distinguish
reaching a visually similar location from completing the task". The main world–action model
has no goal head, so this small, separately trained network supplies the cue the built-in
reasoner reads from ``Prediction.extra["goal"][0]`` (`ReasonerContext.goal_cue`).

Label. Frame t of an episode is the observation the expert acted on at step t (frames = steps
+ 1). It is positive when the expert's phase at step t is TERMINAL (it came within
``goal_tolerance`` = 0.25 m of the goal, then turns to the goal image's heading, takes the
terminal posture and declares done). The final frame (after the last step) inherits the
last step's label. Everything else is a negative, many of them hard (the approach frames just
before the goal look almost like it).

Model. A siamese encoder shared by the current RGB and the goal RGB (both area-downsampled
inside to ``side`` x ``side``), fused as [f_a, f_g, f_a*f_g, |f_a - f_g|] with a small depth
branch of the current view (depth is optional at inference: it is dropped at random during
training and its presence flag is an input channel), then a conv, global average+max pooling
and an MLP to one logit. An affine calibration (a, b) of that logit is fitted after training
on held-out *training* scenes (Platt scaling on their natural frame distribution) and stored
as a buffer, so the checkpoint's probabilities are calibrated for the frames an episode sees.

Training. Balanced batches: ``pos_share`` positives, ``near_share`` negatives from the
approach just before the terminal phase, ``mismatch_share`` positives of *other* scenes paired
with this episode's goal (a goal-looking view of the wrong place), the rest uniform
negatives; an unweighted BCE loss. One CPU thread. Checkpoint: safetensors weights + JSON
config + a manifest with the sha256 of each file and the training record; `load` verifies
hashes and refuses anything that is not safetensors — nothing here unpickles — and weights
that do not fit the config or hold NaN/inf (`GoalHeadError` naming the tensor).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import Tensor, nn

from wavego import _json, paths
from wavego._atomic import sha256_file, write_bytes
from wavego.errors import ConfigError, ShapeError, WaveGoError
from wavego.predictor.checkpoint import fit_problem, weights_problem
from wavego.predictor.shards import PHASES
from wavego.sim.expert import Phase

FORMAT = "wavego-goal-head"
VERSION = 1
WEIGHTS, CONFIG, MANIFEST = "goal_head.safetensors", "config.json", "manifest.json"
TERMINAL = PHASES.index(Phase.TERMINAL)  # stored `step.phase` value of the terminal phase
DEPTH_MAX_M = 10.0  # depth is clipped to [0, DEPTH_MAX_M] and scaled to [0, 1]
_PICKLE_MAGIC = (b"\x80", b"PK\x03\x04")  # pickle protocol 2+, zip (torch.save)


class GoalHeadError(WaveGoError, ValueError):
    """A goal-head checkpoint is missing, tampered with, or not in the safetensors format."""

    exit_code = 2  # the checkpoint the invocation names is unusable


# ---------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class GoalHeadConfig:
    """Architecture and training of the goal head (validated on construction)."""

    side: int = 32  # images are area-downsampled inside the model to side x side
    width: int = 16  # encoder channels: width, 2*width
    fuse_width: int = 48
    use_depth: bool = True
    compare_only: bool = False  # fuse only f_a*f_g and |f_a-f_g| (no raw appearance features)
    steps: int = 3000
    batch_size: int = 96
    lr: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 200
    pos_share: float = 1 / 3  # of each batch: positives
    near_share: float = 1 / 6  # approach negatives within `near_window` steps of the goal
    mismatch_share: float = 1 / 4  # other scenes' positives paired with this goal
    near_window: int = 30
    flip_prob: float = 0.5  # joint horizontal flip of view, depth and goal
    depth_dropout: float = 0.15  # share of samples trained without depth
    jitter: float = 0.15  # joint brightness/contrast jitter of view and goal
    max_shift: int = 2  # independent random shift of the view, in pixels at `side`
    val_fraction: float = 0.15  # held-out training scenes (selection + calibration)
    eval_every: int = 100
    time_budget_s: float | None = None  # stop training early after this much wall time

    def __post_init__(self) -> None:
        for name in ("side", "width", "fuse_width", "steps", "batch_size", "eval_every",
                     "near_window"):
            check_int(name, getattr(self, name), 1)
        check_int("warmup_steps", self.warmup_steps, 0)
        if self.side % 4 != 0:
            raise ConfigError("side", self.side, "must be a multiple of 4")
        for name in ("use_depth", "compare_only"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(name, getattr(self, name), "must be a bool")
        check_int("max_shift", self.max_shift, 0)
        if not (isinstance(self.jitter, float | int) and 0.0 <= self.jitter < 1.0):
            raise ConfigError("jitter", self.jitter, "must lie in [0, 1)")
        for name in ("lr", "weight_decay"):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value >= 0):
                raise ConfigError(name, value, "must be a finite number >= 0")
        if self.lr <= 0:
            raise ConfigError("lr", self.lr, "must be > 0")
        for name in ("pos_share", "near_share", "mismatch_share", "flip_prob", "depth_dropout"):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and 0.0 <= value <= 1.0):
                raise ConfigError(name, value, "must lie in [0, 1]")
        if not 0.0 < self.pos_share < 1.0:
            raise ConfigError("pos_share", self.pos_share, "must lie in (0, 1)")
        if self.pos_share + self.near_share + self.mismatch_share >= 1.0:
            raise ConfigError("pos_share+near_share+mismatch_share",
                              self.pos_share + self.near_share + self.mismatch_share,
                              "must leave room for uniform negatives (< 1)")
        if not (isinstance(self.val_fraction, float | int) and 0.0 < self.val_fraction < 1.0):
            raise ConfigError("val_fraction", self.val_fraction, "must lie in (0, 1)")
        if self.time_budget_s is not None and not (
                isinstance(self.time_budget_s, float | int) and self.time_budget_s > 0):
            raise ConfigError("time_budget_s", self.time_budget_s, "must be None or > 0")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> GoalHeadConfig:
        """A config from its JSON object; `ConfigError` naming the field for anything else."""
        if not isinstance(data, Mapping):
            raise ConfigError("config", type(data).__name__, "must be a JSON object")
        known = {f.name for f in fields(cls)}
        extra = sorted(set(data) - known)
        if extra:
            raise ConfigError("config", extra, f"unknown fields; known: {sorted(known)}")
        try:
            return cls(**dict(data))
        except TypeError as err:  # a value of a type no check expected (compared, say)
            raise ConfigError("config", dict(data), f"a field has the wrong type: {err}"
                              ) from None


def check_int(name: str, value: object, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(name, value, f"must be an integer >= {low}")


# ---------------------------------------------------------------------------------- inputs
def prepare_rgb(rgb: Tensor, side: int) -> Tensor:
    """uint8 (B, H, W, 3) → float32 (B, 3, side, side) in [-0.5, 0.5], area-downsampled."""
    x = rgb.permute(0, 3, 1, 2).float() / 255.0  # (B, 3, H, W)
    if x.shape[-1] != side or x.shape[-2] != side:
        x = F.adaptive_avg_pool2d(x, side)
    return x - 0.5


def prepare_depth(depth: Tensor | None, batch: int, side: int) -> Tensor:
    """float (B, H, W) metres or None → float32 (B, 2, side, side): [depth/10 · has, has]."""
    if depth is None:
        return torch.zeros(batch, 2, side, side)
    d = torch.nan_to_num(depth.float(), nan=0.0, posinf=DEPTH_MAX_M, neginf=0.0)
    d = (d.clamp(0.0, DEPTH_MAX_M) / DEPTH_MAX_M)[:, None]  # (B, 1, H, W)
    if d.shape[-1] != side or d.shape[-2] != side:
        d = F.adaptive_avg_pool2d(d, side)
    return torch.cat([d, torch.ones_like(d)], dim=1)


# ---------------------------------------------------------------------------------- model
def _conv(cin: int, cout: int, stride: int, k: int = 3) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2)


class GoalHead(nn.Module):
    """Siamese/fused CNN: (view, depth, goal) → calibrated logit of "in the goal region"."""

    calib: Tensor

    def __init__(self, config: GoalHeadConfig) -> None:
        super().__init__()
        self.config = config
        c1, c2, cf = config.width, 2 * config.width, config.fuse_width
        self.encoder = nn.Sequential(  # shared by view and goal: (B,3,S,S) → (B,c2,S/4,S/4)
            _conv(3, c1, 2), nn.ReLU(), _conv(c1, c2, 2), nn.ReLU(), _conv(c2, c2, 1), nn.ReLU())
        dch = 8 if config.use_depth else 0
        self.depth_encoder: nn.Module | None = nn.Sequential(  # (B,2,S,S) → (B,8,S/4,S/4)
            _conv(2, dch, 2), nn.ReLU(), _conv(dch, dch, 2), nn.ReLU()) if dch else None
        n_feat = (2 if config.compare_only else 4) * c2
        self.fuse = nn.Sequential(  # (B, n_feat+dch, S/4, S/4) → (B, cf, S/8, S/8)
            nn.Conv2d(n_feat + dch, cf, 1), nn.ReLU(), _conv(cf, cf, 2), nn.ReLU())
        self.out = nn.Sequential(nn.Linear(2 * cf, 32), nn.ReLU(), nn.Linear(32, 1))
        self.register_buffer("calib", torch.tensor([1.0, 0.0]))  # logit ← a·raw + b

    def encode(self, img: Tensor) -> Tensor:
        """Prepared RGB (B, 3, S, S) → siamese features (B, 2w, S/4, S/4)."""
        f: Tensor = self.encoder(img)
        return f

    def raw_from_features(self, fa: Tensor, depth: Tensor, fg: Tensor) -> Tensor:
        """View features, prepared depth (B, 2, S, S), goal features → raw logits (B,)."""
        parts = [fa * fg, (fa - fg).abs()]
        if not self.config.compare_only:
            parts = [fa, fg, *parts]
        if self.depth_encoder is not None:
            parts.append(self.depth_encoder(depth))  # (B, 8, S/4, S/4)
        h = self.fuse(torch.cat(parts, dim=1))  # (B, cf, S/8, S/8)
        pooled = torch.cat([h.mean(dim=(2, 3)), h.amax(dim=(2, 3))], dim=1)  # (B, 2cf)
        logit: Tensor = self.out(pooled)[:, 0]
        return logit

    def raw_logit(self, rgb: Tensor, depth: Tensor, goal: Tensor) -> Tensor:
        """Prepared inputs (`prepare_rgb`/`prepare_depth`) → uncalibrated logits (B,)."""
        b = rgb.shape[0]
        f = self.encode(torch.cat([rgb, goal], dim=0))  # (2B, 2w, S/4, S/4)
        return self.raw_from_features(f[:b], depth, f[b:])

    def forward(self, rgb: Tensor, depth: Tensor, goal: Tensor) -> Tensor:
        """Calibrated logits (B,)."""
        return self.calib[0] * self.raw_logit(rgb, depth, goal) + self.calib[1]


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


# ---------------------------------------------------------------------------------- files
def save(model: GoalHead, out_dir: str | Path, record: Mapping[str, Any] | None = None) -> Path:
    """Write ``out_dir``/{goal_head.safetensors, config.json, manifest.json}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    fd, tmp = tempfile.mkstemp(dir=out, prefix=WEIGHTS, suffix=".tmp")
    os.close(fd)
    try:
        save_file(state, tmp, metadata={"format": FORMAT, "version": str(VERSION)})
        os.replace(tmp, out / WEIGHTS)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    write_bytes(out / CONFIG, json.dumps(model.config.to_dict(), indent=1).encode())
    manifest = {"format": FORMAT, "version": VERSION, "n_params": n_params(model),
                "files": {name: sha256_file(out / name) for name in (WEIGHTS, CONFIG)},
                "record": dict(record or {})}
    write_bytes(out / MANIFEST, json.dumps(manifest, indent=1, default=str).encode())
    return out


def _check_safetensors(path: Path) -> None:
    with path.open("rb") as f:
        head = f.read(9)
    if any(head.startswith(m) for m in _PICKLE_MAGIC):
        raise GoalHeadError(f"{path}: a pickle/torch.save file, refused (safetensors only)")
    if len(head) < 9 or head[8:9] != b"{":
        raise GoalHeadError(f"{path}: not a safetensors file")


def load(path: str | Path) -> tuple[GoalHead, dict[str, Any]]:
    """(model in eval mode, manifest) from a checkpoint folder; hashes verified first. A
    default name (`wavego.paths.DEFAULTS`) is opened under the project home."""
    folder = paths.locate(path)
    mpath = folder / MANIFEST
    if not mpath.is_file():
        raise GoalHeadError(f"{folder}: no {MANIFEST}")
    try:
        manifest = _json.loads(mpath.read_bytes())
    except _json.JsonError as exc:  # not UTF-8, malformed, too deep, a huge integer
        raise GoalHeadError(f"{mpath}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise GoalHeadError(f"{mpath}: format is not {FORMAT!r}")
    files = manifest.get("files")
    if not isinstance(files, dict) or set(files) != {WEIGHTS, CONFIG}:
        raise GoalHeadError(f"{mpath}: files must list exactly {WEIGHTS} and {CONFIG}")
    if not all(isinstance(v, str) for v in files.values()):
        raise GoalHeadError(f"{mpath}: files must map each file to its sha256 as a string")
    for name, digest in files.items():
        fp = folder / name
        if not fp.is_file():
            raise GoalHeadError(f"{fp}: missing")
        if sha256_file(fp) != digest:
            raise GoalHeadError(f"{fp}: sha256 does not match the manifest (tampered?)")
    _check_safetensors(folder / WEIGHTS)
    try:
        config = GoalHeadConfig.from_dict(_json.loads((folder / CONFIG).read_bytes()))
    except _json.JsonError as exc:
        raise GoalHeadError(f"{folder / CONFIG}: not valid JSON ({exc})") from None
    try:
        state = load_file(str(folder / WEIGHTS))
    except SafetensorError as exc:
        raise GoalHeadError(f"{folder / WEIGHTS}: unreadable safetensors ({exc})") from exc
    problem = fit_problem(lambda: GoalHead(config), state)  # before any allocation
    if problem is not None:
        raise GoalHeadError(f"{folder / WEIGHTS}: {problem}")
    model = GoalHead(config)
    want = model.state_dict()
    if set(state) != set(want):
        raise GoalHeadError(f"{folder / WEIGHTS}: tensors do not match the config's model: "
                            f"missing {sorted(set(want) - set(state))[:3]}, unexpected "
                            f"{sorted(set(state) - set(want))[:3]}")
    problem = weights_problem(state, want)  # a tensor of another shape, or NaN/inf
    if problem is not None:
        raise GoalHeadError(f"{folder / WEIGHTS}: {problem}")
    model.load_state_dict(state, strict=True)
    model.eval()
    return model, manifest


class GoalRecognizer:
    """A loaded goal head answering P(in the goal region now) for one frame."""

    def __init__(self, path: str | Path) -> None:
        self.model, self.manifest = load(path)
        self.side = self.model.config.side
        self._goal_key: np.ndarray | None = None
        self._goal_feat = torch.zeros(0)

    def probability(self, rgb: np.ndarray, depth: np.ndarray | None,
                    goal_rgb: np.ndarray) -> float:
        """rgb, goal_rgb: uint8 (H, W, 3); depth: float (H, W) metres or None → [0, 1]."""
        for name, img in (("rgb", rgb), ("goal_rgb", goal_rgb)):
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                raise ShapeError(name, (img.shape, str(img.dtype)),
                                 "must be a (H, W, 3) uint8 image")
        if depth is not None and depth.shape != rgb.shape[:2]:
            raise ShapeError("depth", depth.shape, f"must be (H, W) = {rgb.shape[:2]}")
        with torch.no_grad():
            # observations are read-only views: torch wants a writable buffer (copy: 12 kB)
            x = prepare_rgb(torch.from_numpy(np.array(rgb))[None], self.side)  # (1, 3, S, S)
            d = prepare_depth(None if depth is None else torch.from_numpy(
                np.array(depth, np.float32))[None], 1, self.side)  # (1, 2, S, S)
            z = self.model.raw_from_features(self.model.encode(x), d, self._goal(goal_rgb))
            p = float(torch.sigmoid(self.model.calib[0] * z + self.model.calib[1])[0])
        return p if math.isfinite(p) else 0.0

    def _goal(self, goal_rgb: np.ndarray) -> Tensor:
        """Goal features (1, 2w, S/4, S/4), cached while the goal image stays the same."""
        if self._goal_key is None or not np.array_equal(self._goal_key, goal_rgb):
            g = prepare_rgb(torch.from_numpy(np.array(goal_rgb))[None], self.side)
            self._goal_key, self._goal_feat = goal_rgb.copy(), self.model.encode(g)
        return self._goal_feat
