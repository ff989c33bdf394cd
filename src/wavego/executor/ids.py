"""Runtime-unique ids of commands, rollouts and audit records (each counts from 1)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class IdCounter:
    """One counter per id space; ``next_*`` returns the next id of that space."""

    command: int = 0
    prediction: int = 0
    record: int = 0

    def next_command(self) -> int:
        self.command += 1
        return self.command

    def next_prediction(self) -> int:
        self.prediction += 1
        return self.prediction

    def next_record(self) -> int:
        self.record += 1
        return self.record
