"""NWM + CEM as the executor's `Predictor`: plan drive sequences in the world model's latent.

Per call: encode the context once (history latents, c_t, the goal image's latent z_g), then
`cem_plan` over the H-step drive sequence (vx, vy, wz) inside the current mode's command
limits, scoring each candidate by its rollout's squared latent distance to z_g,

    cost(a) = Σ_j w_j ‖ẑ_{t+j}(a) − z_g‖² / Σ_j w_j,   w_j = 1, w_H = terminal_weight,

all candidates of an iteration in one batched rollout. The posture is held at the current
body height and the mode at the current mode: the planner searches drive only (NWM has no
mode mechanism; a mode change is never proposed). The `Prediction`:

* ``action``: the plan; ``latent``: its rollout ẑ_{t+1..t+H};
* ``action_entropy``: Σ_c log(σ_c/σ_min) of the final CEM sampling distribution per step
  (``min_std`` is σ_min, so it is >= 0 and shrinks as the planner converges);
* ``disagreement``: the variance of the last elites' rollouts (mean over D) — the planner's
  own spread of futures; ``extra["goal_distance"]``: ‖ẑ_{t+j} − z_g‖² along the plan.

Compute cost: every call's wall-clock time (encode + plan + packing) is measured with
`time.perf_counter` and exposed as ``last_latency`` (the `MeasuredLatency` protocol), which the
runtime applies as the rollout's simulated latency (`TimingConfig.measured_predictor_latency`).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from wavego.baselines.config import CEMConfig
from wavego.baselines.nwm_cem.cem import CEMResult, cem_plan
from wavego.baselines.nwm_cem.nwm import LatentWorldModel
from wavego.executor.protocols import PredictionContext
from wavego.predictor.inference import context_arrays
from wavego.predictor.model import ModelInputs
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.types import Prediction


class NWMCEMPredictor:
    """A trained `LatentWorldModel` + CEM (see the module docstring); batch 1, eager torch."""

    name = "nwm_cem"

    def __init__(self, model: LatentWorldModel, cem: CEMConfig, robot: RobotSpec = DEFAULT_ROBOT,
                 threads: int = 1, rng: np.random.Generator | None = None) -> None:
        self.model = model.eval()
        self.cfg = model.cfg
        self.cem = cem
        self.robot = robot
        self.rng = rng if rng is not None else np.random.default_rng(cem.seed)
        self.last_latency: float | None = None
        self.latencies: list[float] = []
        self.last_plan: CEMResult | None = None
        torch.set_num_threads(threads)

    @torch.no_grad()
    def plan(self, context: PredictionContext
             ) -> tuple[CEMResult, np.ndarray, np.ndarray, np.ndarray]:
        """(CEM result in normalised units, rollout of the plan (H, D), rollouts of the last
        elites (E, H, D), goal latent (D,))."""
        arrays = context_arrays(context, self.cfg)
        x = ModelInputs(**{k: torch.from_numpy(np.ascontiguousarray(v))
                           for k, v in arrays.items()})
        z_hist, c, z_goal = self.model.encode(x)
        if z_goal is None:  # encode(goal=True) always returns it
            raise RuntimeError("the world model returned no goal latent")
        z0, goal = z_hist[:, -1], z_goal[0]  # (1, D), (D,)
        h = self.cfg.horizon
        weights = torch.ones(h, dtype=torch.float64)
        weights[-1] = self.cem.terminal_weight
        weights /= weights.sum()
        obs = context.observation
        posture = float(self.model.norm_action(
            torch.tensor([0.0, 0.0, 0.0, obs.proprio.body_height]))[3])

        def rollout(seqs: np.ndarray) -> torch.Tensor:
            a = torch.from_numpy(seqs).float()  # (P, H, 3) normalised drive
            full = torch.cat([a, a.new_full((*a.shape[:2], 1), posture)], dim=-1)  # (P, H, 4)
            p = a.shape[0]
            return self.model.rollout(z0.expand(p, -1), c.expand(p, -1), full)  # (P, H, D)

        def cost(seqs: np.ndarray) -> np.ndarray:
            d = (rollout(seqs) - goal).pow(2).sum(-1).double()  # (P, H)
            out: np.ndarray = (d * weights).sum(-1).numpy()
            return out

        lim = self.robot.limits[obs.mode]
        scale = np.asarray(self.cfg.action_scale[:3])
        offset = np.asarray(self.cfg.action_offset[:3])
        bounds = np.array(lim.bounds())  # (3, 2) physical
        mask = np.array(lim.mask)
        lo = np.where(mask, (bounds[:, 0] - offset) / scale, 0.0)
        hi = np.where(mask, (bounds[:, 1] - offset) / scale, 0.0)
        res = cem_plan(cost, lo, hi, h, self.cem, self.rng)
        z_plan = rollout(res.plan[None])[0].numpy()
        return res, z_plan, rollout(res.elites).numpy(), goal.numpy()

    def predict(self, context: PredictionContext) -> Prediction:
        t0 = time.perf_counter()
        res, z_plan, elites, goal = self.plan(context)
        obs = context.observation
        lim = self.robot.limits[obs.mode]
        scale = np.asarray(self.cfg.action_scale[:3])
        offset = np.asarray(self.cfg.action_offset[:3])
        drive = np.array([lim.clip((float(r[0]), float(r[1]), float(r[2])))
                          for r in res.plan * scale + offset])  # (H, 3) physical
        height = min(max(obs.proprio.body_height, lim.height[0]), lim.height[1])
        h = self.cfg.horizon
        std = np.maximum(res.std, 1e-12)
        entropy = np.where(np.array(lim.mask)[None], np.log(std / self.cem.min_std), 0.0)
        pred = Prediction(
            latent=z_plan.astype(np.float32),
            action=drive,
            posture=np.full(h, height),
            mode=(obs.mode,) * h,
            action_entropy=entropy.clip(min=0.0).sum(-1),
            disagreement=elites.var(axis=0).mean(axis=-1),
            extra={"goal_distance": ((z_plan - goal) ** 2).sum(-1).astype(np.float64)},
            stamp=obs.t, assumed_mode=context.mode, assumed_task=context.task_state)
        self.last_plan = res
        self.last_latency = time.perf_counter() - t0
        self.latencies.append(self.last_latency)
        return pred
