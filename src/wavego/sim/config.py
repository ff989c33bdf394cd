"""Simulator configuration: timing, sensor geometry and the robot's physical parameters."""

from __future__ import annotations

from dataclasses import dataclass, field

from wavego.errors import ConfigError
from wavego.sim.controller import ControllerConfig
from wavego.sim.mjcf import RobotDynamics
from wavego.sim.odometry import OdometryConfig
from wavego.sim.sensors import SensorConfig
from wavego.sim.yielding import YieldConfig


@dataclass(frozen=True)
class SimConfig:
    """Defaults follow ../shared/DESIGN.md: physics 200 Hz, controller 50 Hz, commands 10 Hz.
    Sensor geometry, rates, latencies and noise live in ``sensors``; the drift of the
    dead-reckoning estimate in ``odometry``."""

    physics_dt: float = 0.005
    tick_s: float = 0.02
    command_s: float = 0.1
    sensors: SensorConfig = field(default_factory=SensorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    dynamics: RobotDynamics = field(default_factory=RobotDynamics)
    deadlock_window_s: float = 15.0  # no 0.3 m of net motion over this window = deadlock
    deadlock_distance: float = 0.3
    # how movers react to the robot (yield, then turn back): the same for every method
    movers: YieldConfig = field(default_factory=YieldConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)

    def __post_init__(self) -> None:
        if not self.physics_dt > 0:
            raise ConfigError("physics_dt", self.physics_dt, "must be positive")
        for name, value in (("tick_s", self.tick_s), ("command_s", self.command_s)):
            ratio = value / self.physics_dt
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise ConfigError(name, value,
                                  f"is not a multiple of physics_dt {self.physics_dt}")
        ratio = self.command_s / self.tick_s
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError("command_s", self.command_s,
                              f"is not a multiple of tick_s {self.tick_s}")

    @property
    def substeps(self) -> int:
        """Physics steps per controller tick."""
        return round(self.tick_s / self.physics_dt)

    @property
    def ticks_per_command(self) -> int:
        return round(self.command_s / self.tick_s)
