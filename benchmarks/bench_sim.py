"""Environment speed: env steps per second (RGB-D 64×64 + LiDAR 360 every step) against a bare
loop of the same physics and ray casts, measured in the same run.

    python benchmarks/bench_sim.py [--steps 2000] [--episodes 3]

One env step is one 0.1 s command step: 20 physics steps, one camera frame (10 Hz) and two
LiDAR scans (20 Hz). The bare loop does exactly that work with no controller, sensor queues,
noise, contact bookkeeping or observation assembly. Goals (issue 20): ≥ 800 env steps/s on
one core, env at most 1.3× the bare loop's time; each printed with met / not met. Prints;
asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import make_suite

GOAL_RATE = 800.0  # env steps/s on one core
GOAL_RATIO = 1.3  # env time / bare-loop time


def _verdict(ok: bool) -> str:
    return "met" if ok else "not met"


def _env_rate(env: ImageNavEnv, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    action = {"drive": np.zeros(3, np.float32), "posture": np.array([0.34], np.float32),
              "mode_event": 0, "done": 0}
    t0 = time.perf_counter()
    for _ in range(steps):
        action["drive"] = np.array([rng.uniform(0.0, 1.0), 0.0, rng.uniform(-1.0, 1.0)],
                                   np.float32)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=seed)
    return steps / (time.perf_counter() - t0)


def _bare_rate(env: ImageNavEnv, steps: int) -> float:
    world = env.world
    if world is None:
        raise RuntimeError("reset the env first")
    m, d = world.model, world.data
    cam, lidar = world.camera, world.lidar
    cs, ls = m.site("camera").id, m.site("lidar").id
    n_phys = round(world.cfg.command_s / world.cfg.physics_dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        for k in range(n_phys):
            mujoco.mj_step(m, d)
            if k == 0:
                cam.render(d, d.site_xpos[cs], d.site_xmat[cs])
            if k % 10 == 0:
                lidar.scan(d, d.site_xpos[ls], 0.0)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--episodes", type=int, default=3)
    args = p.parse_args()
    episodes = make_suite("id", args.episodes, 0)
    env_rates, bare_rates = [], []
    for i, ep in enumerate(episodes):
        env = ImageNavEnv([ep])
        env.reset(seed=i)
        env_rates.append(_env_rate(env, args.steps, i))
        env.reset(seed=i)
        bare_rates.append(_bare_rate(env, args.steps))
        ngeom = env.world.model.ngeom if env.world else 0
        print(f"{ep.id}: geoms={ngeom} env={env_rates[-1]:.0f} steps/s "
              f"bare={bare_rates[-1]:.0f} steps/s ratio={bare_rates[-1] / env_rates[-1]:.2f}x")
    env_med, bare_med = statistics.median(env_rates), statistics.median(bare_rates)
    ratio = bare_med / env_med
    print(f"median: env {env_med:.0f} steps/s (goal >= {GOAL_RATE:.0f}: "
          f"{_verdict(env_med >= GOAL_RATE)}), bare loop {bare_med:.0f} steps/s, "
          f"env/bare time ratio {ratio:.2f}x (goal <= {GOAL_RATIO}x: "
          f"{_verdict(ratio <= GOAL_RATIO)})")


if __name__ == "__main__":
    main()
