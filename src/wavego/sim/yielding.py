"""Movers that see the robot: a scheduled mover that yields when the robot is in its way.

People in a corridor keep to where they are going, but they do not walk into a robot that
stands in front of them. The rule, the same for every method and fixed before any of them is
evaluated (`YieldConfig`):

1. A mover follows its schedule (`MovingObstacle`) on its own clock ``s``: ``position_at(s)``.
   Normally ``s`` runs with time.
2. **Yield.** When the mover, walking on for ``lookahead`` s, would come within ``gap`` m
   of the robot's footprint (the robot stands on or next to its path ahead), it stops: its
   clock holds. A robot beside its path, clear of that, is walked past.
3. **Turn back.** Once it has waited ``patience`` s and the robot is still in its way, it
   turns round: its clock runs backwards, so it walks back along the same (obstacle-free)
   path. It keeps that direction until it has to yield again.
4. **Squeeze past.** A mover that has turned back twice without walking free (the robot
   blocks both its ways, e.g. it stands at the mouth of the mover's dead end) gives up its
   comfort gap for ``patience`` s, as a person squeezing past would: it walks on while its
   next ``squeeze_lookahead`` s keep ``squeeze_gap`` from the robot's footprint, and holds
   where they would not. (Until this rule it walked through the robot for those seconds:
   49 of the reference predictor's 77 contacts on dynamic_ood, docs/simulator.md.)

So a mover never walks into a robot (only a robot that drives into a mover touches one), a
robot that waits on a mover's path gets its way after about ``patience`` s, and a mover is
held only while a robot stands where it cannot pass at all. The schedule's admissibility rules
(`wavego.sim.schedule`) still hold: the mover only ever walks its own polyline.

`position_at(t)` answers for the past (from a short history of the clock) and for the future
(as the mover would walk if the robot left its way: the clock extrapolated at its current
rate, holding counted as walking on), which is what a privileged planner or the evaluator's
obstacle oracle asks.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

from wavego.errors import ConfigError
from wavego.sim.schedule import MovingObstacle


class _Positioned(Protocol):
    def position_at(self, t: float) -> tuple[float, float]: ...


def expected_position(mover: _Positioned, t: float) -> tuple[float, float]:
    """Where a privileged planner expects ``mover`` at world time ``t``: its intent when it
    has one (`YieldingMover.intended_at`), else its schedule."""
    intended = getattr(mover, "intended_at", None)
    if intended is not None:
        out: tuple[float, float] = intended(t)
        return out
    return mover.position_at(t)

_SAMPLE_S = 0.1  # s between the mover's own future positions checked against the robot
_FREED_S = 0.5  # s of walking after which a mover no longer counts as blocked
_FAR_MARGIN = 1e-6  # m: `_in_way`'s far-away shortcut holds by this much


@dataclass(frozen=True)
class YieldConfig:
    """How movers react to the robot (see the module docstring)."""

    # on for every method (issue 15). The privileged expert and reference predictor read a
    # mover's intent (`intended_at`), so they do not wait for a mover that waits for them:
    # reference through the executor on dynamic_ood 71.7 % / 37.3 collisions per 100 m with
    # fixed schedules, 93.9 % / 9.9 with this rule (docs/simulator.md). Off: fixed schedules
    enabled: bool = True
    gap: float = 0.3  # m a mover keeps between its surface and the robot's footprint
    lookahead: float = 1.0  # s of its own walk ahead that it checks against the robot
    patience: float = 2.0  # s of waiting before the mover turns back
    history_s: float = 3.0  # s of clock history kept for queries about the past
    squeeze_gap: float = 0.02  # m kept from the footprint while squeezing past (rule 4)
    squeeze_lookahead: float = 0.2  # s of its walk checked while squeezing past

    def __post_init__(self) -> None:
        for name in ("gap", "lookahead", "patience", "history_s", "squeeze_gap",
                     "squeeze_lookahead"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(name, value, "must be finite and positive")


class YieldingMover:
    """A `MovingObstacle` whose clock holds or reverses for the robot (`YieldConfig`)."""

    def __init__(self, base: MovingObstacle, config: YieldConfig) -> None:
        self.base = base
        self.cfg = config
        self._t = 0.0  # world time of the last update
        self._s = 0.0  # schedule clock at that time
        self._dir = 1.0  # +1: the schedule forwards, -1: walking it backwards
        self._rate = 1.0  # ds/dt now: dir, or 0 while yielding
        self._waited = 0.0
        self.yields = 0  # ticks spent yielding (for the episode's record)
        self.turns = 0  # times it turned back
        self.insists = 0  # times it squeezed past a robot that blocked both its ways
        self._walked = 0.0  # s walked since it last held
        self._blocked_turns = 0  # turns in a row without walking free
        self._insist_until = -math.inf
        keep = max(int(config.history_s / 0.005), 16)
        self._hist_t: deque[float] = deque([0.0], maxlen=keep)
        self._hist_s: deque[float] = deque([0.0], maxlen=keep)

    # what the model builder and the obstacle oracle read
    @property
    def radius(self) -> float:
        return self.base.radius

    @property
    def height(self) -> float:
        return self.base.height

    @property
    def rgba(self) -> tuple[float, float, float, float]:
        return self.base.rgba

    def position_at(self, t: float) -> tuple[float, float]:
        """Where the mover is (past) or would be if left alone (future) at world time t."""
        return self.base.position_at(self._clock(t))

    def intended_at(self, t: float) -> tuple[float, float]:
        """Where the mover means to be at world time t, as a person's intent reads: while it
        holds for the robot it stays where it stands (it walks on only once the robot has
        left its way); otherwise as `position_at`. What a privileged planner should plan on:
        planning on `position_at` (walking on) makes a robot wait for a mover that waits
        for it."""
        if t > self._t and self._rate == 0.0:
            return self.base.position_at(self._s)
        return self.position_at(t)

    def velocity_at(self, t: float) -> tuple[float, float]:
        """Its walking velocity at t (zero while it yields)."""
        vx, vy = self.base.velocity_at(self._clock(t))
        rate = self._rate if t >= self._t else self._dir
        return (vx * rate, vy * rate)

    def advance(self, t: float, robot_pose: tuple[float, float, float], half_length: float,
                half_width: float) -> None:
        """Move the clock on to world time ``t`` given where the robot stands now."""
        dt = t - self._t
        if dt <= 0.0:
            return
        s = self._wrap(self._s + self._rate * dt)
        self._t, self._s = t, s
        self._walked = self._walked + dt if self._rate != 0.0 else 0.0
        if self._walked >= _FREED_S:
            self._blocked_turns = 0
        if t >= self._insist_until and self._in_way(s, robot_pose, half_length, half_width):
            self._waited += dt
            self.yields += 1
            if self._waited >= self.cfg.patience:
                self._dir, self._waited = -self._dir, 0.0
                self.turns += 1
                self._blocked_turns += 1
                if self._blocked_turns >= 2:  # blocked both ways: squeeze past this time
                    self._insist_until, self._blocked_turns = t + self.cfg.patience, 0
                    self.insists += 1
            blocked = t < self._insist_until or self._in_way(s, robot_pose, half_length,
                                                            half_width)
            self._rate = 0.0 if blocked and t >= self._insist_until else self._dir
        elif t < self._insist_until and self._in_way(
                s, robot_pose, half_length, half_width, self.cfg.squeeze_gap,
                self.cfg.squeeze_lookahead):
            self._rate = 0.0  # squeezing past, but never into the robot (rule 4)
        else:
            self._waited, self._rate = 0.0, self._dir
        self._hist_t.append(t)
        self._hist_s.append(s)

    # ------------------------------------------------------------------ internals
    def _clock(self, t: float) -> float:
        if t >= self._t:
            # the future as if the robot leaves its way: walking on in its current direction
            return self._wrap(self._s + self._dir * (t - self._t))
        ts = self._hist_t
        i = bisect.bisect_right(ts, t)
        if i == 0:
            return self._hist_s[0]
        t0, s0 = ts[i - 1], self._hist_s[i - 1]
        if i >= len(ts):
            return s0
        t1, s1 = ts[i], self._hist_s[i]
        if abs(s1 - s0) > self.base.period / 2.0:  # a wrap between the samples
            return s0
        return s0 + (s1 - s0) * (t - t0) / (t1 - t0)

    def _wrap(self, s: float) -> float:
        """Keep a reversed clock inside the periodic part of the schedule (same positions)."""
        start = self.base.start_time
        if s < start and self._dir < 0.0 and self._s >= start:
            return s + self.base.period
        return max(s, 0.0)

    def _in_way(self, s: float, pose: tuple[float, float, float], half_length: float,
                half_width: float, gap: float | None = None,
                lookahead: float | None = None) -> bool:
        """Would the mover, walking on for ``lookahead`` s (default the config's), come
        within ``gap`` (default the config's) of the robot's footprint? (A robot beside its
        path is passed; one on it is not.)"""
        vx, vy = self.base.velocity_at(s)
        if math.hypot(vx, vy) < 1e-6:
            return False  # waiting at its start: nothing to yield
        x, y, yaw = pose
        reach = self.base.radius + (self.cfg.gap if gap is None else gap)
        ahead = self.cfg.lookahead if lookahead is None else lookahead
        n = max(1, math.ceil(ahead / _SAMPLE_S))
        # no sample can come within reach: the mover walks at most speed × n × _SAMPLE_S
        # from where it is (its clock runs continuously along its path, wraps included),
        # and the footprint lies within hypot(half_length, half_width) of the robot's
        # centre; by a margin far above the rounding, so the answer is the loop's
        mx, my = self.base.position_at(self._wrap(s))
        if (math.hypot(mx - x, my - y) - self.base.speed * n * _SAMPLE_S
                - math.hypot(half_length, half_width) >= reach + _FAR_MARGIN):
            return False
        c, sn = math.cos(yaw), math.sin(yaw)
        for k in range(n + 1):
            mx, my = self.base.position_at(self._wrap(s + self._dir * k * _SAMPLE_S))
            bx, by = c * (mx - x) + sn * (my - y), -sn * (mx - x) + c * (my - y)
            # distance from the mover's centre to the footprint rectangle (body frame)
            dx, dy = max(abs(bx) - half_length, 0.0), max(abs(by) - half_width, 0.0)
            if math.hypot(dx, dy) < reach:
                return True
        return False
