"""Noise on the *executed* commands of an expert rollout, so the data holds recoveries.

The expert's clean action stays the label; what the robot actually gets is

* the expert drive plus temporally correlated Ornstein–Uhlenbeck noise per channel (stationary
  std ``ou_sigma``, correlation time ``1 / ou_theta``),
* plus, now and then, a short perturbation burst: a constant offset held for a few steps,
* clipped to the current mode's limits and validity mask (what the controller would apply),

and only while the expert drives (phase DRIVE): at switch points and at the goal the expert
must be able to settle, else no transition would ever start.

Deliberately premature mode events (`PrematureEvent`) make failed transitions appear with an
observable cause: a mode event issued while the robot still moves (instability), or standing
up while crouched under a low barrier (head strike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wavego.errors import ConfigError
from wavego.robot_spec import ModeLimits

Drive = tuple[float, float, float]


@dataclass(frozen=True)
class NoiseConfig:
    """Executed-command noise. ``scale = 0`` turns it off (labels = executed commands)."""

    scale: float = 1.0  # multiplies every noise term
    ou_theta: float = 1.0  # 1/s: mean reversion of the OU process
    ou_sigma: tuple[float, float, float] = (0.12, 0.06, 0.25)  # stationary std (vx, vy, wz)
    burst_prob: float = 0.015  # per command step, chance that a burst starts
    burst_steps: tuple[int, int] = (3, 8)  # burst duration range (command steps, inclusive)
    burst_amplitude: tuple[float, float, float] = (0.5, 0.3, 1.0)  # offset ~ U(-a, a)
    clean_episode_prob: float = 0.15  # share of episodes executed without noise
    premature_prob: float = 0.3  # share of episodes with one premature mode event while moving
    premature_window: tuple[int, int] = (15, 150)  # command steps: earliest trigger drawn here
    stand_under_barrier_prob: float = 0.5  # crouched under a barrier: stop and stand up
    step_s: float = 0.1  # command step (s)

    def __post_init__(self) -> None:
        for name in ("scale", "ou_theta", "step_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(name, value, "must be a finite number >= 0")
        if self.step_s <= 0:
            raise ConfigError("step_s", self.step_s, "must be positive")
        for name in ("ou_sigma", "burst_amplitude"):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(v) and v >= 0 for v in value):
                raise ConfigError(name, value, "need 3 finite values >= 0 (vx, vy, wz)")
        for name in ("burst_prob", "clean_episode_prob", "premature_prob",
                     "stand_under_barrier_prob"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(name, value, "must be a probability in [0, 1]")
        for name in ("burst_steps", "premature_window"):
            lo, hi = getattr(self, name)
            if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi):
                raise ConfigError(name, (lo, hi), "need integers 1 <= min <= max")

    def to_dict(self) -> dict[str, object]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


DEFAULT_NOISE = NoiseConfig()

# what perturbed the executed command at a step (stored per step as ``perturb``)
PERTURB_NONE = 0
PERTURB_NOISE = 1  # OU noise only
PERTURB_BURST = 2  # a burst is active
PERTURB_PREMATURE = 3  # a deliberately premature mode event was issued
PERTURB_HOLD = 4  # held still (before a deliberate stand-up under a barrier)
PERTURB_POLICY = 5  # executed by the learned predictor (on-policy collection, `dagger`)


class CommandNoise:
    """One episode's noise process. Draws only from the generator it is given."""

    def __init__(self, config: NoiseConfig, rng: np.random.Generator) -> None:
        self.cfg = config
        self.rng = rng
        self.active = config.scale > 0 and bool(rng.uniform() >= config.clean_episode_prob)
        self._ou = np.zeros(3)
        self._burst = np.zeros(3)
        self._burst_left = 0

    def perturb(self, drive: Drive, limits: ModeLimits, driving: bool) -> tuple[Drive, int]:
        """The executed drive for the expert's ``drive`` and what perturbed it."""
        cfg = self.cfg
        dt, theta = cfg.step_s, cfg.ou_theta
        sigma = np.asarray(cfg.ou_sigma) * cfg.scale
        # the processes advance every step (so noise is correlated across short stops)
        self._ou += -theta * self._ou * dt + sigma * math.sqrt(2 * theta * dt) * \
            self.rng.standard_normal(3)
        if self._burst_left > 0:
            self._burst_left -= 1
        elif self.rng.uniform() < cfg.burst_prob:
            lo, hi = cfg.burst_steps
            self._burst_left = int(self.rng.integers(lo, hi + 1))
            amp = np.asarray(cfg.burst_amplitude) * cfg.scale
            self._burst = self.rng.uniform(-amp, amp)
        if not (self.active and driving):
            return limits.clip(drive), PERTURB_NONE
        offset = self._ou + (self._burst if self._burst_left > 0 else 0.0)
        noisy = limits.clip((drive[0] + float(offset[0]), drive[1] + float(offset[1]),
                             drive[2] + float(offset[2])))
        return noisy, PERTURB_BURST if self._burst_left > 0 else PERTURB_NOISE


@dataclass
class PrematureEvent:
    """When (at the earliest) this episode issues its one premature event while moving, and
    whether it stands up under a barrier when crouched beneath one."""

    trigger_step: int | None  # None: no premature event in this episode
    stand_under_barrier: bool
    fired: bool = False
    stood_up: bool = False

    @staticmethod
    def draw(config: NoiseConfig, rng: np.random.Generator) -> PrematureEvent:
        lo, hi = config.premature_window
        step = int(rng.integers(lo, hi + 1))
        fire = config.scale > 0 and bool(rng.uniform() < config.premature_prob)
        stand = config.scale > 0 and bool(rng.uniform() < config.stand_under_barrier_prob)
        return PrematureEvent(step if fire else None, stand)
