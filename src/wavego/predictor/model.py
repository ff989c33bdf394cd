"""W_θ, the joint world–action predictor of eq:world-action, in PyTorch.

Data flow for a batch of B contexts (T = h + 1 history steps, H = 16, D = latent_dim):

* ``E_obs`` (conv trunk + projection) maps one RGB-D frame to a feature map and a latent
  z ∈ R^D. Frames are average-pooled by ``image_downsample`` (64 → 32 by default) before the
  trunk: at 64×64 the first conv alone would cost 4× the whole trunk at 32×32, and the CPU
  budget (2 cores, ~2 ms batch-1) does not allow it. The goal image goes through the same
  trunk (a "depth present" channel tells it apart; there is no goal depth) so goal and
  observation features live in one space, then through its own projection (``E_goal``).
* ``E_vis`` (eq:fusion's h_t): query tokens = the current frame's g×g spatial tokens, one
  token per history frame (its z) and one LiDAR token per history step (sector minima).
* ``E_lang`` gives one token for the language (a learned null token when ``has_language``
  is False) and ``E_task`` one for c_t; with the goal tokens, a mode token and μ_t they form
  the keys of the cross-attention ``Attn(h_t, [E_goal(g); E_lang(l, c_t); μ_t])``.
* ``E_node`` (``ModelConfig.node_input``, the route setting): c_t's next route node
  (`batch.encode_node`: body-frame offset, bearing, heading, distance, required mode, last,
  and a "no node" flag in the image setting) -> one more context key *and* a part of the
  pooled vector the heads read, so "which way" does not have to be recovered from the room
  layout (measured before it: the first turn matched the expert as often with another
  episode's goal image as with the right one).
* ``E_mot`` gives μ_t ∈ R^64 (eq:motion-token) from the history's visual motion, the
  proprioception x_{t-h:t}, the executed actions a_{t-h:t-1} and optional tracking
  features τ. Stop-gradient, as we read §Multimodal Context ("stop-gradient operations to
  limit the encoding of goal identity in the motion token"): E_mot sees only the
  *differences* z_k - z_{k-1} of *detached* frame latents, so (i) it gets visual motion,
  not absolute appearance (which is what identifies a goal), and (ii) no gradient from the
  goal-conditioned losses reaches the visual encoder through μ_t; μ_t's own MLP is trained
  end to end. The motion probes (`wavego.predictor.probes`) test what μ_t encodes.
* The joint head (conditioned again on c_t, the mode and μ_t) gives for each j = 1..H:
  an ensemble of E latent heads ẑ^e_{t+j} (disagreement = their variance), a diagonal
  Gaussian over the normalised (vx, vy, wz, posture) action â_{t+j-1} (entropy), mode
  logits m̂_{t+j-1} and two auxiliary cues ν̂ (clearance, continuation logit).
* ``disp`` (``ModelConfig.displacement_head``): the paper's auxiliary "target
  displacement", the next node's and the goal's true (dx, dy) predicted from the pooled
  context (`wavego.predictor.losses`).
* ``inverse`` is the inverse-dynamics model (z_a, z_b) → a used by L_inverse and
  L_consistency (`wavego.predictor.losses`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from wavego.predictor.batch import ACTION_DIM, DISP_DIM, NODE_DIM, PROPRIO_DIM, TASK_DIM
from wavego.predictor.config import ModelConfig
from wavego.robot_spec import MODES

N_MODES = len(MODES)
N_CUES = 2  # clearance (normalised min LiDAR range at t+j), continuation logit
IN_CHANNELS = 5  # rgb, depth, depth-present


class ModelInputs(NamedTuple):
    """Tensors of one batch of contexts (see `wavego.predictor.batch.Batch`)."""

    rgb: Tensor  # uint8 (B, T, S, S, 3)
    depth: Tensor  # float32 (B, T, S, S) metres
    lidar: Tensor  # float32 (B, T, N) metres
    proprio: Tensor  # float32 (B, T, 6)
    mode_hist: Tensor  # int64 (B, T)
    past_actions: Tensor  # float32 (B, T-1, 4)
    goal_rgb: Tensor  # uint8 (B, S, S, 3)
    language: Tensor  # int64 (B, L)
    has_language: Tensor  # bool (B,)
    task_state: Tensor  # float32 (B, TASK_DIM)
    node: Tensor  # float32 (B, NODE_DIM) c_t's next route node (`batch.encode_node`)


DISP_SCALE = 4.0  # m: the displacement head predicts offsets / DISP_SCALE


class ModelOutputs(NamedTuple):
    latent: Tensor  # (B, H, E, D) ensemble of ẑ_{t+1..t+H}
    act_mean: Tensor  # (B, H, 4) normalised action means
    act_log_std: Tensor  # (B, H, 4)
    mode_logits: Tensor  # (B, H, M)
    cues: Tensor  # (B, H, N_CUES) raw cue outputs
    z_hist: Tensor  # (B, T, D) online latents of the history frames
    motion: Tensor  # (B, 64) μ_t
    # chunk-level action mixture (`ModelConfig.action_modes` = M): weights' logits (B, M)
    # (zeros (B, 1) for M = 1); act_mean / act_log_std above are the component of largest
    # weight; all components (B, M, H, 4) when M > 1, else None
    act_logits: Tensor | None = None
    act_means: Tensor | None = None
    act_log_stds: Tensor | None = None
    # target displacement (`ModelConfig.displacement_head`): (B, 4) next node (dx, dy),
    # goal (dx, dy) in the body frame / DISP_SCALE; None without the head
    displacement: Tensor | None = None


# ---------------------------------------------------------------- building blocks


class ConvTrunk(nn.Module):
    """Stride-2 3×3 convs with GELU: (N, 5, s, s) -> (N, C, s / 2**n, s / 2**n)."""

    def __init__(self, channels: tuple[int, ...]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = IN_CHANNELS
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.GELU()]
            c_in = c
        self.net = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.net(x)
        return out


class ObsEncoder(nn.Module):
    """E_obs: one frame -> (feature map (N, C, g, g), latent z (N, D), layer-normalised)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.trunk = ConvTrunk(cfg.conv_channels)
        self.proj = nn.Linear(cfg.conv_channels[-1], cfg.latent_dim)
        self.latent_dim = cfg.latent_dim

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        fm = self.trunk(x)  # (N, C, g, g)
        z = self.proj(fm.mean(dim=(2, 3)))  # (N, D)
        return fm, F.layer_norm(z, (self.latent_dim,))


class MLP(nn.Module):
    def __init__(self, d_in: int, d_hidden: int, d_out: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(d_in, d_hidden)
        self.fc2 = nn.Linear(d_hidden, d_out)

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.fc2(F.gelu(self.fc1(x)))
        return out

    def direct(self, x: Tensor) -> Tensor:
        """`forward`'s ops without nn.Module's per-call dispatch (bit for bit the same), for
        a loop that steps a small MLP many times (NWM + CEM's rollout)."""
        return F.linear(F.gelu(F.linear(x, self.fc1.weight, self.fc1.bias)),
                        self.fc2.weight, self.fc2.bias)


class CrossBlock(nn.Module):
    """Pre-norm cross-attention (queries: visual tokens, keys: context tokens) + MLP."""

    def __init__(self, d: int, n_heads: int, mlp_ratio: int) -> None:
        super().__init__()
        self.n_heads = n_heads
        self.ln_q = nn.LayerNorm(d)
        self.ln_kv = nn.LayerNorm(d)
        self.q = nn.Linear(d, d)
        self.kv = nn.Linear(d, 2 * d)
        self.out = nn.Linear(d, d)
        self.ln_mlp = nn.LayerNorm(d)
        self.mlp = MLP(d, mlp_ratio * d, d)

    def forward(self, h: Tensor, ctx: Tensor) -> Tensor:
        b, nq, d = h.shape
        nk = ctx.shape[1]
        dh = d // self.n_heads
        q = self.q(self.ln_q(h)).view(b, nq, self.n_heads, dh).transpose(1, 2)  # (B, nh, Nq, dh)
        k, v = self.kv(self.ln_kv(ctx)).split(d, dim=2)
        k = k.reshape(b, nk, self.n_heads, dh).transpose(1, 2)  # (B, nh, Nk, dh)
        v = v.reshape(b, nk, self.n_heads, dh).transpose(1, 2)  # (B, nh, Nk, dh)
        a = F.scaled_dot_product_attention(q, k, v)  # (B, nh, Nq, dh)
        h = h + self.out(a.transpose(1, 2).reshape(b, nq, d))  # (B, Nq, d)
        out: Tensor = h + self.mlp(self.ln_mlp(h))
        return out


class LanguageEncoder(nn.Module):
    """E_lang: mean of token embeddings over non-padding ids; the null token when absent."""

    def __init__(self, vocab: int, d: int) -> None:
        super().__init__()
        self.embed = nn.Embedding(vocab, d)
        self.proj = nn.Linear(d, d)
        self.null = nn.Parameter(torch.zeros(d))

    def forward(self, ids: Tensor, has_language: Tensor) -> Tensor:
        keep = (ids > 0).float().unsqueeze(-1)  # (B, L, 1)
        e = (self.embed(ids) * keep).sum(1) / keep.sum(1).clamp(min=1.0)  # (B, d)
        tok = self.proj(e)
        return torch.where(has_language.unsqueeze(-1), tok, self.null.expand_as(tok))  # (B, d)


class MotionEncoder(nn.Module):
    """E_mot (eq:motion-token): visual motion, proprio, past actions, tracking -> μ_t."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        h, t = cfg.history, cfg.steps
        d_in = h * cfg.latent_dim + t * PROPRIO_DIM + h * ACTION_DIM + t * cfg.tracking_dim
        self.mlp = MLP(d_in, cfg.motion_hidden, cfg.motion_dim)
        self.motion_dim = cfg.motion_dim
        self.tracking_dim = cfg.tracking_dim

    def forward(self, z_hist: Tensor, proprio: Tensor, past: Tensor,
                tracking: Tensor | None) -> Tensor:
        zs = z_hist.detach()  # stop-gradient: no fusion gradient into E_obs through μ_t
        dz = (zs[:, 1:] - zs[:, :-1]).flatten(1)  # (B, h*D) visual motion only
        parts = [dz, proprio.flatten(1), past.flatten(1)]  # (B, T*6), (B, h*4)
        if self.tracking_dim:
            if tracking is None:  # optional features not supplied: zeros
                tracking = proprio.new_zeros(proprio.shape[0], proprio.shape[1], self.tracking_dim)
            parts.append(tracking.flatten(1))  # (B, T*τ)
        mu = self.mlp(torch.cat(parts, dim=1))
        return F.layer_norm(mu, (self.motion_dim,))  # (B, 64)


class JointHead(nn.Module):
    """Per-step heads for j = 1..H from the pooled context g (B, d_head)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        dh, e, eh, d = cfg.head_hidden, cfg.ensemble, cfg.ensemble_hidden, cfg.latent_dim
        self.step = nn.Parameter(torch.zeros(cfg.horizon, dh))
        self.ln = nn.LayerNorm(dh)
        self.mlp = MLP(dh, 2 * dh, dh)
        self.action = nn.Linear(dh, 2 * ACTION_DIM * cfg.action_modes)
        self.mode = nn.Linear(dh, N_MODES)
        self.cues = nn.Linear(dh, N_CUES)
        # the ensemble: member e is fc2_e(gelu(fc1_e(f))) -> Δz; fc1 of all members is one
        # Linear, fc2 a batched matmul over members
        self.n_members, self.member_hidden = e, eh
        self.ens1 = nn.Linear(dh, e * eh)
        self.w2 = nn.Parameter(torch.zeros(e, 1, eh, d))
        self.b2 = nn.Parameter(torch.zeros(e, 1, 1, d))
        self.log_std_min = math.log(cfg.action_std_min)
        # softplus(raw + std_bias) = -log σ_min at raw = 0: σ starts near 1 (normalised units)
        self.std_bias = math.log(math.expm1(-self.log_std_min)) if cfg.action_std_min < 1 else 0.0

    def forward(self, g: Tensor, z_now: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        f = g.unsqueeze(1) + self.step  # (B, H, dh)
        f = f + self.mlp(self.ln(f))  # (B, H, dh)
        mean, raw_std = self.action(f).chunk(2, dim=-1)  # (B, H, 4·M) each
        log_std = self.log_std_min + F.softplus(raw_std + self.std_bias)  # σ >= σ_min
        b, h = f.shape[:2]
        u = F.gelu(self.ens1(f)).view(b, h, self.n_members, self.member_hidden)  # (B,H,E,eh)
        dz = torch.matmul(u.permute(2, 0, 1, 3), self.w2) + self.b2  # (E, B, H, D)
        latent = z_now[:, None, None, :] + dz.permute(1, 2, 0, 3)  # (B, H, E, D) residual
        return latent, mean, log_std, self.mode(f), self.cues(f)


# ---------------------------------------------------------------- the model


class WorldActionModel(nn.Module):
    """W_θ: context C_t -> H joint steps (ẑ, â, m̂, ν̂). See the module docstring."""

    act_offset: Tensor  # (4,) buffers of the action / proprio normalisation
    act_scale: Tensor
    prop_offset: Tensor  # (6,)
    prop_scale: Tensor

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, g2, t = cfg.d_model, cfg.grid ** 2, cfg.steps
        c_last = cfg.conv_channels[-1]
        self.obs = ObsEncoder(cfg)
        self.vis_tok = nn.Linear(c_last, d)
        self.goal_tok = nn.Linear(c_last, d)  # E_goal's projection
        self.z_tok = nn.Linear(cfg.latent_dim, d)
        self.lidar_tok = nn.Linear(cfg.lidar_sectors, d)
        self.pos_vis = nn.Parameter(torch.zeros(g2, d))
        self.pos_goal = nn.Parameter(torch.zeros(g2, d))
        self.time_z = nn.Parameter(torch.zeros(t, d))
        self.time_lidar = nn.Parameter(torch.zeros(t, d))
        self.lang = LanguageEncoder(cfg.vocab_size, d)
        self.task = MLP(TASK_DIM, d, d)
        self.mode_emb = nn.Embedding(N_MODES, d)
        self.motion = MotionEncoder(cfg)
        self.motion_tok = nn.Linear(cfg.motion_dim, d)
        # E_node: the route's next node, a key the visual queries attend to and a part of
        # the pooled vector (like c_t), so the heads see where the route goes directly
        self.node = MLP(NODE_DIM, d, d) if cfg.node_input else None
        n_extra = 5 if cfg.node_input else 4
        self.ctx_type = nn.Parameter(torch.zeros(n_extra, d))  # lang, task, mode, motion[, node]
        self.fusion = nn.ModuleList(
            CrossBlock(d, cfg.n_heads, cfg.mlp_ratio) for _ in range(cfg.fusion_layers))
        self.ln_pool = nn.LayerNorm(d)
        self.pool = nn.Linear(n_extra * d, cfg.head_hidden)
        self.head = JointHead(cfg)
        self.disp = MLP(cfg.head_hidden, cfg.head_hidden, DISP_DIM) \
            if cfg.displacement_head else None
        # weights of the chunk-level action mixture (M > 1 only)
        self.act_mix = nn.Linear(cfg.head_hidden, cfg.action_modes) \
            if cfg.action_modes > 1 else None
        self.inverse = MLP(3 * cfg.latent_dim, cfg.inverse_hidden, ACTION_DIM)
        self.register_buffer("act_offset", torch.tensor(cfg.action_offset), persistent=False)
        self.register_buffer("act_scale", torch.tensor(cfg.action_scale), persistent=False)
        self.register_buffer("prop_offset", torch.tensor(cfg.proprio_offset), persistent=False)
        self.register_buffer("prop_scale", torch.tensor(cfg.proprio_scale), persistent=False)

    # ------------------------------------------------------------ input normalisation

    def frames(self, rgb: Tensor, depth: Tensor, n_goal: int = 0) -> Tensor:
        """(N, S, S, 3) uint8 + (N - n_goal, S, S) metres -> (N, 5, s, s) trunk input.

        The last ``n_goal`` images are goal images: no depth, "depth present" channel 0.
        Each modality is pooled before the concatenation (4x less data to copy).
        """
        k = self.cfg.image_downsample
        n, side = rgb.shape[0], rgb.shape[1]
        x, d = rgb.float(), depth
        if k > 1:  # k×k block means in NHWC, before the channel transpose (cheaper)
            s = side // k
            x = x.view(n, s, k, s, k, 3).mean(dim=(2, 4))  # (N, s, s, 3)
            d = d.view(d.shape[0], s, k, s, k).mean(dim=(2, 4))  # (N - n_goal, s, s)
        x = x.permute(0, 3, 1, 2)  # (N, 3, s, s)
        d = d.unsqueeze(1)  # (N - n_goal, 1, s, s)
        x = x * (1.0 / 255.0) - 0.5
        d = (d * (1.0 / self.cfg.depth_max)).clamp(0.0, 1.0)
        present = torch.ones_like(d)
        if n_goal:
            pad = torch.zeros_like(x[:n_goal, :1])  # (n_goal, 1, s, s)
            d = torch.cat([d, pad], dim=0)
            present = torch.cat([present, pad], dim=0)
        return torch.cat([x, d, present], dim=1)  # (N, 5, s, s)

    def norm_action(self, a: Tensor) -> Tensor:
        return (a - self.act_offset) / self.act_scale

    def denorm_action(self, a: Tensor) -> Tensor:
        return a * self.act_scale + self.act_offset

    def lidar_sectors(self, lidar: Tensor) -> Tensor:
        """(..., N) metres -> (..., sectors) normalised sector minima."""
        n = self.cfg.lidar_sectors
        x = (lidar / self.cfg.lidar_max_range).clamp(0.0, 1.0)
        return x.reshape(*x.shape[:-1], n, -1).amin(dim=-1)  # (..., sectors)

    def encode_future(self, rgb: Tensor, depth: Tensor) -> Tensor:
        """(B, J, S, S, 3), (B, J, S, S) -> z (B, J, D) with this model's E_obs."""
        b, j = rgb.shape[:2]
        z: Tensor = self.obs(self.frames(rgb.flatten(0, 1), depth.flatten(0, 1)))[1]
        return z.view(b, j, -1)  # (B, J, D)

    # ------------------------------------------------------------ forward

    def forward(self, x: ModelInputs, tracking: Tensor | None = None) -> ModelOutputs:
        cfg = self.cfg
        b, t = x.rgb.shape[:2]
        g2 = cfg.grid ** 2
        # one trunk call for the T history frames and the goal image
        rgb = torch.cat([x.rgb.flatten(0, 1), x.goal_rgb], dim=0)  # (B*T + B, S, S, 3)
        fm, z = self.obs(self.frames(rgb, x.depth.flatten(0, 1), n_goal=b))  # (B*T+B, C, g, g)
        c = fm.shape[1]
        fm_obs = fm[: b * t].view(b, t, c, g2)  # (B, T, C, g*g)
        fm_goal = fm[b * t:].view(b, c, g2)  # (B, C, g*g)
        z_hist = z[: b * t].view(b, t, -1)  # (B, T, D)

        # E_vis: query tokens h_t
        vis = self.vis_tok(fm_obs[:, -1].transpose(1, 2)) + self.pos_vis  # (B, g*g, d)
        hist = self.z_tok(z_hist) + self.time_z  # (B, T, d)
        lid = self.lidar_tok(self.lidar_sectors(x.lidar)) + self.time_lidar  # (B, T, d)
        h = torch.cat([vis, hist, lid], dim=1)  # (B, g*g + 2T, d)

        # context keys: E_goal, E_lang(l, c_t), mode, μ_t
        goal = self.goal_tok(fm_goal.transpose(1, 2)) + self.pos_goal  # (B, g*g, d)
        lang = self.lang(x.language, x.has_language)  # (B, d)
        task = self.task(x.task_state)  # (B, d)
        mode = self.mode_emb(x.mode_hist[:, -1])  # (B, d)
        prop = (x.proprio - self.prop_offset) / self.prop_scale  # (B, T, 6)
        mu = self.motion(z_hist, prop, self.norm_action(x.past_actions), tracking)  # (B, 64)
        mot = self.motion_tok(mu)  # (B, d)
        parts = [lang, task, mode, mot]
        if self.node is not None:
            parts.append(self.node(x.node))  # (B, d)
        extra = torch.stack(parts, dim=1) + self.ctx_type  # (B, 4 or 5, d)
        ctx = torch.cat([goal, extra], dim=1)  # (B, g*g + 4 or 5, d)

        for block in self.fusion:
            h = block(h, ctx)  # (B, Nq, d)
        pooled = torch.cat([self.ln_pool(h).mean(1), *parts[1:]], dim=1)  # (B, 4d or 5d)
        gvec = self.pool(pooled)  # (B, head_hidden)
        latent, mean, log_std, mode_logits, cues = self.head(gvec, z_hist[:, -1])
        disp = None if self.disp is None else self.disp(gvec)  # (B, 4)
        if self.act_mix is None:
            return ModelOutputs(latent, mean, log_std, mode_logits, cues, z_hist, mu,
                                gvec.new_zeros(b, 1), displacement=disp)
        n_mix, h_steps = cfg.action_modes, mean.shape[1]
        means = mean.view(b, h_steps, n_mix, -1).transpose(1, 2)  # (B, M, H, 4)
        log_stds = log_std.view(b, h_steps, n_mix, -1).transpose(1, 2)  # (B, M, H, 4)
        logits = self.act_mix(gvec)  # (B, M)
        pick = logits.argmax(dim=-1)[:, None, None, None].expand(b, 1, h_steps, means.shape[-1])
        best = torch.gather(means, 1, pick)[:, 0]  # (B, H, 4) the most probable chunk
        best_log_std = torch.gather(log_stds, 1, pick)[:, 0]
        return ModelOutputs(latent, best, best_log_std, mode_logits, cues, z_hist, mu,
                            logits, means, log_stds, disp)


def init_weights(model: nn.Module, generator: torch.Generator) -> None:
    """Deterministic initialisation from ``generator`` (no global seeding).

    Linear/conv weights ~ N(0, 1/fan_in) (×2 for convs, GELU), biases zero, embeddings and
    learned tokens N(0, 0.02²), LayerNorms identity; ensemble members get independent draws.
    """
    for mod in model.modules():
        if isinstance(mod, nn.Linear | nn.Conv2d):
            fan_in = mod.weight[0].numel()
            gain = 2.0 if isinstance(mod, nn.Conv2d) else 1.0
            with torch.no_grad():
                mod.weight.normal_(0.0, math.sqrt(gain / fan_in), generator=generator)
                if mod.bias is not None:
                    mod.bias.zero_()
        elif isinstance(mod, nn.Embedding):
            with torch.no_grad():
                mod.weight.normal_(0.0, 0.02, generator=generator)
        elif isinstance(mod, nn.LayerNorm):
            with torch.no_grad():
                mod.weight.fill_(1.0)
                mod.bias.zero_()
    for name, p in model.named_parameters(recurse=True):
        leaf = name.rsplit(".", 1)[-1]
        with torch.no_grad():
            if leaf in ("pos_vis", "pos_goal", "time_z", "time_lidar", "ctx_type", "null",
                        "step"):
                p.normal_(0.0, 0.02, generator=generator)
            elif leaf == "w2":
                p.normal_(0.0, math.sqrt(1.0 / p.shape[2]), generator=generator)
            elif leaf == "b2":
                p.zero_()


def build_model(cfg: ModelConfig, seed: int) -> WorldActionModel:
    """A freshly initialised model, deterministic in ``seed``."""
    model = WorldActionModel(cfg)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
