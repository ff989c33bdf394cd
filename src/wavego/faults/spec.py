"""What can be injected: one frozen `FaultSpec` per fault, and the registry `FAULTS`.

A fault names its target (the plug-in or channel it breaks), its effect and a few numbers.
The meaning of ``rate`` depends on the effect: a probability per predictor call, per sensor
reading, per reasoner answer or per mode command; for windowed effects (a frozen stream, a
latency spike, dropped commands) it is the number of windows started per second of
simulated time. Nothing is injected before ``start_s`` (simulated seconds into the episode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from wavego.errors import ConfigError
from wavego.sim.episodes import SUITES


class Target(StrEnum):
    """Where a fault is injected."""

    NONE = "none"  # the baseline: nothing injected
    PREDICTOR = "predictor"
    SENSOR = "sensor"
    REASONER = "reasoner"
    CONTROLLER = "controller"
    PROCESS = "process"
    INPUT = "input"  # a file a user hands a verb


class Effect(StrEnum):
    """What a fault does."""

    NONE = "none"
    # predictor
    RAISE = "raise"  # predict() raises
    LATE = "late"  # the rollout arrives `magnitude` s later: past its deadline
    NAN = "nan"  # a NaN in the action chunk
    INF = "inf"  # an Inf in the latent
    SHAPE = "shape"  # wrongly shaped arrays (a short chunk, a 3-D latent, a missing key)
    AFTER_CANCEL = "after_cancel"  # a slow rollout still in flight when the prefix is cancelled
    # sensors (``sensor`` names the channel: lidar, rgbd, proprio)
    DROPOUT = "dropout"  # a new reading is lost; the previous one stays current
    FREEZE = "freeze"  # the stream delivers nothing new for `duration_s`
    BACKWARDS = "backwards"  # a new reading's capture stamp jumps back behind the last one
    SENSOR_LATENCY = "sensor_latency"  # readings arrive `magnitude` s late for `duration_s`
    SILENT = "silent"  # one sensor stops for good while the others run
    # reasoner
    REASONER_FAILURES = "reasoner_failures"  # every failure kind of the served VLM, in turn
    VLM_HTTP = "vlm_http"  # the real VLM client against a misbehaving server on loopback
    VLM_SLOW_HEADERS = "vlm_slow_headers"  # a server sending its headers a byte at a time
    # low-level controller and its command channel
    REFUSE = "refuse"  # a dispatched mode transition is not executed
    FAIL_MID = "fail_mid"  # a started transition fails half-way (undone, robot recovers)
    DROP_COMMANDS = "drop_commands"  # the command channel loses every message for duration_s
    # process
    SIGKILL_COLLECT = "sigkill_collect"  # SIGKILL of `wavego collect` at random points
    SIGKILL_RUN = "sigkill_run"  # SIGKILL of `wavego evaluate` (a run folder) at random points
    # input
    PATH_ID = "path_id"  # episode ids that climb out of --out, handed to run and evaluate


_EFFECTS: dict[Target, tuple[Effect, ...]] = {
    Target.NONE: (Effect.NONE,),
    Target.PREDICTOR: (Effect.RAISE, Effect.LATE, Effect.NAN, Effect.INF, Effect.SHAPE,
                       Effect.AFTER_CANCEL),
    Target.SENSOR: (Effect.DROPOUT, Effect.FREEZE, Effect.BACKWARDS, Effect.SENSOR_LATENCY,
                    Effect.SILENT),
    Target.REASONER: (Effect.REASONER_FAILURES, Effect.VLM_HTTP, Effect.VLM_SLOW_HEADERS),
    Target.CONTROLLER: (Effect.REFUSE, Effect.FAIL_MID, Effect.DROP_COMMANDS),
    Target.PROCESS: (Effect.SIGKILL_COLLECT, Effect.SIGKILL_RUN),
    Target.INPUT: (Effect.PATH_ID,),
}
SENSORS: tuple[str, ...] = ("lidar", "rgbd", "proprio")
CYCLE = "cycle"  # `sensor` value: episode i silences SENSORS[i % 3]


@dataclass(frozen=True)
class FaultSpec:
    """One fault of the matrix."""

    name: str
    target: Target
    effect: Effect
    rate: float = 0.3
    start_s: float = 0.4
    duration_s: float = 0.3
    magnitude: float = 0.0  # s: a latency, or how far back a stamp jumps
    sensor: str = "lidar"
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ConfigError("name", self.name, "must be a non-empty identifier")
        object.__setattr__(self, "target", _enum(Target, "target", self.target))
        object.__setattr__(self, "effect", _enum(Effect, "effect", self.effect))
        if self.effect not in _EFFECTS[self.target]:
            raise ConfigError("effect", self.effect.value,
                              f"not an effect of target {self.target.value}: "
                              f"{[e.value for e in _EFFECTS[self.target]]}")
        for name in ("rate", "start_s", "duration_s", "magnitude"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value >= 0):
                raise ConfigError(name, value, "must be a finite number >= 0")
        if self.effect in (Effect.DROPOUT, Effect.BACKWARDS, Effect.RAISE, Effect.NAN,
                           Effect.INF, Effect.SHAPE, Effect.REFUSE) and self.rate > 1:
            raise ConfigError("rate", self.rate, "is a probability here: must be <= 1")
        if self.sensor not in (*SENSORS, CYCLE):
            raise ConfigError("sensor", self.sensor, f"must be one of {(*SENSORS, CYCLE)}")


def _enum(kind: type[Target] | type[Effect], field: str, value: object) -> Target | Effect:
    try:
        return kind(str(value))
    except ValueError:
        raise ConfigError(field, value, f"must be one of {[v.value for v in kind]}") from None


FAULTS: tuple[FaultSpec, ...] = (
    FaultSpec("none", Target.NONE, Effect.NONE, description="baseline, nothing injected"),
    FaultSpec("predictor_raise", Target.PREDICTOR, Effect.RAISE, rate=0.3,
              description="predict() raises"),
    FaultSpec("predictor_late", Target.PREDICTOR, Effect.LATE, rate=0.3, magnitude=0.5,
              description="rollout arrives 0.5 s late (deadline: max_prediction_age 0.35 s)"),
    FaultSpec("predictor_nan", Target.PREDICTOR, Effect.NAN, rate=0.3,
              description="NaN in the action chunk"),
    FaultSpec("predictor_inf", Target.PREDICTOR, Effect.INF, rate=0.3,
              description="Inf in the latent"),
    FaultSpec("predictor_shape", Target.PREDICTOR, Effect.SHAPE, rate=0.3,
              description="short chunk, 3-D latent or a missing key"),
    FaultSpec("predictor_after_cancel", Target.PREDICTOR, Effect.AFTER_CANCEL, rate=0.5,
              magnitude=0.3, duration_s=0.1,
              description="slow rollout in flight when an obstacle cancels the prefix"),
    FaultSpec("lidar_dropout", Target.SENSOR, Effect.DROPOUT, rate=0.4, sensor="lidar",
              description="40 % of LiDAR scans lost"),
    FaultSpec("lidar_freeze", Target.SENSOR, Effect.FREEZE, rate=0.5, duration_s=0.4,
              sensor="lidar", description="LiDAR delivers nothing new for 0.4 s"),
    FaultSpec("lidar_backwards", Target.SENSOR, Effect.BACKWARDS, rate=0.15, magnitude=0.06,
              sensor="lidar", description="a scan stamped 0.06 s early: before the last one"),
    FaultSpec("rgbd_backwards", Target.SENSOR, Effect.BACKWARDS, rate=0.3, magnitude=0.12,
              sensor="rgbd", description="a frame stamped 0.12 s early: before the last one"),
    FaultSpec("lidar_latency", Target.SENSOR, Effect.SENSOR_LATENCY, rate=0.5, duration_s=0.4,
              magnitude=0.2, sensor="lidar", description="LiDAR 0.2 s late for 0.4 s"),
    FaultSpec("rgbd_latency", Target.SENSOR, Effect.SENSOR_LATENCY, rate=0.5, duration_s=0.5,
              magnitude=0.3, sensor="rgbd", description="camera 0.3 s late for 0.5 s"),
    FaultSpec("sensor_silent", Target.SENSOR, Effect.SILENT, start_s=1.5, sensor=CYCLE,
              description="one sensor (lidar, rgbd, proprio in turn) stops at 1.5 s"),
    FaultSpec("reasoner_failures", Target.REASONER, Effect.REASONER_FAILURES, rate=0.5,
              description="every VLM failure kind, a raising and a malformed reasoner"),
    FaultSpec("vlm_http", Target.REASONER, Effect.VLM_HTTP, rate=0.5, start_s=0.0,
              description="VLMReasoner over HTTP against a server failing half its answers"),
    FaultSpec("vlm_slow_headers", Target.REASONER, Effect.VLM_SLOW_HEADERS, rate=0.5,
              start_s=0.0, magnitude=0.05,
              description="half the answers' headers one byte per 0.05 s: deadline 0.2 s"),
    FaultSpec("controller_refuse", Target.CONTROLLER, Effect.REFUSE, rate=1.0,
              description="the controller does not execute a dispatched transition"),
    FaultSpec("controller_fail_mid", Target.CONTROLLER, Effect.FAIL_MID, rate=1.0,
              description="a transition fails half-way and is undone"),
    FaultSpec("command_drop", Target.CONTROLLER, Effect.DROP_COMMANDS, rate=0.4,
              duration_s=0.8, description="every command lost for 0.8 s: TTL must stop"),
    FaultSpec("collect_sigkill", Target.PROCESS, Effect.SIGKILL_COLLECT, rate=3,
              description="SIGKILL of `wavego collect` at random points, then resume"),
    FaultSpec("run_sigkill", Target.PROCESS, Effect.SIGKILL_RUN, rate=3,
              description="SIGKILL of `wavego evaluate` (oracle, 1.5 s episodes), then resume"),
    FaultSpec("episode_id_traversal", Target.INPUT, Effect.PATH_ID,
              description="episode ids ../../x, /abs/x, a/../../x, .. and a symlinked "
                          "folder, to run and evaluate"),
)
FAULT_NAMES: tuple[str, ...] = tuple(f.name for f in FAULTS)


def fault(name: str) -> FaultSpec:
    """The registered fault called ``name``."""
    for spec in FAULTS:
        if spec.name == name:
            return spec
    raise ConfigError("fault", name, f"unknown; one of {list(FAULT_NAMES)}")


@dataclass(frozen=True)
class FaultConfig:
    """One matrix run: which faults, how many episodes of which suite, how long, which seed."""

    faults: tuple[str, ...] = FAULT_NAMES
    episodes: int = 3
    ticks: int = 300  # controller ticks per episode (20 ms each): truncated episodes
    seed: int = 0
    suite: str = "id"
    prefetch: bool = True  # runtime requests the next rollout while a prefix runs

    def __post_init__(self) -> None:
        if not isinstance(self.faults, tuple) or not self.faults:
            raise ConfigError("faults", self.faults, "must be a non-empty tuple of names")
        for name in self.faults:
            fault(name)
        if len(set(self.faults)) != len(self.faults):
            raise ConfigError("faults", self.faults, "must not repeat a fault")
        if self.suite not in SUITES:
            raise ConfigError("suite", self.suite, f"must be one of {SUITES}")
        for name, lo in (("episodes", 1), ("ticks", 10), ("seed", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < lo:
                raise ConfigError(name, value, f"must be an integer >= {lo}")

    @property
    def specs(self) -> tuple[FaultSpec, ...]:
        return tuple(fault(n) for n in self.faults)
