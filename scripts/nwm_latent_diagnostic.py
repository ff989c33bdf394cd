"""Is NWM + CEM's cost a distance to the goal? Rank views by latent distance and by metres.

    python scripts/nwm_latent_diagnostic.py                 # shipped checkpoints/nwm_cem
    python scripts/nwm_latent_diagnostic.py --views 64 --episodes 8

CEM plans toward the goal image by the squared distance between predicted latents and the
goal image's latent (docs/baselines.md). That only leads to the goal if the distance falls as
the camera nears the goal pose. For each of the first ``--episodes`` episodes of the homing
suite and of ``id`` this renders ``--views`` camera views at seeded random poses within
``--radius`` m of the goal image's pose (heading within a normal spread of ``--yaw-sd`` rad of
the goal's; movers hidden, as goal images are), encodes them with the world model's encoder
and prints, per episode and on average, Spearman's rank correlation of the latent distance
with (a) the distance in metres and (b) the heading error — and, as the trivial reference, the
same for the mean squared difference of the raw pixels (the encoder's own input, pooled as it
pools it). A cost CEM can follow ranks near views as near: ρ close to 1. No ground truth
enters the planner; this script is a measurement only.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch
from scipy.stats import spearmanr

from wavego.baselines.checkpoint import load_baseline
from wavego.baselines.nwm_cem.nwm import LatentWorldModel
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec, read_episodes


def _poses(goal: tuple[float, float, float], n: int, radius: float, yaw_sd: float,
           rng: np.random.Generator) -> tuple[list[tuple[float, float, float]], np.ndarray,
                                              np.ndarray]:
    gx, gy, gyaw = goal
    r = rng.uniform(0.0, radius, n)
    a = rng.uniform(-math.pi, math.pi, n)
    dyaw = rng.normal(0.0, yaw_sd, n)
    poses = [(gx + float(ri * math.cos(ai)), gy + float(ri * math.sin(ai)), gyaw + float(di))
             for ri, ai, di in zip(r, a, dyaw, strict=True)]
    return poses, r, np.abs(dyaw)


def _rho(x: np.ndarray, y: np.ndarray) -> float:
    return float(spearmanr(x, y).statistic)


def measure(model: LatentWorldModel, episode: EpisodeSpec, n: int, radius: float,
            yaw_sd: float, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """(ρ latent–metres, ρ latent–|heading error|, ρ pixels–metres, ρ pixels–heading)."""
    env = ImageNavEnv()
    obs, _ = env.reset(seed=0, options={"episode": episode})
    world = env.world
    if world is None:
        raise RuntimeError("env.reset() built no world")
    poses, metres, yaw_err = _poses(episode.goal_image_pose, n, radius, yaw_sd, rng)
    views = np.stack([world.render_view(p).rgb for p in poses] + [obs["goal_rgb"]])
    env.close()
    with torch.no_grad():
        frames = torch.from_numpy(views)
        z = model.encode_rgb(frames[None])[0]
        pix = model.rgb_frames(frames)[:, :3].flatten(1)
    latent = (z[:-1] - z[-1]).pow(2).sum(-1).numpy()
    pixels = (pix[:-1] - pix[-1]).pow(2).mean(-1).numpy()
    return (_rho(latent, metres), _rho(latent, yaw_err), _rho(pixels, metres),
            _rho(pixels, yaw_err))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default="checkpoints/nwm_cem")
    p.add_argument("--episodes", type=int, default=8, help="per suite (homing, id)")
    p.add_argument("--views", type=int, default=64)
    p.add_argument("--radius", type=float, default=4.0)
    p.add_argument("--yaw-sd", type=float, default=0.5)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    model = load_baseline(args.checkpoint, "nwm_cem").model
    if not isinstance(model, LatentWorldModel):
        raise TypeError(f"{args.checkpoint} holds no NWM world model")
    model.eval()
    rng = np.random.default_rng(args.seed)
    eps = [e for name in ("homing", "id")
           for e in read_episodes(Path("episodes") / f"{name}.jsonl")[: args.episodes]]
    out = []
    print(f"{'episode':<14} latent~m  latent~yaw  pixels~m  pixels~yaw   (Spearman ρ)")
    for ep in eps:
        row = measure(model, ep, args.views, args.radius, args.yaw_sd, rng)
        out.append(row)
        print(f"{ep.id:<14} {row[0]:8.2f}  {row[1]:10.2f}  {row[2]:8.2f}  {row[3]:10.2f}",
              flush=True)
    m = np.mean(np.array(out), axis=0)
    print(f"{'mean':<14} {m[0]:8.2f}  {m[1]:10.2f}  {m[2]:8.2f}  {m[3]:10.2f}   "
          f"({len(out)} episodes × {args.views} views, radius {args.radius} m, "
          f"heading sd {args.yaw_sd} rad, seed {args.seed})")


if __name__ == "__main__":
    main()
