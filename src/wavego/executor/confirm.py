"""Confirming a dispatched posture or mode event from proprioception.

After an event the runtime holds the robot still until the resulting configuration is
confirmed — the mode reached with no transition running, or the posture at its target
height in the mode it started in — or has failed (a mode change that ran and ended in
another mode, a posture change that left the mode), or its deadline has passed.
"""

from __future__ import annotations

from dataclasses import dataclass

from wavego.robot_spec import Mode
from wavego.types import CommandKind, Proprio


@dataclass
class Confirmation:
    """One dispatched event awaiting confirmation (mutable: it notes a transition seen)."""

    kind: CommandKind
    mode: Mode | None
    height: float | None
    start_mode: Mode
    deadline: float
    seen_active: bool = False

    def observe(self, prop: Proprio, height_tolerance: float) -> tuple[bool, bool]:
        """(done, failed) from this tick's proprioception."""
        self.seen_active = self.seen_active or prop.transition_active
        if self.kind is CommandKind.MODE:
            done = not prop.transition_active and prop.mode == self.mode
            failed = self.seen_active and not prop.transition_active and prop.mode != self.mode
            return done, failed
        target = self.height if self.height is not None else prop.body_height
        done = not prop.transition_active and prop.mode == self.start_mode and abs(
            prop.body_height - target) <= height_tolerance
        return done, prop.mode != self.start_mode
