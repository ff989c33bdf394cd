"""Turning a rollout into an executable prefix: events, steps and the validity test G_t(k).

Hybrid commands (§Hybrid Commands): drive steps run in the current mode; the first step whose
predicted mode differs from the current one is a mode event, the first whose posture target
leaves the current height target is a posture event. Either ends the prefix, because later
drive steps were predicted for a configuration that does not exist yet.
"""

from __future__ import annotations

from dataclasses import dataclass

from wavego.executor.config import FreshnessConfig
from wavego.robot_spec import Mode, RobotSpec
from wavego.types import (
    ZERO_DRIVE,
    CommandKind,
    Drive,
    Observation,
    Prediction,
    Subgoal,
    TaskState,
    VetoCode,
)

# c_t's next subgoals under which the robot holds still: a drive contradicts the task state
HOLD_SUBGOALS = frozenset({Subgoal.STOP, Subgoal.DONE})


@dataclass(frozen=True)
class PrefixStep:
    """One command of a prefix, at offset j (0-based) of its rollout."""

    offset: int
    kind: CommandKind
    drive: Drive = ZERO_DRIVE
    posture: float | None = None
    mode: Mode | None = None


@dataclass(frozen=True)
class Validity:
    """G_t(k) for one candidate k, and the first reason it failed.

    ``length`` is how many commands the prefix for k actually holds: a posture or mode event
    ends it, so for k past the event the prefix is the drive steps plus the event. Selectors
    judge R_t and their cues over ``length`` commands, not k (0: same as k)."""

    k: int
    valid: bool
    veto: VetoCode
    length: int = 0

    @property
    def n(self) -> int:
        return self.length if self.length > 0 else self.k


def first_event(pred: Prediction, mode: Mode, height: float, tol: float) -> int | None:
    """Offset of the first posture or mode event, or None if the rollout has none."""
    for j in range(pred.horizon):
        if pred.mode[j] != mode or abs(float(pred.posture[j]) - height) > tol:
            return j
    return None


def event_step(pred: Prediction, j: int, mode: Mode) -> PrefixStep:
    """The posture or mode command that step j of ``pred`` proposes."""
    if pred.mode[j] != mode:
        return PrefixStep(j, CommandKind.MODE, mode=pred.mode[j])
    return PrefixStep(j, CommandKind.POSTURE, posture=float(pred.posture[j]))


def build_steps(pred: Prediction, k: int, mode: Mode, height: float, tol: float) -> list[
    PrefixStep
]:
    """The first ``k`` steps of ``pred``, cut after the first event (which is kept)."""
    event = first_event(pred, mode, height, tol)
    steps: list[PrefixStep] = []
    for j in range(k):
        if j == event:
            steps.append(event_step(pred, j, mode))
            break
        a = pred.action[j]
        steps.append(PrefixStep(j, CommandKind.DRIVE, drive=(float(a[0]), float(a[1]),
                                                              float(a[2]))))
    return steps


def queued_drives(steps: list[PrefixStep], index: int) -> tuple[Drive, ...]:
    """The drive commands after step ``index``, up to the prefix's end or its event."""
    out = []
    for step in steps[index + 1:]:
        if step.kind is not CommandKind.DRIVE:
            break
        out.append(step.drive)
    return tuple(out)


def fresh(obs: Observation, cfg: FreshnessConfig) -> bool:
    """True when every sensor's latest data is young enough."""
    rgbd, lidar, proprio = obs.ages()
    return rgbd <= cfg.max_rgbd_age and lidar <= cfg.max_lidar_age and (
        proprio <= cfg.max_proprio_age
    )


def reuse_veto(obs: Observation, pred: Prediction, task: TaskState, configured_at: float,
               max_age: float, eps: float = 1e-9) -> VetoCode:
    """Whether a buffered rollout may still start a prefix at ``obs``: not older than
    ``max_age``, made after the last configuration change in the mode the robot is in, with
    no transition running, for the task state that holds now."""
    if obs.t - pred.stamp > max_age + eps:
        return VetoCode.PREDICTION_STALE
    if pred.stamp < configured_at - eps or pred.assumed_mode != obs.mode or (
            obs.proprio.transition_active):
        return VetoCode.PREDICTION_MODE
    if not pred.assumed_task.same_task(task):
        return VetoCode.PREDICTION_TASK
    return VetoCode.OK


def prefix_validity(
    pred: Prediction,
    obs: Observation,
    robot: RobotSpec,
    height: float,
    candidates: tuple[int, ...],
    freshness: FreshnessConfig,
    tol: float,
) -> tuple[Validity, ...]:
    """G_t(k) for every candidate k: command validity, mode preconditions, freshness.

    Command validity: every drive step before the first event and within k is finite,
    zero on masked channels and inside the current mode's limits, and zero when the task
    state the rollout assumed says stop or done (`HOLD_SUBGOALS`, veto ``task_stop``: the
    robot holds until the reasoner sees it stopped). Mode preconditions: the
    rollout assumed the mode the robot is in and no transition is running. Posture and mode
    events are judged at dispatch by the five-factor gate, not here.
    """
    mode = obs.mode
    if pred.assumed_mode != mode or obs.proprio.transition_active:
        return tuple(Validity(k, False, VetoCode.PREDICTION_MODE) for k in candidates)
    if not fresh(obs, freshness):
        return tuple(Validity(k, False, VetoCode.STALE_SENSING) for k in candidates)
    limits = robot.limits[mode]
    event = first_event(pred, mode, height, tol)
    n_drive = pred.horizon if event is None else event
    hold = pred.assumed_task.subgoal in HOLD_SUBGOALS
    first_bad, why = n_drive, VetoCode.OK
    for j in range(n_drive):
        drive = (float(pred.action[j, 0]), float(pred.action[j, 1]), float(pred.action[j, 2]))
        if not limits.admits(drive):
            first_bad, why = j, VetoCode.INVALID_COMMAND
            break
        if hold and drive != ZERO_DRIVE:
            first_bad, why = j, VetoCode.TASK_STOP
            break
    out = []
    for k in candidates:
        ok = first_bad >= min(k, n_drive)
        length = k if event is None else min(k, event + 1)
        out.append(Validity(k, ok, VetoCode.OK if ok else why, length))
    return tuple(out)
