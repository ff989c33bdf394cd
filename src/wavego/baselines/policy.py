"""A policy on the joint predictor's encoders: the action-only and FutureNav-style baselines.

`PolicyModel` is `WorldActionModel` (E_vis, E_goal, E_lang, task encoder, E_mot, the
cross-attention fusion — unchanged, by subclassing) with the joint head swapped for a
`PolicyHead`: per step j = 1..H a diagonal Gaussian over the normalised (vx, vy, wz,
posture) action and mode logits, nothing else. No latent ensemble, no inverse-dynamics
model, no cue heads.

* ``aux_future=False`` — the **action-only control**: trained on action NLL + mode CE only.
* ``aux_future=True`` — the **FutureNav-style auxiliary world model**: the head also has a
  future-latent layer ẑ_{t+j} = LN(z_t + W f_j) trained against the EMA target encoder (the
  joint model's L_future), as an auxiliary objective shaping the shared representation. It
  runs only in training mode: at inference (``model.eval()``) there is no rollout.

At inference both output the current frame latent repeated as their "latent" (H, 1, D): they
predict no future, so the `Prediction`'s latent is persistence and its disagreement is 0
(undefined for one head; documented, not a cue to select on).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from wavego.executor.protocols import PredictionContext
from wavego.predictor.batch import ACTION_DIM
from wavego.predictor.config import LossWeights, ModelConfig
from wavego.predictor.inference import PostConfig, context_arrays, run_torch, to_prediction
from wavego.predictor.losses import TargetEncoder
from wavego.predictor.model import MLP, N_CUES, N_MODES, ModelInputs, WorldActionModel
from wavego.predictor.tensors import Targets
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.types import Prediction


class PolicyHead(nn.Module):
    """Per-step action Gaussian + mode logits from the pooled context g (B, head_hidden)."""

    def __init__(self, cfg: ModelConfig, aux_future: bool) -> None:
        super().__init__()
        dh = cfg.head_hidden
        self.step = nn.Parameter(torch.zeros(cfg.horizon, dh))
        self.ln = nn.LayerNorm(dh)
        self.mlp = MLP(dh, 2 * dh, dh)
        self.action = nn.Linear(dh, 2 * ACTION_DIM)
        self.mode = nn.Linear(dh, N_MODES)
        self.future = nn.Linear(dh, cfg.latent_dim) if aux_future else None
        self.latent_dim = cfg.latent_dim
        self.log_std_min = math.log(cfg.action_std_min)
        self.std_bias = math.log(math.expm1(-self.log_std_min)) if cfg.action_std_min < 1 else 0.0

    def forward(self, g: Tensor, z_now: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        f = g.unsqueeze(1) + self.step  # (B, H, dh)
        f = f + self.mlp(self.ln(f))  # (B, H, dh)
        mean, raw_std = self.action(f).chunk(2, dim=-1)  # (B, H, 4) each
        log_std = self.log_std_min + F.softplus(raw_std + self.std_bias)
        b, h = f.shape[:2]
        if self.future is not None and self.training:  # auxiliary: training only
            z = F.layer_norm(z_now[:, None, :] + self.future(f), (self.latent_dim,))  # (B,H,D)
        else:  # no future prediction: the current latent, held
            z = z_now[:, None, :].expand(b, h, self.latent_dim)  # (B, H, D)
        cues = f.new_zeros(b, h, N_CUES)  # no cue heads
        return z.unsqueeze(2), mean, log_std, self.mode(f), cues  # latent (B, H, 1, D)


class PolicyModel(WorldActionModel):
    """The joint predictor's encoders and fusion with `PolicyHead` (see the module doc)."""

    def __init__(self, cfg: ModelConfig, aux_future: bool) -> None:
        super().__init__(cfg)
        del self.inverse  # no inverse dynamics in a policy
        self.head = PolicyHead(cfg, aux_future)  # type: ignore[assignment]
        self.aux_future = aux_future


def _masked(x: Tensor, m: Tensor) -> Tensor:
    return (x * m).sum() / m.sum().clamp(min=1e-6)


def policy_loss(model: PolicyModel, target: TargetEncoder | None, x: ModelInputs, y: Targets,
                w: LossWeights, future_idx: Tensor) -> tuple[Tensor, dict[str, float]]:
    """λ_a L_action + λ_m L_mode (+ λ_f L_future + λ_v L_variance with the auxiliary head).

    L_action and L_mode are the joint model's terms (`wavego.predictor.losses`): Gaussian NLL
    shifted to minimum 0 and mode cross-entropy, masked by ``valid`` × weight. L_future is the
    MSE of ẑ_{t+j} against the EMA target latents of the true future frames at ``future_idx``.
    """
    out = model(x)
    b, h = y.valid.shape
    m = y.valid.float() * y.weight[:, None]  # (B, H)
    a_true = model.norm_action(y.action)  # (B, H, 4)
    z = (a_true - out.act_mean) * torch.exp(-out.act_log_std)
    nll = (0.5 * z.pow(2) + (out.act_log_std - model.head.log_std_min)).sum(-1)  # (B, H)
    ce = F.cross_entropy(out.mode_logits.flatten(0, 1), y.mode.flatten(), reduction="none")
    terms = {"action": _masked(nll, m), "mode": _masked(ce.view(b, h), m)}
    if model.aux_future and model.training:
        if target is None:
            raise ValueError("the auxiliary future-latent loss needs the EMA target encoder")
        z_star = target(model, y.future_rgb[:, future_idx], y.future_depth[:, future_idx])
        err = (out.latent[:, future_idx, 0] - z_star).pow(2).mean(-1)  # (B, J)
        terms["future"] = _masked(err, m[:, future_idx])
        std = torch.sqrt(out.z_hist.flatten(0, 1).var(dim=0) + 1e-4)  # (D,)
        terms["variance"] = F.relu(1.0 - std).mean()
    loss = sum((getattr(w, k) * v for k, v in terms.items()), torch.zeros(()))
    with torch.no_grad():
        acc = (out.mode_logits.argmax(-1) == y.mode).float()
        mse = (out.act_mean - a_true).pow(2).mean(-1)
        logs = {k: float(v) for k, v in terms.items()}
        logs.update(loss=float(loss), action_mse=float(_masked(mse, m)),
                    mode_acc=float(_masked(acc, m)))
    return loss, logs


class PolicyPredictor:
    """A trained `PolicyModel` as the executor's `Predictor` at batch 1 (eager torch), with
    the joint predictor's own post-processing (`wavego.predictor.inference.to_prediction`:
    mode limits, posture snapping, entropy), keeping only the cues a policy has:

    * ``action_entropy``: Σ_c log(σ_c/σ_min) of its action Gaussian + the mode entropy;
    * ``disagreement``: 0 (one head, no latent prediction: undefined, reported as 0);
    * ``latent``: the current frame latent held over the H steps (no prediction);
    * ``extra``: ``mode_confidence`` only (no clearance / continuation heads).
    """

    name = "policy"

    def __init__(self, model: PolicyModel, robot: RobotSpec = DEFAULT_ROBOT,
                 post: PostConfig | None = None, threads: int = 1) -> None:
        self.model = model.eval()
        self.cfg = model.cfg
        self.robot, self.post = robot, post or PostConfig()
        torch.set_num_threads(threads)

    def predict(self, context: PredictionContext) -> Prediction:
        raw = run_torch(self.model, context_arrays(context, self.cfg))
        pred = to_prediction(raw, context, self.cfg, self.robot, self.post)
        h = pred.horizon
        return dataclasses.replace(pred, disagreement=np.zeros(h),
                                   extra={"mode_confidence": pred.extra["mode_confidence"]})
