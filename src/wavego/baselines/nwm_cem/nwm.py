"""NWM-style action-conditioned latent world model, the world model of the NWM + CEM baseline.

    z_t, c_t = encode(context)               E_obs on RGB frames + a context MLP
    ẑ_{t+j+1} = LN(ẑ_{t+j} + f(ẑ_{t+j}, a_{t+j}, c_t + e_j))   for a candidate a_{t..t+H-1}

Unlike the joint predictor it proposes no actions: it predicts the future latents a given
action sequence leads to, and a planner (`wavego.baselines.nwm_cem.cem`) searches action sequences
whose predicted latents approach the goal image's latent.

* **One latent space for observations and the goal.** The goal is an RGB image without depth,
  so every frame is encoded as the goal is: RGB only (the joint model's trunk input with the
  depth and "depth present" channels zero). Geometry reaches the model through the context:
  the current LiDAR sectors, proprioception, the mode and the executed commands.
* **Context** c_t (goal-agnostic, as a world model is): an MLP over the history latents
  z_{t-h..t}, the normalised proprioception x_{t-h..t}, the executed commands a_{t-h..t-1},
  the current LiDAR sector minima and the current mode (one-hot).
* **Training** (`nwm_loss`): open-loop rollout over the H steps with the expert's labelled
  commands (the executed ones are the labels plus the injected noise; the batch carries only
  labels for the future), MSE against the EMA target encoder's latents of the true future
  frames (stop-gradient), plus the variance hinge that keeps the latent from collapsing (with
  a collapsed latent every candidate scores alike and planning is blind).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from wavego.baselines.config import NWMConfig
from wavego.predictor.batch import ACTION_DIM, PROPRIO_DIM
from wavego.predictor.config import LossWeights, ModelConfig
from wavego.predictor.losses import TargetEncoder
from wavego.predictor.model import MLP, N_MODES, ModelInputs, ObsEncoder, init_weights
from wavego.predictor.tensors import Targets


class LatentWorldModel(nn.Module):
    """f_φ: (context, a_{t..t+H-1}) -> ẑ_{t+1..t+H}. See the module docstring."""

    act_offset: Tensor
    act_scale: Tensor
    prop_offset: Tensor
    prop_scale: Tensor

    def __init__(self, cfg: ModelConfig, ncfg: NWMConfig) -> None:
        super().__init__()
        self.cfg, self.ncfg = cfg, ncfg
        d, t = cfg.latent_dim, cfg.steps
        self.obs = ObsEncoder(cfg)
        d_ctx = t * d + t * PROPRIO_DIM + cfg.history * ACTION_DIM + cfg.lidar_sectors + N_MODES
        self.context = MLP(d_ctx, ncfg.context_hidden, ncfg.context_dim)
        self.step = nn.Parameter(torch.zeros(cfg.horizon, ncfg.context_dim))
        self.dynamics = MLP(d + ACTION_DIM + ncfg.context_dim, ncfg.dynamics_hidden, d)
        self.register_buffer("act_offset", torch.tensor(cfg.action_offset), persistent=False)
        self.register_buffer("act_scale", torch.tensor(cfg.action_scale), persistent=False)
        self.register_buffer("prop_offset", torch.tensor(cfg.proprio_offset), persistent=False)
        self.register_buffer("prop_scale", torch.tensor(cfg.proprio_scale), persistent=False)

    # ------------------------------------------------------------ inputs

    def rgb_frames(self, rgb: Tensor) -> Tensor:
        """(N, S, S, 3) uint8 -> (N, 5, s, s): pooled, centred RGB; depth channels zero."""
        k = self.cfg.image_downsample
        n, side = rgb.shape[0], rgb.shape[1]
        x = rgb.float()
        if k > 1:
            s = side // k
            x = x.view(n, s, k, s, k, 3).mean(dim=(2, 4))  # (N, s, s, 3)
        x = x.permute(0, 3, 1, 2) * (1.0 / 255.0) - 0.5  # (N, 3, s, s)
        return torch.cat([x, torch.zeros_like(x[:, :2])], dim=1)  # (N, 5, s, s)

    def encode_rgb(self, rgb: Tensor) -> Tensor:
        """(B, J, S, S, 3) -> z (B, J, D)."""
        b, j = rgb.shape[:2]
        z: Tensor = self.obs(self.rgb_frames(rgb.flatten(0, 1)))[1]
        return z.view(b, j, -1)

    def norm_action(self, a: Tensor) -> Tensor:
        return (a - self.act_offset) / self.act_scale

    def denorm_action(self, a: Tensor) -> Tensor:
        return a * self.act_scale + self.act_offset

    # ------------------------------------------------------------ model

    def encode(self, x: ModelInputs, goal: bool = True) -> tuple[Tensor, Tensor, Tensor | None]:
        """Context -> (history latents (B, T, D), c_t (B, C), goal latent (B, D) or None)."""
        cfg = self.cfg
        b, t = x.rgb.shape[:2]
        frames = [x.rgb.flatten(0, 1)] + ([x.goal_rgb] if goal else [])
        z = self.obs(self.rgb_frames(torch.cat(frames, dim=0)))[1]  # (B*T [+ B], D)
        z_hist = z[: b * t].view(b, t, -1)  # (B, T, D)
        lidar = (x.lidar[:, -1] / cfg.lidar_max_range).clamp(0.0, 1.0)  # (B, N)
        sectors = lidar.view(b, cfg.lidar_sectors, -1).amin(dim=-1)  # (B, sectors)
        prop = (x.proprio - self.prop_offset) / self.prop_scale  # (B, T, 6)
        mode = F.one_hot(x.mode_hist[:, -1], N_MODES).float()  # (B, M)
        feats = [z_hist.flatten(1), prop.flatten(1), self.norm_action(x.past_actions).flatten(1),
                 sectors, mode]
        c = self.context(torch.cat(feats, dim=1))  # (B, C)
        return z_hist, c, (z[b * t:] if goal else None)

    def rollout(self, z0: Tensor, c: Tensor, actions: Tensor) -> Tensor:
        """z0 (P, D), c (P, C), normalised actions (P, H, 4) -> ẑ_{t+1..t+H} (P, H, D)."""
        z, out = z0, []
        d = self.cfg.latent_dim
        # f without nn.Module's dispatch: CEM runs this loop ~130 times a plan, and the
        # dispatch was a fifth of its time (bit for bit: tests/baselines/test_nwm_rollout.py)
        for k in range(actions.shape[1]):
            u = torch.cat([z, actions[:, k], c + self.step[k]], dim=-1)  # (P, D + 4 + C)
            z = F.layer_norm(z + self.dynamics.direct(u), (d,))
            out.append(z)
        return torch.stack(out, dim=1)  # (P, H, D)


def build_nwm(cfg: ModelConfig, ncfg: NWMConfig, seed: int) -> LatentWorldModel:
    """A freshly initialised world model, deterministic in ``seed`` (the joint model's init)."""
    model = LatentWorldModel(cfg, ncfg)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


def _masked(x: Tensor, m: Tensor) -> Tensor:
    return (x * m).sum() / m.sum().clamp(min=1e-6)


def nwm_loss(model: LatentWorldModel, target: TargetEncoder, x: ModelInputs, y: Targets,
             w: LossWeights, future_idx: Tensor) -> tuple[Tensor, dict[str, float]]:
    """λ_f L_future + λ_v L_variance of the action-conditioned rollout (module docstring)."""
    z_hist, c, _ = model.encode(x, goal=False)
    z_hat = model.rollout(z_hist[:, -1], c, model.norm_action(y.action))  # (B, H, D)
    with torch.no_grad():
        fut = y.future_rgb[:, future_idx]  # (B, J, S, S, 3)
        b, j = fut.shape[:2]
        z_star = target.enc(model.rgb_frames(fut.flatten(0, 1)))[1].view(b, j, -1)  # (B, J, D)
    m = y.valid.float() * y.weight[:, None]  # (B, H)
    err = (z_hat[:, future_idx] - z_star).pow(2).mean(-1)  # (B, J)
    std = torch.sqrt(z_hist.flatten(0, 1).var(dim=0) + 1e-4)  # (D,)
    terms = {"future": _masked(err, m[:, future_idx]), "variance": F.relu(1.0 - std).mean()}
    loss = w.future * terms["future"] + w.variance * terms["variance"]
    with torch.no_grad():
        hold = (z_hist[:, -1:] - z_star).pow(2).mean(-1)  # the "nothing moves" predictor
        logs = {k: float(v) for k, v in terms.items()}
        logs.update(loss=float(loss), hold_future=float(_masked(hold, m[:, future_idx])),
                    latent_std=float(std.mean()))
    return loss, logs
