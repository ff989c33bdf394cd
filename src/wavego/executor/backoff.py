"""Clearing moves: a short straight move away from the nearest returns, made by the executor.

These situations leave a robot that only ever gets the same proposal standing for ever:

- **a refused event**: the transition gate refuses a posture or mode change because the free
  ring around the footprint is too narrow (g^clear), e.g. a terminal crouch next to a wall. The
  predictor proposes the same event from the same place, the gate refuses it again.
- **boxed in**: the per-tick checks cancel every proposal (clearance, emergency stop) before a
  single command step completes, several times in a row.
- **a refused retry**: a mode change failed here (e.g. standing up under a barrier: the head
  strikes, the transition is undone) and the gate refuses it again until the robot has moved
  `GateConfig.retry_distance`; a predictor that only proposes the change again never moves.
  Then the clearing move is straight on (forward when the swept path is clear, else back),
  in the current mode, just far enough (`plan_retry_move`).
- **a risk-refused still robot**: the risk budget gives K = 0 (stop and re-sense)
  `BackoffConfig.risk_refusals` times in a row while the robot stands still, e.g. touching a
  wall: re-sensing the same scene gives the same rollout and the same refusal. A robot nearer
  than `BackoffConfig.risk_gap` to a return is moved away; in the open it keeps waiting.

Then the executor itself plans a clearing move: among the straight directions the current mode
admits (a wheeled mode cannot strafe), the shortest move at a slow speed that widens the
smallest gap between the footprint and the scan to what is needed (or, when none reaches it,
the one that widens it most). The move runs under the same per-tick checks as any command
(emergency stop, swept clearance), is audited as an executor-made drive (``prediction_id`` −1,
note ``clearing move``), and ends with a new prediction. The gap is measured as the gate
measures it: along each beam, from the footprint edge.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wavego.executor.config import BackoffConfig
from wavego.robot_spec import ModeLimits
from wavego.types import F64, Command, Drive, VetoCode

_DIRECTIONS = 8  # straight directions tried, evenly spaced, forward first


@dataclass(frozen=True)
class ClearingPlan:
    """A clearing move: hold ``drive`` for ``duration`` s; ``gap`` is the smallest ring gap
    expected at its end (m)."""

    drive: Drive
    duration: float
    gap: float


@dataclass
class ClearingMove:
    """A clearing move in progress in the runtime: its plan, why it was made (the audit
    note's reason), and once its command is first published, that command and its end."""

    plan: ClearingPlan
    reason: VetoCode
    ends_at: float | None = None
    command: Command | None = None


def ring_gaps(px: F64, py: F64, half_length: float, half_width: float) -> F64:
    """(P,) distance of each point beyond the footprint edge along its own bearing (negative:
    inside), as the gate's free-ring factor measures it."""
    r = np.hypot(px, py)
    c, s = np.abs(px) / np.maximum(r, 1e-9), np.abs(py) / np.maximum(r, 1e-9)
    with np.errstate(divide="ignore"):
        ext = np.minimum(half_length / c, half_width / s)
    out: F64 = r - ext
    return out


def plan_clearing(px: F64, py: F64, half_length: float, half_width: float,
                  limits: ModeLimits, need: float, cfg: BackoffConfig,
                  toward: tuple[float, float] | None = None,
                  usable: Callable[[Drive, float], bool] | None = None
                  ) -> ClearingPlan | None:
    """The clearing move for hit points (``px``, ``py``, body frame), or None when the gap is
    already ``need`` or no admissible direction widens it by at least ``cfg.min_gain``.

    ``toward``: a point (body frame, e.g. the route's next node) to move nearer to. Of the
    moves that reach ``need`` and that ``usable(drive, seconds)`` accepts (the runtime's
    emergency-stop and swept-clearance checks), the one ending nearest it is made, its length
    along each direction chosen for that (up to ``cfg.max_distance``); none such: the move
    as without ``toward``. A boxed-in robot that only ever backs straight off comes back
    to the same place.
    """
    near = np.hypot(px, py) < half_length + need + cfg.max_distance + 0.5
    px, py = px[near], py[near]
    if px.size == 0:
        return None
    gap0 = float(ring_gaps(px, py, half_length, half_width).min())
    if gap0 >= need:
        return None
    steps = np.arange(1, round(cfg.max_distance / cfg.resolution) + 1) * cfg.resolution
    best: tuple[float, float, Drive] | None = None  # (distance, gap, drive)
    nearest: tuple[float, float, float, Drive] | None = None  # (offset, distance, gap, drive)
    for k in range(_DIRECTIONS):
        ang = 2.0 * math.pi * k / _DIRECTIONS
        ux, uy = round(math.cos(ang), 12), round(math.sin(ang), 12)
        drive = (cfg.speed * ux, cfg.speed * uy, 0.0)
        if not limits.admits(drive):
            continue  # a masked or limited channel: this mode cannot move that way
        # (S, P) the points as seen after moving d along u
        gaps = ring_gaps(px[None, :] - steps[:, None] * ux, py[None, :] - steps[:, None] * uy,
                         half_length, half_width).min(axis=1)
        reach = np.flatnonzero(gaps >= need)
        if reach.size:
            cand = (float(steps[reach[0]]), float(gaps[reach[0]]), drive)
        else:
            cand = (float(steps[-1]), float(gaps[-1]), drive)
        if _better(cand, best, need):
            best = cand
        if toward is not None and reach.size:
            off = np.hypot(toward[0] - steps[reach] * ux, toward[1] - steps[reach] * uy)
            i = int(np.argmin(off))  # the shortest of equally near ones
            d = float(steps[reach[i]])
            if (nearest is None or float(off[i]) < nearest[0] - 1e-12) and (
                    usable is None or usable(drive, d / cfg.speed)):
                nearest = (float(off[i]), d, float(gaps[reach[i]]), drive)
    if nearest is not None:
        _, distance, gap, drive = nearest
        return ClearingPlan(drive, distance / cfg.speed, gap)
    if best is None or best[1] < gap0 + cfg.min_gain:
        return None
    distance, gap, drive = best
    return ClearingPlan(drive, distance / cfg.speed, gap)


def plan_retry_move(distance: float, clear: Callable[[Drive, float], bool],
                    limits: ModeLimits, cfg: BackoffConfig) -> ClearingPlan | None:
    """The move that lets a failed mode change be retried: straight on for ``distance`` m
    (forward when ``clear(drive, seconds)`` says its swept path is clear, else backward), in
    the current mode, at the clearing speed; None when neither way is clear or the mode
    cannot drive straight."""
    duration = distance / cfg.speed
    for sign in (1.0, -1.0):
        drive = (sign * cfg.speed, 0.0, 0.0)
        if limits.admits(drive) and clear(drive, duration):
            return ClearingPlan(drive, duration, math.nan)
    return None


def _better(cand: tuple[float, float, Drive], best: tuple[float, float, Drive] | None,
            need: float) -> bool:
    """Reaching ``need`` beats not reaching it; then the shorter move; then the wider gap."""
    if best is None:
        return True
    ok_c, ok_b = cand[1] >= need, best[1] >= need
    if ok_c != ok_b:
        return ok_c
    if ok_c:
        return cand[0] < best[0] - 1e-12
    return cand[1] > best[1] + 1e-12
