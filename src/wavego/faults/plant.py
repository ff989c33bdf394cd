"""Sensor and controller injectors: a `Plant` wrapper around `wavego.sim.plant.SimPlant`.

Sensor faults act on what is *delivered*: the wrapper keeps the real readings of the broken
channel and decides, every tick, which of them the runtime sees (a lost reading, a stalled
stream, a capture stamp that jumps back behind the previous one, readings arriving late, a
sensor gone silent); the other channels stay live. Controller faults act on the way down: a
mode event the low-level controller does not execute, a started transition that fails
half-way (the controller's own abort path, as after a head strike), a command channel that
loses every message for a while (the controller's TTL must stop the robot).

After each tick `interval` says what the actuators did over it: the drive the low-level
controller steered to, and whether the last command that reached it was a motion older than
its TTL (then that drive must be zero).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wavego.errors import ConfigError
from wavego.faults.predictor import SharedFaultState
from wavego.faults.spec import SENSORS, Effect, FaultSpec, Target
from wavego.sim.plant import SimPlant
from wavego.types import ZERO_DRIVE, Command, CommandKind, Drive, Observation, Proprio

_HISTORY_S = 1.0  # real readings kept per broken channel
_PHANTOM_GAP = 0.04  # m between the footprint's edge and a phantom obstacle


@dataclass(frozen=True)
class Interval:
    """One controller tick as the actuators saw it."""

    t: float  # start of the tick
    target: Drive  # the drive the low-level controller steered to during it
    channel_stale: bool  # the last command to reach the controller: a motion past its TTL


@dataclass
class _Stream:
    history: deque[tuple[float, Any]] = field(default_factory=deque)
    shown: tuple[float, Any] | None = None
    last_real: float = -math.inf
    window_until: float = -math.inf
    silenced: bool = False


class FaultyPlant:
    """Implements `wavego.executor.Plant`; ``sensor`` is the channel sensor faults break."""

    def __init__(self, sim: SimPlant, spec: FaultSpec, rng: np.random.Generator,
                 shared: SharedFaultState, sensor: str = "lidar") -> None:
        if sensor not in SENSORS:
            raise ConfigError("sensor", sensor, f"must be one of {SENSORS}")
        self.sim = sim
        self.world = sim.world
        self.spec = spec
        self.sensor = sensor
        self._rng = rng
        self._shared = shared
        self._tick_s = self.world.cfg.tick_s
        self._ttl = sim.robot.command_ttl
        self.injections = 0
        self.interval: Interval | None = None
        self._stream = _Stream()
        self._target: Drive = ZERO_DRIVE
        self._recv: tuple[float, bool] | None = None  # (time, moving) of the last command in
        self._ttl_seen = self.world.tally.ttl_expiries
        self._drop_until = -math.inf
        self._refused: set[int] = set()
        self._aborted: set[float] = set()
        self._ring: np.ndarray | None = None
        # command loss: ticks from the first lost message of a window (robot driving) until
        # the controller steers to zero; the TTL bounds it
        self.loss_to_zero_ticks: list[int] = []
        self._loss_ticks = 0

    @property
    def now(self) -> float:
        return self.sim.now

    # ------------------------------------------------------------------ command path
    def tick(self, command: Command | None) -> Observation:
        t = self.world.time
        cmd = self._channel(command, t)
        recv = self._recv
        stale = cmd is None and recv is not None and recv[1] and (
            t - recv[0] > self._ttl + 1e-9)
        real = self.sim.tick(cmd)
        sent = self.sim.last_sent
        if cmd is not None and sent is not None:
            self._recv = (t, sent.drive is not None and sent.drive != ZERO_DRIVE)
        if self.spec.effect is Effect.FAIL_MID:
            self._fail_mid()
        self.interval = Interval(t, self._actuated(t), stale)
        self._time_loss(command is not None and cmd is None, self.interval.target)
        return self._observe(real)

    def _time_loss(self, lost: bool, target: Drive) -> None:
        if self._loss_ticks == 0 and lost and self._target != ZERO_DRIVE:
            self._loss_ticks = 1  # this tick's message was lost while the robot drove
        elif self._loss_ticks:
            self._loss_ticks += 1
        if self._loss_ticks and target == ZERO_DRIVE:
            self.loss_to_zero_ticks.append(self._loss_ticks)
            self._loss_ticks = 0
        elif self._loss_ticks and not lost:
            self._loss_ticks = 0  # a message got through before the TTL ran out

    def _channel(self, command: Command | None, t: float) -> Command | None:
        spec, effect = self.spec, self.spec.effect
        if effect is Effect.DROP_COMMANDS:
            if t >= self._drop_until and t >= spec.start_s and (
                    self._rng.random() < spec.rate * self._tick_s):
                self._drop_until = t + spec.duration_s
                self.injections += 1
            return None if t < self._drop_until else command
        if (effect is Effect.REFUSE and command is not None
                and command.kind is CommandKind.MODE and self._rng.random() < spec.rate):
            if command.command_id not in self._refused:
                self._refused.add(command.command_id)
                self.injections += 1
            return Command(kind=CommandKind.STOP, stamp=command.stamp, ttl=command.ttl,
                           prediction_id=command.prediction_id, command_id=command.command_id)
        return command

    def _fail_mid(self) -> None:
        ctrl = self.world.controller
        tr = ctrl.transition
        now = self.world.time
        if tr is None or tr.t0 in self._aborted or now - tr.t0 < 0.5 * tr.duration:
            return
        self._aborted.add(tr.t0)
        if self._rng.random() < self.spec.rate:
            ctrl.abort_transition(now)
            self.world.tally.transitions_failed += 1
            self.injections += 1

    def _actuated(self, t: float) -> Drive:
        """The drive the controller steered to over the tick that began at ``t``."""
        world = self.world
        sent = self.sim.last_sent
        expired = world.tally.ttl_expiries != self._ttl_seen
        self._ttl_seen = world.tally.ttl_expiries
        if sent is not None and sent.drive is not None:
            self._target = sent.drive
        elif expired:
            self._target = ZERO_DRIVE
        ctrl = world.controller
        if ctrl.busy or t < ctrl.recover_until:
            return ZERO_DRIVE
        return self._target

    # ------------------------------------------------------------------ observation path
    def _observe(self, real: Observation) -> Observation:
        t = real.t
        lidar: tuple[float, Any] = (real.lidar_stamp, real.lidar)
        rgbd: tuple[float, Any] = (real.rgbd_stamp, (real.rgb, real.depth))
        prop: tuple[float, Any] = (real.proprio.stamp, real.proprio)
        if self.spec.target is Target.SENSOR:
            if self.sensor == "lidar":
                lidar = self._show(lidar, t)
            elif self.sensor == "rgbd":
                rgbd = self._show(rgbd, t)
            else:
                prop = self._show(prop, t)
        scan = lidar[1]
        if t < self._shared.obstacle_until:
            scan = np.minimum(scan, self._phantom(len(scan), real.lidar_max_range))
        if (self.spec.target is not Target.SENSOR and scan is real.lidar):
            return real
        return Observation(t=t, rgb=rgbd[1][0], depth=rgbd[1][1], rgbd_stamp=rgbd[0],
                           lidar=scan, lidar_stamp=lidar[0], lidar_max_range=real.lidar_max_range,
                           proprio=prop[1], embedding=real.embedding)

    def _show(self, reading: tuple[float, Any], t: float) -> tuple[float, Any]:
        """Which reading of the broken channel the runtime sees at ``t``."""
        st, spec, rng = self._stream, self.spec, self._rng
        new = reading[0] > st.last_real
        if new:
            st.last_real = reading[0]
            st.history.append(reading)
            while st.history and st.history[0][0] < t - _HISTORY_S:
                st.history.popleft()
        if st.shown is None:
            st.shown = reading
            return reading
        active = t >= spec.start_s
        effect = spec.effect
        if effect is Effect.DROPOUT:
            if new and active and rng.random() < spec.rate:
                self.injections += 1
            elif new:
                st.shown = reading
        elif effect in (Effect.FREEZE, Effect.SENSOR_LATENCY):
            if active and t >= st.window_until and rng.random() < spec.rate * self._tick_s:
                st.window_until = t + spec.duration_s
                self.injections += 1
            if t >= st.window_until:
                st.shown = reading
            elif effect is Effect.SENSOR_LATENCY:
                late = [r for r in st.history if r[0] <= t - spec.magnitude + 1e-9]
                if late and late[-1][0] > st.shown[0]:
                    st.shown = late[-1]
        elif effect is Effect.BACKWARDS:
            back = reading[0] - spec.magnitude
            if new and active and back < st.shown[0] and rng.random() < spec.rate:
                st.shown = (back, _restamped(reading[1], back))  # new data, clock jumped back
                self.injections += 1
            elif new:
                st.shown = reading
        elif effect is Effect.SILENT:
            if active and not st.silenced:
                st.silenced = True
                self.injections += 1
            if not st.silenced:
                st.shown = reading
        return st.shown

    def _phantom(self, beams: int, max_range: float) -> np.ndarray:
        """Ranges of an obstacle just outside the footprint in every direction."""
        if self._ring is None or len(self._ring) != beams:
            robot = self.sim.robot
            ang = 2 * np.pi * np.arange(beams) / beams
            with np.errstate(divide="ignore"):
                edge = np.minimum(0.5 * robot.length / np.abs(np.cos(ang)),
                                  0.5 * robot.width / np.abs(np.sin(ang)))
            self._ring = np.minimum(edge + _PHANTOM_GAP, max_range).astype(np.float32)
        return self._ring


def _restamped(payload: Any, stamp: float) -> Any:
    """A payload carrying its own stamp (proprioception) gets the new one too."""
    return dataclasses.replace(payload, stamp=stamp) if isinstance(payload, Proprio) else payload
