"""`LearnedPredictor`: a checkpoint as the executor's `Predictor`, batch 1.

    pred = LearnedPredictor("checkpoints/predictor").predict(context)

Context -> model inputs (`context_arrays`): the history is ``context.history`` when the
executor supplies it (oldest first, the last equals ``observation``), else just the current
observation; it goes through `wavego.predictor.encoding` — the function a training batch
goes through —, so with fewer than T = h + 1 observations the oldest is repeated at the
front and missing executed commands are the rest command (zero drive, the oldest
observation's body height), exactly as an episode's first steps in training; c_t through
`encode_task_state` and its next node through `encode_node`.

Raw outputs -> `Prediction` (`to_prediction`, shared by the torch and onnxruntime paths):

* mode per step: argmax of the mode logits;
* drive: the Gaussian mean, projected into the step's mode limits and validity mask (what
  the low-level controller would apply; the executor refuses anything outside them);
* posture: the predicted body height; within ``posture_snap`` of the measured height and in
  the same mode it *is* the measured height (no spurious posture event), after a proposed
  mode change the new mode's nominal height, else clipped to the mode's admissible heights;
* action_entropy: Σ_c log(σ_c / σ_min) of the drive+posture Gaussian (its differential
  entropy above the σ floor, so >= 0) plus the entropy of the mode distribution, plus (with
  a chunk-level action mixture) the entropy of the mixture weights; the drive is the mean
  of the most probable mixture component;
* disagreement: variance across the ensemble of latent heads, mean over D;
* latent: the ensemble mean (H, D); extra cues: clearance (m), continuation probability,
  mode confidence.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from wavego.errors import ConfigError, ShapeError
from wavego.executor.protocols import PredictionContext
from wavego.predictor.batch import encode_node, encode_task_state
from wavego.predictor.checkpoint import load_checkpoint
from wavego.predictor.config import ModelConfig
from wavego.predictor.encoding import model_arrays, runtime_history
from wavego.predictor.language import tokenize
from wavego.predictor.model import ModelInputs, WorldActionModel
from wavego.robot_spec import DEFAULT_ROBOT, MODES, RobotSpec
from wavego.types import Prediction

OUTPUT_NAMES: tuple[str, ...] = ("latent", "act_mean", "act_log_std", "mode_logits", "cues",
                                 "act_logits")


@dataclass(frozen=True)
class PostConfig:
    posture_snap: float = 0.03  # m: predicted heights this close to the measured one snap


def context_arrays(ctx: PredictionContext, cfg: ModelConfig) -> dict[str, np.ndarray]:
    """Batch-1 model inputs, keyed by `ModelInputs` field names: the runtime's history
    through the same encoding a training batch goes through (`wavego.predictor.encoding`)."""
    hist = tuple(ctx.history) or (ctx.observation,)
    side = cfg.image_size
    for o in hist:
        if o.rgb.shape != (side, side, 3):
            raise ShapeError("observation.rgb", o.rgb.shape, f"the model takes ({side}, {side}, 3)")
        if o.lidar.shape != (cfg.lidar_beams,):
            raise ShapeError("observation.lidar", o.lidar.shape,
                             f"the model takes ({cfg.lidar_beams},) beams")
    if ctx.goal_image.shape != (side, side, 3):
        raise ShapeError("goal_image", ctx.goal_image.shape, f"must be ({side}, {side}, 3)")
    ids, has = tokenize(ctx.language)
    context = {
        **runtime_history(hist, ctx.past_actions),  # (1, T, ...) and (1, h, 4)
        "goal_rgb": np.asarray(ctx.goal_image)[None],  # (1, S, S, 3)
        "language": ids[None],  # (1, L)
        "has_language": np.array([has]),  # (1,)
        "task_state": encode_task_state(ctx.task_state)[None],  # (1, TASK_DIM)
        "node": encode_node(ctx.task_state.next_node)[None],  # (1, NODE_DIM)
    }
    return model_arrays(context, cfg.vocab_size)


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    out: np.ndarray = e / e.sum(axis=-1, keepdims=True)
    return out


def _sigmoid(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = 1.0 / (1.0 + np.exp(-x))
    return out


_TABLES: dict[int, tuple[RobotSpec, tuple[np.ndarray, ...]]] = {}  # id(robot) -> its table


def _mode_table(robot: RobotSpec) -> tuple[np.ndarray, ...]:
    """Per mode (rows in `MODES` order): drive lower and upper bounds (M, 3), validity mask
    (M, 3), nominal, lowest and highest body height (M,); built once per robot (the entry
    holds the robot, so its id stays its own)."""
    hit = _TABLES.get(id(robot))
    if hit is not None and hit[0] is robot:
        return hit[1]
    table = _build_mode_table(robot)
    _TABLES[id(robot)] = (robot, table)
    return table


def _build_mode_table(robot: RobotSpec) -> tuple[np.ndarray, ...]:
    lims = [robot.limits[m] for m in MODES]
    return (np.array([[b[0] for b in lim.bounds()] for lim in lims]),
            np.array([[b[1] for b in lim.bounds()] for lim in lims]),
            np.array([lim.mask for lim in lims], bool),
            np.array([lim.nominal_height for lim in lims]),
            np.array([lim.height[0] for lim in lims]), np.array([lim.height[1] for lim in lims]))


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``min(max(x, lo), hi)`` elementwise with Python's semantics (NaN and signed zeros
    included): what `ModeLimits.clip` does one float at a time."""
    low: np.ndarray = np.where(lo > x, lo, x)
    out: np.ndarray = np.where(hi < low, hi, low)
    return out


def _limited(act: np.ndarray, mode_ids: np.ndarray, now: int, height: float,
             robot: RobotSpec, snap: float) -> tuple[np.ndarray, np.ndarray]:
    """Per step (float64 ``act`` (H, 4) in physical units, its mode ids): the drive projected
    into the step's mode limits and mask (`ModeLimits.clip`), and the posture target — after
    a proposed mode change that mode's nominal height, within ``snap`` of the measured
    ``height`` the measured height, else clipped to the mode's heights. Vectorised over the
    horizon with the per-float semantics of the loop it replaced (bit for bit)."""
    lo, hi, mask, nominal, h_lo, h_hi = (a[mode_ids] for a in _mode_table(robot))
    drive = np.where(mask, _clip(act[:, :3], lo, hi), 0.0)  # (H, 3)
    p = act[:, 3]  # (H,)
    posture = np.where(mode_ids != now, nominal,
                       np.where(np.abs(p - height) <= snap, height, _clip(p, h_lo, h_hi)))
    return drive, posture


def to_prediction(raw: Mapping[str, np.ndarray], ctx: PredictionContext, cfg: ModelConfig,
                  robot: RobotSpec = DEFAULT_ROBOT, post: PostConfig = PostConfig()
                  ) -> Prediction:
    """Batch-1 raw outputs (`OUTPUT_NAMES`, leading dim 1) -> a validated `Prediction`."""
    latent = raw["latent"][0].astype(np.float64)  # (H, E, D)
    mean, log_std = raw["act_mean"][0], raw["act_log_std"][0]  # (H, 4)
    logits, cues = raw["mode_logits"][0].astype(np.float64), raw["cues"][0]  # (H, M), (H, 2)
    act = mean * np.asarray(cfg.action_scale) + np.asarray(cfg.action_offset)  # physical units
    prob = _softmax(logits)
    mode_ids = prob.argmax(axis=-1)
    modes = tuple(MODES[int(i)] for i in mode_ids)
    drive, posture = _limited(act.astype(np.float64), mode_ids, ctx.observation.mode.index,
                              ctx.observation.proprio.body_height, robot, post.posture_snap)
    ent_act = (log_std.astype(np.float64) - np.log(cfg.action_std_min)).clip(min=0).sum(-1)
    ent_mode = -(prob * np.log(np.clip(prob, 1e-12, None))).sum(-1)
    # the chunk-level mixture's choice is uncertain too: the entropy of its weights (0 for
    # a single Gaussian), on every step of the chunk
    mix = _softmax(raw["act_logits"][0].astype(np.float64)) if "act_logits" in raw else None
    ent_mix = 0.0 if mix is None else float(-(mix * np.log(np.clip(mix, 1e-12, None))).sum())
    return Prediction(
        latent=latent.mean(axis=1).astype(np.float32),
        action=drive,
        posture=posture,
        mode=modes,
        action_entropy=ent_act + ent_mode + ent_mix,
        disagreement=latent.var(axis=1).mean(axis=-1),
        extra={"clearance": _sigmoid(cues[:, 0].astype(np.float64)) * cfg.lidar_max_range,
               "continuation": _sigmoid(cues[:, 1].astype(np.float64)),
               "mode_confidence": prob.max(axis=-1)},
        stamp=ctx.observation.t,
        assumed_mode=ctx.mode,
        assumed_task=ctx.task_state,
    )


@torch.inference_mode()  # no autograd bookkeeping at all (no_grad still tracks versions)
def run_torch(model: WorldActionModel, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    x = ModelInputs(**{k: torch.from_numpy(np.ascontiguousarray(arrays[k]))
                       for k in ModelInputs._fields})
    out = model(x)
    return {name: getattr(out, name).numpy() for name in OUTPUT_NAMES}


class LearnedPredictor:
    """W_θ from a checkpoint folder, implementing `wavego.executor.Predictor` at batch 1.

    ``backend="onnx"`` runs the exported graph in onnxruntime (exported on first use into
    ``onnx_path`` or a temporary file); ``"torch"`` runs eager PyTorch.
    """

    name = "learned"

    def __init__(self, ckpt_path: str | Path, robot: RobotSpec = DEFAULT_ROBOT,
                 backend: str = "torch", threads: int = 1, onnx_path: str | Path | None = None,
                 post: PostConfig = PostConfig()) -> None:
        ckpt = load_checkpoint(ckpt_path)
        self.model = ckpt.model
        self.cfg = ckpt.config.model
        self.manifest = ckpt.manifest
        self.robot = robot
        self.post = post
        self.backend = backend
        self._session: Any = None
        if backend == "onnx":
            from wavego.predictor.onnx_export import OnnxSession

            self._session = OnnxSession.from_model(self.model, onnx_path, threads=threads)
        elif backend != "torch":
            raise ConfigError("backend", backend, "must be 'torch' or 'onnx'")
        else:
            torch.set_num_threads(threads)

    def raw(self, ctx: PredictionContext) -> dict[str, np.ndarray]:
        arrays = context_arrays(ctx, self.cfg)
        if self._session is not None:
            out: dict[str, np.ndarray] = self._session.run(arrays)
            return out
        return run_torch(self.model, arrays)

    def predict(self, context: PredictionContext) -> Prediction:
        return to_prediction(self.raw(context), context, self.cfg, self.robot, self.post)
