"""The evidence-gated transition test (eq:transition-gate) for posture and mode events.

G^mode_t(m') = g^fresh · g^stable · g^clear · g^goal · g^valid(m'). Each factor is evaluated
and kept by name, so the audit record says which one refused a transition. A refused event
is never replaced by another mode: the prefix ends and the robot replans.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from wavego.executor.clearance import ClearanceChecker
from wavego.executor.config import GateConfig
from wavego.robot_spec import Mode, RobotSpec
from wavego.types import CommandKind, Observation, Subgoal, TaskState, VetoCode

FACTORS: tuple[str, ...] = ("fresh", "stable", "clear", "goal", "valid")
_VETO = {
    "fresh": VetoCode.GATE_FRESH,
    "stable": VetoCode.GATE_STABLE,
    "clear": VetoCode.GATE_CLEAR,
    "goal": VetoCode.GATE_GOAL,
    "valid": VetoCode.GATE_VALID,
}


@dataclass(frozen=True)
class GateOutcome:
    """The five factors γ. For drive commands the same names report the per-tick checks:
    fresh = sensing not stale, stable = residual small, clear = swept footprint clear,
    goal = task state unchanged, valid = command inside the mode's limits and mask."""

    fresh: bool = True
    stable: bool = True
    clear: bool = True
    goal: bool = True
    valid: bool = True

    @property
    def passed(self) -> bool:
        return self.fresh and self.stable and self.clear and self.goal and self.valid

    @property
    def veto(self) -> VetoCode:
        """The veto of the first failing factor, in the order of eq:transition-gate."""
        for name in FACTORS:
            if not getattr(self, name):
                return _VETO[name]
        return VetoCode.OK

    def to_dict(self) -> dict[str, bool]:
        return asdict(self)


def goal_factor(
    task: TaskState,
    kind: CommandKind,
    target_mode: Mode | None,
    target_height: float | None,
    current_height: float,
    terminal_mode: Mode | None,
    cfg: GateConfig,
    suspended: bool,
) -> bool:
    """g^goal: task transitions need goal evidence; locomotion transitions do not.

    While the task is exploring or approaching, a posture/mode change is locomotion (a step
    zone, a low barrier) and needs no goal evidence. When the next subgoal is to stop or the
    task is done, no change is supported. When it is to lower the posture, the change must
    go to the terminal mode (or lower the body) and confidence and evidence must reach their
    thresholds; with task progression suspended (malformed task state) it is refused.
    """
    if task.subgoal in (Subgoal.EXPLORE, Subgoal.APPROACH):
        return True
    if task.subgoal is not Subgoal.LOWER_POSTURE or suspended:
        return False
    if kind is CommandKind.MODE:
        towards = terminal_mode is not None and target_mode == terminal_mode
    else:
        towards = target_height is not None and target_height < current_height
    return towards and task.confidence >= cfg.min_goal_confidence and (
        task.evidence >= cfg.min_goal_evidence
    )


class TransitionGate:
    """Evaluates the five factors of eq:transition-gate for one proposed event."""

    def __init__(self, robot: RobotSpec, cfg: GateConfig, clearance: ClearanceChecker) -> None:
        self._robot = robot
        self._cfg = cfg
        self._clearance = clearance
        self._failed: tuple[Mode, Mode] | None = None  # the last mode change that failed
        self._moved = 0.0  # m travelled since (integrated from proprioception)
        self._last_t: float | None = None

    def observe(self, obs: Observation) -> None:
        """Integrate the distance travelled since the last failed mode change (every tick)."""
        if self._last_t is not None and self._failed is not None:
            self._moved += obs.proprio.planar_speed * max(obs.t - self._last_t, 0.0)
        self._last_t = obs.t

    def retry_blocked(self, mode: Mode, target_mode: Mode | None) -> float | None:
        """m still to travel before ``mode`` → ``target_mode`` may be retried (None: not
        blocked by the retry rule)."""
        if self._failed != (mode, target_mode):
            return None
        left = self._cfg.retry_distance - self._moved
        return left if left > 0.0 else None

    def note_failed(self, src: Mode, dst: Mode) -> None:
        """A dispatched ``src`` → ``dst`` change was not confirmed: not again from here."""
        self._failed, self._moved = (src, dst), 0.0

    def evaluate(
        self,
        obs: Observation,
        kind: CommandKind,
        target_mode: Mode | None,
        target_height: float | None,
        current_height: float,
        task: TaskState,
        terminal_mode: Mode | None,
        suspended: bool = False,
    ) -> GateOutcome:
        cfg = self._cfg
        rgbd, lidar, proprio = obs.ages()
        fresh = rgbd <= cfg.max_rgbd_age and max(lidar, proprio) <= cfg.max_sensor_age
        p = obs.proprio
        stable = (
            p.planar_speed <= cfg.max_speed
            and abs(p.wz) <= cfg.max_yaw_rate
            and p.tilt <= cfg.max_tilt
        )
        clear = self._clearance.ring_clear(obs, cfg.clearance)
        goal = goal_factor(task, kind, target_mode, target_height, current_height,
                           terminal_mode, cfg, suspended)
        retry_too_soon = (kind is CommandKind.MODE
                          and self.retry_blocked(p.mode, target_mode) is not None)
        valid = self._valid(obs, kind, target_mode, target_height) and not retry_too_soon
        return GateOutcome(fresh, stable, clear, goal, valid)

    def _valid(self, obs: Observation, kind: CommandKind, target_mode: Mode | None,
               target_height: float | None) -> bool:
        """g^valid(m'): the controller can execute the event from the current configuration."""
        p = obs.proprio
        if p.transition_active:
            return False
        if kind is CommandKind.MODE:
            edge = None if target_mode is None else self._robot.transition(p.mode, target_mode)
            return edge is not None
        lo, hi = self._robot.limits[p.mode].height
        return target_height is not None and lo <= target_height <= hi
