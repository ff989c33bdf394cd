"""Per-tick runtime checks before every (re)publication of a drive command.

Stale sensing (too old, or a capture stamp older than one already seen: out-of-order
delivery), clearance along the swept footprint, changed task state and prediction residual,
in that order: if sensing is stale the other checks would judge old data. The
first violation is the veto; all four outcomes are returned for the audit record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wavego.executor.clearance import ClearanceChecker
from wavego.executor.config import FreshnessConfig, ResidualConfig
from wavego.executor.gate import GateOutcome
from wavego.executor.prefix import fresh
from wavego.types import Drive, Observation, Prediction, TaskState, VetoCode


@dataclass(frozen=True)
class CheckInput:
    """What one tick's checks look at besides the observation."""

    drive: Drive  # the command about to be published
    previous: Drive  # the command published before it (the robot may still be between)
    hold_left: float  # s the command will still be held
    held_for: float  # s since the command was first dispatched
    offset: int  # j of the command in its prefix
    prediction: Prediction
    queue: tuple[Drive, ...] = ()  # the prefix's later drive commands (for the swept check)
    step_s: float = 0.1  # how long each queued command is held
    start_twist: Drive | None = None  # measured twist when the prefix's first command went out
    since_start: float = 0.0  # s since then


def velocity_residual(obs: Observation, a: Drive, b: Drive, yaw_weight: float) -> float:
    """Weighted distance from the measured twist to the segment between commands a and b.

    A robot that lags behind a change of command lies between the old and the new command,
    so that is not a residual; a robot that is blocked, slips or is pushed is off the segment.
    """
    p = obs.proprio
    m = (p.vx, p.vy, yaw_weight * p.wz)
    pa = (a[0], a[1], yaw_weight * a[2])
    d = (b[0] - a[0], b[1] - a[1], yaw_weight * (b[2] - a[2]))  # 3 numbers: plain floats
    dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    rel = (m[0] - pa[0], m[1] - pa[1], m[2] - pa[2])
    s = 0.0 if dd < 1e-12 else min(max((rel[0] * d[0] + rel[1] * d[1] + rel[2] * d[2]) / dd,
                                       0.0), 1.0)
    return math.sqrt(sum((rel[i] - s * d[i]) ** 2 for i in range(3)))


def reachable_twist(start: Drive, target: Drive, elapsed: float, accel: float,
                    yaw_accel: float) -> Drive:
    """The twist a robot that had ``start`` ``elapsed`` s ago has at least reached towards
    ``target``, changing no faster than ``accel`` (linear) and ``yaw_accel`` (yaw)."""
    lin, yaw = accel * elapsed, yaw_accel * elapsed
    return (start[0] + min(max(target[0] - start[0], -lin), lin),
            start[1] + min(max(target[1] - start[1], -lin), lin),
            start[2] + min(max(target[2] - start[2], -yaw), yaw))


def latent_residual(obs: Observation, pred: Prediction, offset: int) -> float | None:
    """RMS distance between the observed embedding and ẑ for the current state, if any."""
    if obs.embedding is None or offset < 1:
        return None
    z = pred.latent[offset - 1]
    if z.shape != obs.embedding.shape:
        return None
    return float(np.sqrt(np.mean((z - obs.embedding) ** 2)))


class RuntimeChecks:
    """The four interruption checks of §Conditional-Risk Prefix Selection."""

    def __init__(self, clearance: ClearanceChecker, freshness: FreshnessConfig,
                 residual: ResidualConfig) -> None:
        self._clearance = clearance
        self._freshness = freshness
        self._residual = residual
        # the newest capture stamps seen (rgbd, lidar, proprio): a stamp that goes back
        # below one already seen is out-of-order delivery, judged stale sensing
        self._newest = (-math.inf, -math.inf, -math.inf)
        self._ordered = True

    def observe(self, obs: Observation) -> None:
        """Note this tick's capture stamps; the runtime calls it on every observation."""
        r, li, p = obs.rgbd_stamp, obs.lidar_stamp, obs.proprio.stamp
        nr, nl, np_ = self._newest
        self._ordered = r >= nr and li >= nl and p >= np_  # plain floats: per-tick cost
        self._newest = (r, li, p) if self._ordered else (max(r, nr), max(li, nl), max(p, np_))

    def run(self, obs: Observation, inp: CheckInput, current_task: TaskState) -> tuple[
        VetoCode, GateOutcome
    ]:
        ok_fresh = self._ordered and fresh(obs, self._freshness)
        ok_clear = self._clearance.swept_clear(obs, inp.drive, inp.hold_left, inp.queue,
                                               inp.step_s)
        ok_task = inp.prediction.assumed_task.same_task(current_task)
        ok_resid = self._residual_ok(obs, inp)
        outcome = GateOutcome(fresh=ok_fresh, stable=ok_resid, clear=ok_clear, goal=ok_task)
        if not ok_fresh:
            return VetoCode.STALE_SENSING, outcome
        if not ok_clear:
            return VetoCode.CLEARANCE, outcome
        if not ok_task:
            return VetoCode.TASK_CHANGED, outcome
        if not ok_resid:
            return VetoCode.RESIDUAL, outcome
        return VetoCode.OK, outcome

    def _residual_ok(self, obs: Observation, inp: CheckInput) -> bool:
        cfg = self._residual
        if inp.held_for < cfg.grace:
            return True
        v = velocity_residual(obs, inp.previous, inp.drive, cfg.yaw_weight)
        if v > cfg.max_velocity_residual and inp.start_twist is not None:
            # still catching up from the prefix's start: the segment begins where the
            # robot can have got to by now, not at the previous command
            lag = reachable_twist(inp.start_twist, inp.previous, inp.since_start,
                                  cfg.response_accel, cfg.response_yaw_accel)
            v = velocity_residual(obs, lag, inp.drive, cfg.yaw_weight)
        if not (math.isfinite(v) and v <= cfg.max_velocity_residual):
            return False
        if cfg.max_latent_residual is None:
            return True
        z = latent_residual(obs, inp.prediction, inp.offset)
        return z is None or z <= cfg.max_latent_residual
