"""The homing suite: the goal in view, 2–3 m ahead — image homing on its own.

Issue 15 measured that the learned predictor does not home in on a goal it can see (1/20 from
2.3 m, facing the goal). This suite isolates that capability from exploration, doors, modes
and movers: each episode is a suite episode (same scene, same goal and goal image) whose start
is moved onto its reference path ``distance`` m (drawn in [lo, hi] from the episode's own
generator) before the goal, facing the goal, with

- the goal in line of sight (no wall or clutter between) and straight ahead,
- the last stretch in wheel mode (no mode switch between the new start and the goal),
- no movers and no terminal posture (reaching the goal region and declaring done is the
  task), and the suite's timeout rule applied to the new l*.

An episode whose last stretch does not qualify (a switch, the goal hidden by a wall or clutter
at every admissible distance) is skipped, so the suite is the first ``n`` that qualify. It is
a pure function of (source episodes, n, seed, config): `wavego episodes homing` writes it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wavego.errors import ConfigError, InfeasibleEpisode
from wavego.robot_spec import Mode
from wavego.sim.episodes import DEFAULT_SAMPLING, EpisodeSpec
from wavego.sim.planner import DEFAULT_PLANNER, line_of_sight, plan_path


@dataclass(frozen=True)
class HomingConfig:
    """Where a homing episode starts (m before the goal along the reference path)."""

    distance: tuple[float, float] = (2.0, 3.0)
    tries: int = 5  # distances drawn per source episode before it is skipped

    def __post_init__(self) -> None:
        lo, hi = self.distance
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.5 <= lo <= hi):
            raise ConfigError("distance", self.distance, "need 0.5 <= lo <= hi, finite")
        if isinstance(self.tries, bool) or not isinstance(self.tries, int) or self.tries < 1:
            raise ConfigError("tries", self.tries, "must be an integer >= 1")


def make_homing(source: Sequence[EpisodeSpec], n: int, seed: int,
                config: HomingConfig = HomingConfig()) -> list[EpisodeSpec]:
    """The first ``n`` homing episodes made from ``source`` (in order)."""
    if n < 1:
        raise ConfigError("n", n, "must be >= 1")
    out: list[EpisodeSpec] = []
    for k, ep in enumerate(source):
        rng = np.random.default_rng([seed, k, 0x40E])
        spec = _homing(ep, rng, config)
        if spec is not None:
            out.append(spec)
            if len(out) == n:
                return out
    raise ConfigError("n", n, f"only {len(out)} of {len(source)} source episodes qualify")


def _homing(ep: EpisodeSpec, rng: np.random.Generator, cfg: HomingConfig
            ) -> EpisodeSpec | None:
    grid = ep.scene().rasterize(DEFAULT_PLANNER.res)
    try:
        ref = plan_path(grid, ep.start[:2], ep.goal, ep.start_mode)
    except InfeasibleEpisode:
        return None
    dense = np.asarray(ref.dense, dtype=float)  # (M, 2)
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    to_goal = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])  # (M,) arc left to the goal
    for _ in range(cfg.tries):
        d = float(rng.uniform(*cfg.distance))
        i = int(np.argmin(np.abs(to_goal - d)))
        if any(m is not Mode.WHEEL for m in ref.dense_modes[i:]):
            continue  # a mode switch on the last stretch: not homing alone
        x, y = float(dense[i, 0]), float(dense[i, 1])
        if not line_of_sight(grid, ~grid.blocked, (x, y), ep.goal):
            continue
        yaw = math.atan2(ep.goal[1] - y, ep.goal[0] - x)  # facing it: in the middle of view
        try:
            rest = plan_path(grid, (x, y), ep.goal, Mode.WHEEL)
        except InfeasibleEpisode:
            continue
        if rest.required_modes != (Mode.WHEEL,):
            continue
        return dataclasses.replace(
            ep, id=f"home-{ep.id}", start=(round(x, 4), round(y, 4), round(yaw, 4)),
            start_mode=Mode.WHEEL, obstacles=(), terminal_mode=None,
            l_star=round(rest.length, 4), ref_modes=(Mode.WHEEL,),
            timeout_s=DEFAULT_SAMPLING.timeout.timeout(rest.length))
    return None
