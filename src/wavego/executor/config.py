"""Frozen configuration of the executor: every threshold has a name and is checked once.

Defaults follow ../shared/DESIGN.md (controller 50 Hz, command step 0.1 s, TTL 0.2 s) and the
Go2-W-like `RobotSpec`; they are starting points for the simulator, not tuned values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from wavego.errors import ConfigError
from wavego.executor.depth_points import DepthConfig
from wavego.robot_spec import DEFAULT_ROBOT, Mode

CANDIDATES: tuple[int, ...] = (4, 8, 16)  # the default candidate prefix lengths 𝒦


def _check_positive(obj: object, *, allow_zero: tuple[str, ...] = ()) -> None:
    """Every float field of ``obj`` must be finite and positive (or >= 0 where allowed)."""
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        ok = math.isfinite(value) and (value >= 0 if f.name in allow_zero else value > 0)
        if not ok:
            raise ConfigError(f.name, value, "must be finite and positive")


@dataclass(frozen=True)
class TimingConfig:
    """Rates and simulated latencies of the multi-rate loop (seconds)."""

    tick: float = 0.02  # controller tick: checks + dispatch
    command_step: float = 0.1  # each predicted action is held this long
    predictor_latency: float = 0.12  # from request to availability of a rollout
    reasoner_latency: float = 0.3  # from request to availability of a task state
    max_prediction_age: float = 0.35  # a buffered rollout older than this is discarded
    settle_timeout: float = 1.0  # wait for stationarity before gating a posture/mode event
    confirm_margin: float = 0.6  # a transition must be confirmed within duration + this
    posture_duration: float = 0.5  # s a posture change is given before the confirm margin
    prefetch: bool = False  # request the next rollout one latency before the prefix ends
    # a reasoner that measures its wall-clock latency (a served VLM) has it applied instead of
    # reasoner_latency; False keeps the fixed latency (repeatable runs)
    measured_reasoner_latency: bool = True

    def __post_init__(self) -> None:
        _check_positive(self)
        ratio = self.command_step / self.tick
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ConfigError("command_step", self.command_step,
                              f"must be a whole multiple of tick {self.tick}")

    @property
    def ticks_per_step(self) -> int:
        return round(self.command_step / self.tick)


@dataclass(frozen=True)
class FreshnessConfig:
    """Stale-sensing thresholds: the largest admissible age of each sensor's latest data."""

    max_rgbd_age: float = 0.25  # 10 Hz + 50 ms latency gives at most 0.15 s normally
    max_lidar_age: float = 0.12  # 20 Hz + 20 ms latency gives at most 0.07 s normally
    max_proprio_age: float = 0.06  # 50 Hz

    def __post_init__(self) -> None:
        _check_positive(self)


@dataclass(frozen=True)
class ClearanceConfig:
    """Swept-footprint clearance check and the independent emergency stop."""

    margin: float = 0.05  # footprint inflation (m) for the swept check
    # m/s^2 assumed for the braking margin: the weakest mode's deceleration of the Go2-W-like
    # robot (crouch 0.8, walk 1.0, wheel 1.2 m/s^2 in wavego.sim.controller). 2.0 halved the
    # stopping distance of a 0.55 m/s approach and let the reference predictor brake into walls
    # (scene_ood oracle: 7.37 -> 4.73 collisions / 100 m, SR 89.9 -> 91.9 %)
    braking_decel: float = 0.8
    reaction_time: float = 0.04  # s added to the integration horizon
    sample_dt: float = 0.1  # s at most between swept-footprint samples (also <= margin apart)
    estop_distance: float = 0.12  # m from the footprint edge along the direction of motion
    estop_half_angle: float = 0.6  # rad, half-width of the cone around the motion direction
    # below this planar speed (m/s) the e-stop judges the motion by its swept true footprint
    # over estop_horizon s instead of the cone: a turn in place or a creep beside a wall is
    # stopped only when it would push into a return, never merely for being near one
    estop_speed_floor: float = 0.05
    estop_horizon: float = 0.1
    # sweep the whole rest of the prefix (True) or only the command about to be published
    prefix_lookahead: bool = True
    # obstacle points from the depth image too (what the LiDAR plane misses); None: LiDAR only
    depth: DepthConfig | None = field(default_factory=DepthConfig)

    def __post_init__(self) -> None:
        _check_positive(self, allow_zero=("margin", "reaction_time"))


@dataclass(frozen=True)
class ResidualConfig:
    """Prediction-residual thresholds (measured egomotion / embedding vs the prediction)."""

    max_velocity_residual: float = 0.35  # weighted m/s, see checks.velocity_residual
    yaw_weight: float = 0.3  # m per rad: weight of wz against vx, vy
    grace: float = 0.06  # s after a dispatch before the residual is checked
    # how fast the robot can be expected to change its twist (m/s², rad/s²): a robot still
    # catching up from the twist it had when the prefix began, no slower than this, lags
    # behind its commands without a residual (checks.reachable_twist)
    response_accel: float = 1.2
    response_yaw_accel: float = 3.0
    max_latent_residual: float | None = None  # RMS latent distance; None disables

    def __post_init__(self) -> None:
        _check_positive(self, allow_zero=("grace",))
        if self.max_latent_residual is not None and not self.max_latent_residual > 0:
            raise ConfigError("max_latent_residual", self.max_latent_residual, "must be > 0")


@dataclass(frozen=True)
class GateConfig:
    """Thresholds of the five transition-gate factors (eq:transition-gate)."""

    max_sensor_age: float = 0.15  # fresh: every sensor at most this old (rgbd may be 0.25)
    max_rgbd_age: float = 0.25
    max_speed: float = DEFAULT_ROBOT.max_transition_speed  # stable: planar speed (m/s)
    max_yaw_rate: float = 0.1  # stable: |wz| (rad/s)
    max_tilt: float = DEFAULT_ROBOT.max_transition_tilt  # stable: |roll|, |pitch| (rad)
    # clear: free ring around the footprint (m). Small: crouching or standing moves the body
    # vertically, so it needs room to settle, not a corridor (overhead room is the head-strike
    # risk, which LiDAR cannot see: the barrier lies above or below its plane)
    clearance: float = 0.05
    min_goal_confidence: float = 0.6  # goal: κ for task transitions
    min_goal_evidence: float = 1.0  # goal: s for task transitions
    height_tolerance: float = 0.02  # m: posture confirmed / posture event threshold
    # m the robot must move before a mode change that failed is tried again (g^valid): a
    # stand-up that struck a barrier is not retried from under it (route_v1: 11 in a row)
    retry_distance: float = 0.3

    def __post_init__(self) -> None:
        _check_positive(self)
        if self.min_goal_confidence > 1:
            raise ConfigError("min_goal_confidence", self.min_goal_confidence, "must be <= 1")


@dataclass(frozen=True)
class BackoffConfig:
    """Clearing moves the executor makes itself (`wavego.executor.backoff`)."""

    enabled: bool = True
    speed: float = 0.1  # m/s, slow: well inside every mode's limits
    max_distance: float = 0.2  # m, the longest clearing move
    resolution: float = 0.01  # m between the move lengths tried
    min_gain: float = 0.01  # m: a move must widen the smallest gap at least this much
    gate_extra: float = 0.02  # m beyond the gate's free ring that a clearing move aims for
    boxed_cancels: int = 3  # clearance/e-stop cancels in a row, no step completed: boxed in
    boxed_gain: float = 0.05  # m a boxed-in robot widens its smallest gap by
    # a boxed-in robot's move ends as near the task state's next route node as it can (among
    # the moves that widen the gap enough and pass the e-stop and swept checks) instead of
    # being the shortest: backing straight off, it came back to the same spot beside a
    # doorway's jamb until the timeout
    boxed_toward_node: bool = True
    # K = 0 (risk budget) this many times in a row with the robot still: re-sensing in place
    # changes nothing, so a robot nearer than ``risk_gap`` to a return is moved away first
    risk_refusals: int = 5
    risk_gap: float = 0.15  # m of free ring a risk-refused clearing move aims for

    def __post_init__(self) -> None:
        _check_positive(self)
        if self.resolution > self.max_distance:
            raise ConfigError("resolution", self.resolution,
                              f"must not exceed max_distance {self.max_distance}")


@dataclass(frozen=True)
class RuntimeConfig:
    """Everything the runtime needs besides the plug-ins."""

    timing: TimingConfig = field(default_factory=TimingConfig)
    freshness: FreshnessConfig = field(default_factory=FreshnessConfig)
    clearance: ClearanceConfig = field(default_factory=ClearanceConfig)
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    gate: GateConfig = field(default_factory=GateConfig)
    backoff: BackoffConfig = field(default_factory=BackoffConfig)
    candidates: tuple[int, ...] = CANDIDATES  # the candidate prefix lengths 𝒦
    interruption: bool = True  # False: the no-interruption ablation (estop stays on)
    terminal_mode: Mode | None = None  # episode's terminal-mode requirement, if any
    # observations (one per command step, the current one last) handed to the predictor as
    # its history: h + 1 of eq:motion-token
    history: int = 4

    def __post_init__(self) -> None:
        if not 1 <= self.history <= 64:
            raise ConfigError("history", self.history, "must lie in 1..64")
        cands = self.candidates
        if not cands or list(cands) != sorted(set(cands)) or cands[0] < 1 or cands[-1] > 16:
            raise ConfigError("candidates", cands, "must be increasing, unique, in 1..16")
