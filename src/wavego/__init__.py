"""WAVE-Go: world-model navigation with adaptive execution for wheel-legged robots.

The public API, loaded lazily (PEP 562): ``import wavego`` imports nothing else, and
``wavego.Runtime`` imports `wavego.executor` on first use. Why: the executor is robot-agnostic
and must run on a robot computer with numpy alone (docs/executor.md), and every ``import
wavego.<anything>`` runs this file first — so an eager import of the simulator here would make
MuJoCo and Gymnasium a dependency of the executor. The simulator (`wavego.sim`) registers the
Gymnasium envs `wavego/ImageNav-v0` and `wavego/ImageNavFlat-v0` when it is imported
(``wavego.ENV_ID`` does that too); with Gymnasium already loaded, ``import wavego`` imports
`wavego.sim` for that (Gymnasium and nothing more: MuJoCo loads on ``gymnasium.make``), so
``gymnasium.make("wavego:wavego/ImageNav-v0")`` works in a fresh interpreter.

`_EXPORTS` is the runtime table (module -> public names); the ``TYPE_CHECKING`` block gives
type checkers the same names, and tests/test_public_api.py checks that the two and
``__all__`` agree.
"""

from __future__ import annotations

import importlib
import sys
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# module -> the public names it provides (imported on first access of any of them)
_EXPORTS: dict[str, tuple[str, ...]] = {
    "wavego.errors": (
        "AuditFileError", "ConfigError", "DtypeError", "EpisodeFileError", "InfeasibleEpisode",
        "InvalidAction", "InvalidValue", "MalformedTaskState", "NonFiniteError", "ResetNeeded",
        "ShapeError", "WaveGoError",
    ),
    "wavego.executor": (
        "EntropyK", "ExecutionRecord", "FixedK", "HeuristicRiskEstimator", "JsonlAudit",
        "MemoryAudit", "Plant", "PredictionContext", "Predictor", "Reasoner", "ReasonerContext",
        "RiskBudgetK", "RiskEstimator", "Runtime", "RuntimeConfig", "TTLGuard", "UncertaintyK",
        "drive_plant", "prefix_risk", "read_audit", "validate_prediction",
    ),
    "wavego.reasoner": ("BuiltinReasoner", "initial_task_state"),
    "wavego.robot_spec": (
        "DEFAULT_ROBOT", "MODES", "Mode", "ModeLimits", "RobotSpec", "Transition",
    ),
    "wavego.sim": ("ENV_ID", "FLAT_ENV_ID"),
    "wavego.sim.config": ("SimConfig",),
    "wavego.sim.env": ("ImageNavEnv",),
    "wavego.sim.episodes": (
        "SUITES", "EpisodeSpec", "make_suite", "read_episodes", "write_episodes",
    ),
    "wavego.sim.expert": ("Expert",),
    "wavego.sim.planner": ("ReferencePath", "plan_path"),
    "wavego.sim.schedule": ("MovingObstacle",),
    "wavego.sim.world": ("World",),
    "wavego.types": (
        "HORIZON", "Command", "CommandKind", "Observation", "Prediction", "Proprio", "Subgoal",
        "TaskState", "VetoCode", "parse_task_state",
    ),
}
_MODULE_OF: dict[str, str] = {name: mod for mod, names in _EXPORTS.items() for name in names}

if TYPE_CHECKING:
    from wavego.errors import (
        AuditFileError,
        ConfigError,
        DtypeError,
        EpisodeFileError,
        InfeasibleEpisode,
        InvalidAction,
        InvalidValue,
        MalformedTaskState,
        NonFiniteError,
        ResetNeeded,
        ShapeError,
        WaveGoError,
    )
    from wavego.executor import (
        EntropyK,
        ExecutionRecord,
        FixedK,
        HeuristicRiskEstimator,
        JsonlAudit,
        MemoryAudit,
        Plant,
        PredictionContext,
        Predictor,
        Reasoner,
        ReasonerContext,
        RiskBudgetK,
        RiskEstimator,
        Runtime,
        RuntimeConfig,
        TTLGuard,
        UncertaintyK,
        drive_plant,
        prefix_risk,
        read_audit,
        validate_prediction,
    )
    from wavego.reasoner import (
        BuiltinReasoner,
        initial_task_state,
    )
    from wavego.robot_spec import (
        DEFAULT_ROBOT,
        MODES,
        Mode,
        ModeLimits,
        RobotSpec,
        Transition,
    )
    from wavego.sim import ENV_ID, FLAT_ENV_ID
    from wavego.sim.config import SimConfig
    from wavego.sim.env import ImageNavEnv
    from wavego.sim.episodes import (
        SUITES,
        EpisodeSpec,
        make_suite,
        read_episodes,
        write_episodes,
    )
    from wavego.sim.expert import Expert
    from wavego.sim.planner import (
        ReferencePath,
        plan_path,
    )
    from wavego.sim.schedule import MovingObstacle
    from wavego.sim.world import World
    from wavego.types import (
        HORIZON,
        Command,
        CommandKind,
        Observation,
        Prediction,
        Proprio,
        Subgoal,
        TaskState,
        VetoCode,
        parse_task_state,
    )


if "gymnasium" in sys.modules:  # a Gymnasium user: register the envs (no MuJoCo yet)
    importlib.import_module("wavego.sim")


def __getattr__(name: str) -> Any:
    """Import the module that provides ``name`` on first access, then cache the value here."""
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'wavego' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})  # the lazy names are listed before first use


__all__ = [
    "DEFAULT_ROBOT",
    "ENV_ID",
    "FLAT_ENV_ID",
    "HORIZON",
    "MODES",
    "SUITES",
    "AuditFileError",
    "BuiltinReasoner",
    "Command",
    "CommandKind",
    "ConfigError",
    "DtypeError",
    "EntropyK",
    "EpisodeFileError",
    "EpisodeSpec",
    "ExecutionRecord",
    "Expert",
    "FixedK",
    "HeuristicRiskEstimator",
    "ImageNavEnv",
    "InfeasibleEpisode",
    "InvalidAction",
    "InvalidValue",
    "JsonlAudit",
    "MalformedTaskState",
    "MemoryAudit",
    "Mode",
    "ModeLimits",
    "MovingObstacle",
    "NonFiniteError",
    "Observation",
    "Plant",
    "Prediction",
    "PredictionContext",
    "Predictor",
    "Proprio",
    "Reasoner",
    "ReasonerContext",
    "ReferencePath",
    "ResetNeeded",
    "RiskBudgetK",
    "RiskEstimator",
    "RobotSpec",
    "Runtime",
    "RuntimeConfig",
    "ShapeError",
    "SimConfig",
    "Subgoal",
    "TTLGuard",
    "TaskState",
    "Transition",
    "UncertaintyK",
    "VetoCode",
    "WaveGoError",
    "World",
    "__version__",
    "drive_plant",
    "initial_task_state",
    "make_suite",
    "parse_task_state",
    "plan_path",
    "prefix_risk",
    "read_audit",
    "read_episodes",
    "validate_prediction",
    "write_episodes",
]
