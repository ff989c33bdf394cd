"""The MuJoCo image-goal navigation world. Importing it registers the Gymnasium ids
`wavego/ImageNav-v0` (the hybrid Dict action in SI units) and `wavego/ImageNavFlat-v0` (the
same env with one normalised Box action and image-shaped depth, for standard RL libraries:
`wavego.sim.wrappers`).

Importing this package loads Gymnasium and nothing heavier: the entry points are strings, so
MuJoCo and the env module load on the first ``gymnasium.make``. ``import wavego`` with
Gymnasium already loaded imports this package, so ``gymnasium.make("wavego:wavego/ImageNav-v0")``
works in a fresh interpreter (Gymnasium 1.x has no entry-point plugins; the ``module:`` prefix
is its way to name the registering module).

``max_episode_steps`` is finite and never binds before the episode's own timeout: the longest
timeout an episode file may hold (`episode_limits.TIMEOUT_LIMIT_S`) over the default 0.1 s
command step. The env itself truncates at its episode's ``timeout_s`` (80 s at most in the
generated suites: 800 steps).
"""

import gymnasium as gym

from wavego.sim.episode_limits import TIMEOUT_LIMIT_S

ENV_ID = "wavego/ImageNav-v0"
FLAT_ENV_ID = "wavego/ImageNavFlat-v0"
COMMAND_S = 0.1  # SimConfig().command_s (tests/sim/test_gym_conventions.py holds them equal)
MAX_EPISODE_STEPS = round(TIMEOUT_LIMIT_S / COMMAND_S)

for _id, _entry in ((ENV_ID, "wavego.sim.env:ImageNavEnv"),
                    (FLAT_ENV_ID, "wavego.sim.wrappers:ImageNavFlatEnv")):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=MAX_EPISODE_STEPS)

__all__ = ["ENV_ID", "FLAT_ENV_ID", "MAX_EPISODE_STEPS"]
