"""Fault injection: wrappers that break the predictor, the sensors, the reasoner, the
low-level controller and its command channel, and whole processes, plus the safety monitor
and the matrix runner behind `wavego faults`."""

from wavego.faults.episode import EpisodeOutcome, episode_rng, run_fault_episode
from wavego.faults.inputs import InputAttempt, InputOutcome, try_episode_ids
from wavego.faults.matrix import FaultRow, MatrixResult, format_table, run_matrix
from wavego.faults.monitor import REASONS, SafetyMonitor
from wavego.faults.plant import FaultyPlant, Interval
from wavego.faults.predictor import (
    FaultyPredictor,
    InjectedFault,
    SharedFaultState,
    TransitionProbe,
)
from wavego.faults.process import (
    CollectJob,
    EvaluateJob,
    KillOutcome,
    kill_and_resume,
    kill_collect,
)
from wavego.faults.reasoner import FAILURES, FaultyReasoner
from wavego.faults.spec import FAULT_NAMES, FAULTS, Effect, FaultConfig, FaultSpec, Target, fault
from wavego.faults.vlm_server import SERVER_FAULTS, FaultyVLMServer

__all__ = [
    "FAILURES",
    "FAULTS",
    "FAULT_NAMES",
    "REASONS",
    "SERVER_FAULTS",
    "CollectJob",
    "Effect",
    "EpisodeOutcome",
    "EvaluateJob",
    "FaultConfig",
    "FaultRow",
    "FaultSpec",
    "FaultyPlant",
    "FaultyPredictor",
    "FaultyReasoner",
    "FaultyVLMServer",
    "InjectedFault",
    "InputAttempt",
    "InputOutcome",
    "Interval",
    "KillOutcome",
    "MatrixResult",
    "SafetyMonitor",
    "SharedFaultState",
    "Target",
    "TransitionProbe",
    "episode_rng",
    "fault",
    "format_table",
    "kill_and_resume",
    "kill_collect",
    "run_fault_episode",
    "run_matrix",
    "try_episode_ids",
]
