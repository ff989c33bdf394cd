"""The training objective of eq:loss and the EMA target encoder of the future-latent term.

    L = λ_f L_future + λ_i L_inverse + λ_a L_action + λ_m L_mode + λ_c L_consistency
        (+ λ_aux L_aux, the auxiliary cue objectives of §Multimodal Context)

Every per-step term is masked by ``Batch.valid`` (steps after the episode ended carry no
label) and weighted by the stratification weight. All terms are >= 0 with minimum 0, so a
falling total is meaningful:

* L_future: mean squared error between every ensemble member's ẑ_{t+j} and the target
  z*_{t+j} = sg(E_obs^EMA(o_{t+j})), the EMA target encoder applied to the true future
  observation (stop-gradient). Each step encodes a random subset of ``future_steps`` of the
  H future frames (chosen by the trainer's torch.Generator) to bound the cost.
* L_inverse: inverse dynamics inv(z_k, z_{k+1}) -> a_k, on the history (online latents,
  the *executed* commands: exact labels) and on the future pairs the subset contains (target
  latents, the expert's labels: executed = label + injected noise, so slightly noisy).
* L_action: Gaussian NLL of the expert action (normalised) shifted by its floor, i.e.
  ½((a - μ)/σ)² + log(σ/σ_min), summed over (vx, vy, wz, posture).
* L_mode: cross-entropy of the mode logits against the expert's mode labels.
* L_consistency: ‖inv(ẑ_{t+j-1}, ẑ_{t+j}) - μ_a(t+j-1)‖², the predicted actions against the
  action implied by the predicted successor latents (ensemble mean; ẑ_t is the online
  latent of o_t). The inverse model's parameters are frozen for this term (it is trained on
  true transitions only); the gradient reaches the latents and the action means.
* L_aux: smooth-L1 of the clearance cue (min future LiDAR range / max range) and BCE of the
  continuation cue against ``valid``.
* L_variance: a hinge keeping each online latent dimension's spread across the batch
  (VICReg's variance term), against the collapse the future term otherwise rewards.
* L_displacement: the paper's auxiliary "target displacement": smooth-L1 between the
  displacement head's (dx, dy) of the next node and of the goal and their true offsets in
  the robot's true body frame (ground truth of collection, / `DISP_SCALE`, clipped to ±2),
  each where its label exists (no node in the image setting). The node's input is its
  *odometry* offset; the label is where it really is, so the head learns drift too.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.func import functional_call

from wavego.predictor.config import LossWeights
from wavego.predictor.model import (
    DISP_SCALE,
    ModelInputs,
    ModelOutputs,
    ObsEncoder,
    WorldActionModel,
)
from wavego.predictor.tensors import Targets

TERMS: tuple[str, ...] = ("future", "inverse", "action", "mode", "consistency", "aux",
                          "variance", "displacement")


class TargetEncoder(nn.Module):
    """EMA copy of the model's E_obs; never receives gradients."""

    def __init__(self, online: ObsEncoder) -> None:
        super().__init__()
        self.enc = copy.deepcopy(online)
        for p in self.enc.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, online: ObsEncoder, decay: float) -> None:
        for pt, po in zip(self.enc.parameters(), online.parameters(), strict=True):
            pt.mul_(decay).add_(po.detach(), alpha=1.0 - decay)

    @torch.no_grad()
    def forward(self, model: WorldActionModel, rgb: Tensor, depth: Tensor) -> Tensor:
        """(B, J, S, S, 3), (B, J, S, S) -> z* (B, J, D)."""
        b, j = rgb.shape[:2]
        z: Tensor = self.enc(model.frames(rgb.flatten(0, 1), depth.flatten(0, 1)))[1]
        return z.view(b, j, -1)  # (B, J, D)


class LossResult(NamedTuple):
    loss: Tensor
    out: ModelOutputs
    logs: dict[str, float]


def _masked(x: Tensor, m: Tensor) -> Tensor:
    """Weighted mean of x over the entries of the weight/mask m (same shape)."""
    return (x * m).sum() / m.sum().clamp(min=1e-6)


def _inverse_frozen(model: WorldActionModel, za: Tensor, zb: Tensor) -> Tensor:
    params = {k: v.detach() for k, v in model.inverse.named_parameters()}
    x = torch.cat([za, zb, zb - za], dim=-1)
    out: Tensor = functional_call(model.inverse, params, (x,))
    return out


def _inverse(model: WorldActionModel, za: Tensor, zb: Tensor) -> Tensor:
    out: Tensor = model.inverse(torch.cat([za, zb, zb - za], dim=-1))
    return out


def mixture_nll(a_true: Tensor, means: Tensor, log_stds: Tensor, logits: Tensor,
                valid: Tensor, weight: Tensor, log_std_min: float) -> Tensor:
    """Chunk-level mixture NLL: -log Σ_k π_k Π_j N(a_j | μ_kj, σ_kj) over the valid steps,
    per valid step and weighted like the single-Gaussian term (which it equals for M = 1).

    a_true (B, H, 4); means, log_stds (B, M, H, 4); logits (B, M); valid (B, H); weight (B,).
    """
    zk = (a_true[:, None] - means) * torch.exp(-log_stds)  # (B, M, H, 4)
    nll_k = (0.5 * zk.pow(2) + (log_stds - log_std_min)).sum(-1)  # (B, M, H)
    chunk = (nll_k * valid[:, None]).sum(-1)  # (B, M)
    neg = -torch.logsumexp(F.log_softmax(logits, dim=-1) - chunk, dim=-1)  # (B,)
    return (neg * weight).sum() / (valid * weight[:, None]).sum().clamp(min=1e-6)


def displacement_loss(out: ModelOutputs, y: Targets) -> Tensor:
    """L_displacement (module docstring); 0 for a model without the head."""
    if out.displacement is None:
        return torch.zeros(())
    target = (y.displacement / DISP_SCALE).clamp(-2.0, 2.0)  # (B, 4)
    err = F.smooth_l1_loss(out.displacement, target, beta=0.1, reduction="none")  # (B, 4)
    m = y.displacement_valid.float().repeat_interleave(2, dim=1) * y.weight[:, None]  # (B, 4)
    return _masked(err, m)


def compute_losses(model: WorldActionModel, target: TargetEncoder, x: ModelInputs, y: Targets,
                   w: LossWeights, future_idx: Tensor, member_mask: Tensor | None = None
                   ) -> LossResult:
    """eq:loss on one batch.

    ``future_idx``: sorted int64 (J,) subset of 0..H-1 whose future frames are encoded;
    ``member_mask``: optional (B, E) bootstrap weights of the ensemble members (each member
    fits its own resample of the batch, so their disagreement stays an uncertainty).
    """
    out = model(x)
    b, h = y.valid.shape
    m = y.valid.float() * y.weight[:, None]  # (B, H) mask × stratification weight
    a_true = model.norm_action(y.action)  # (B, H, 4)

    # future latent vs the EMA target encoder of the true future observations
    z_star = target(model, y.future_rgb[:, future_idx], y.future_depth[:, future_idx])  # (B,J,D)
    err = (out.latent[:, future_idx] - z_star[:, :, None]).pow(2).mean(dim=3)  # (B, J, E)
    mm = torch.ones_like(err[:, 0]) if member_mask is None else member_mask  # (B, E)
    l_future = _masked(err, m[:, future_idx, None] * mm[:, None, :])

    # inverse dynamics: history (online latents, executed commands) ...
    zh = out.z_hist  # (B, T, D)
    inv_h = _inverse(model, zh[:, :-1], zh[:, 1:])  # (B, T-1, 4)
    err_h = (inv_h - model.norm_action(x.past_actions)).pow(2).sum(-1)  # (B, T-1)
    wh = y.weight[:, None].expand_as(err_h)
    # ... and future pairs (o_{t+j}, o_{t+j+1}) with both ends in the subset (-1 = o_t)
    z_now = target(model, x.rgb[:, -1:], x.depth[:, -1:])  # (B, 1, D)
    z_all = torch.cat([z_now, z_star], dim=1)  # (B, 1 + J, D) for indices [-1, *future_idx]
    idx = torch.cat([future_idx.new_tensor([-1]), future_idx])  # (1 + J,)
    pair = (idx[1:] - idx[:-1]) == 1  # (J,) predecessor present
    # future index i is o_{t+i+1}; the pair (i-1, i) is joined by a_{t+i}: label index i
    j_lab = idx[1:][pair]
    inv_f = _inverse(model, z_all[:, :-1][:, pair], z_all[:, 1:][:, pair])  # (B, P, 4)
    err_f = (inv_f - a_true[:, j_lab]).pow(2).sum(-1)  # (B, P)
    l_inverse = _masked(torch.cat([err_h, err_f], 1), torch.cat([wh, m[:, j_lab]], 1))

    # action NLL (shifted to have minimum 0)
    log_std_min = model.head.log_std_min
    if out.act_means is None or out.act_log_stds is None or out.act_logits is None:
        z = (a_true - out.act_mean) * torch.exp(-out.act_log_std)
        nll = (0.5 * z.pow(2) + (out.act_log_std - log_std_min)).sum(-1)  # (B, H)
        l_action = _masked(nll, m)
    else:
        l_action = mixture_nll(a_true, out.act_means, out.act_log_stds, out.act_logits,
                               y.valid.float(), y.weight, log_std_min)

    # mode cross-entropy
    ce = F.cross_entropy(out.mode_logits.flatten(0, 1), y.mode.flatten(), reduction="none")
    l_mode = _masked(ce.view(b, h), m)

    # consistency: actions implied by the predicted successor latents vs predicted actions
    z_mean = out.latent.mean(dim=2)  # (B, H, D)
    z_prev = torch.cat([zh[:, -1:], z_mean[:, :-1]], dim=1)  # (B, H, D) ẑ_{t+j-1}
    a_implied = _inverse_frozen(model, z_prev, z_mean)  # (B, H, 4)
    l_cons = _masked((a_implied - out.act_mean).pow(2).sum(-1), m)

    # auxiliary cues: clearance and continuation
    rmax = model.cfg.lidar_max_range
    clear = (y.future_lidar.amin(dim=-1) / rmax).clamp(0.0, 1.0)  # (B, H)
    l_clear = _masked(F.smooth_l1_loss(torch.sigmoid(out.cues[..., 0]), clear, beta=0.05,
                                       reduction="none"), m)
    bce = F.binary_cross_entropy_with_logits(out.cues[..., 1], y.valid.float(), reduction="none")
    l_cont = _masked(bce, y.weight[:, None].expand_as(bce))
    l_aux = l_clear + l_cont

    # anti-collapse: each online latent dimension keeps a spread across the batch (a hinge on
    # its standard deviation, as in VICReg); without it the future-latent term is met by a
    # constant latent and the ensemble disagreement means nothing
    std = torch.sqrt(zh.flatten(0, 1).var(dim=0) + 1e-4)  # (D,)
    l_var = F.relu(1.0 - std).mean()

    terms = {"future": l_future, "inverse": l_inverse, "action": l_action, "mode": l_mode,
             "consistency": l_cons, "aux": l_aux, "variance": l_var,
             "displacement": displacement_loss(out, y)}
    loss = sum((getattr(w, k) * v for k, v in terms.items()), torch.zeros(()))
    with torch.no_grad():
        acc = (out.mode_logits.argmax(-1) == y.mode).float()
        mse = (out.act_mean - a_true).pow(2).mean(-1)
        logs = {k: float(v) for k, v in terms.items()}
        logs.update(loss=float(loss), action_mse=float(_masked(mse, m)),
                    mode_acc=float(_masked(acc, m)), clearance=float(l_clear),
                    continuation=float(l_cont),
                    disagreement=float(out.latent.var(dim=2).mean()))
    return LossResult(loss, out, logs)
