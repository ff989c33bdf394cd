"""The stopping probes of the paper's Additional Measurements, in our MuJoCo world.

1. **Settling** (`settling_trials`): in an empty hall the robot is driven straight ahead at a
   commanded forward speed until steady, then a zero command is published; the true speed is
   recorded every controller tick, and the settling delay is the time from the zero-command
   publication until the speed stays below ``eps``. Nine commanded speeds by default. This is
   body dynamics only (controller ramp + physics).
2. **Cancellation** (`cancellation_probes`): the runtime executes a scripted straight-ahead
   prefix with fixed K; a mover crosses the corridor ahead at a scheduled time, shifted across
   the probes so the invalidation lands at every phase of the prefix. The cancellation delay is
   the evaluator's reaction latency (`ReactionMonitor`): from the delivery of the first reading
   that shows a pending command meeting the mover to the publication of a stop or replacement.
   With interruption the runtime cancels at once; without it the prefix runs to its end (the
   emergency stop is kept out of the way with a small distance, as the paper's probe measures
   software response only, not sensing or braking).

The scripted predictor and the zero risk are probe devices, not methods: the probe isolates
the executor's response from any model.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.eval.reaction import CountingAudit, ReactionMonitor
from wavego.executor import (
    ClearanceConfig,
    FixedK,
    MemoryAudit,
    PredictionContext,
    Runtime,
    RuntimeConfig,
)
from wavego.reasoner import initial_task_state
from wavego.sim.config import SimConfig
from wavego.sim.plant import SimPlant
from wavego.sim.scene import Room, Scene
from wavego.sim.schedule import MovingObstacle
from wavego.sim.world import World
from wavego.types import Command, VetoCode

HALL = (-1.0, -2.0, 30.0, 2.0)
PROBE_SPEED = 0.8  # m/s forward in the cancellation probe
APPEAR = 1.2  # s: earliest scheduled crossing
CROSS_SPEED = 2.5  # m/s: the mover's speed along its schedule
STAY_POINTS = 80  # 5 cm jitter segments on the corridor axis: 80 · 0.05 / 2.5 = 1.6 s each way
DEFAULT_SPEEDS: tuple[float, ...] = tuple(round(float(v), 3) for v in np.linspace(0.3, 1.5, 9))


def _hall() -> Scene:
    x0, y0, x1, y1 = HALL
    return Scene("probe", 0, HALL, (Room(x0, y0, x1, y1),), (), (), (0.5, 0.5, 0.5))


@dataclass(frozen=True)
class SettlingTrial:
    commanded: float  # m/s
    settling_s: float | None  # None: not settled within the observed window
    speed_at_zero: float  # true speed when the zero command was published
    trace: tuple[tuple[float, float], ...]  # (time since zero command, speed)

    def to_dict(self) -> dict[str, Any]:
        return {"commanded": self.commanded, "settling_s": self.settling_s,
                "speed_at_zero": self.speed_at_zero, "trace": [list(p) for p in self.trace]}


def settling_trial(speed: float, drive_s: float = 3.0, observe_s: float = 4.0,
                   eps: float = 0.05, config: SimConfig | None = None) -> SettlingTrial:
    """One trial at commanded forward ``speed`` (m/s)."""
    cfg = config or SimConfig()
    world = World(_hall(), (0.0, 0.0, 0.0), [], cfg, np.random.default_rng(0))
    while world.time < drive_s - 1e-9:
        world.tick((speed, 0.0, 0.0))
    t0, v0 = world.time, world.speed()
    trace: list[tuple[float, float]] = []
    while world.time < t0 + observe_s - 1e-9:
        world.tick((0.0, 0.0, 0.0))  # the zero command, re-published every tick
        trace.append((round(world.time - t0, 4), world.speed()))
    settled: float | None = None
    for t, v in trace:  # the first instant after which the speed stays below eps
        if v > eps:
            settled = None
        elif settled is None:
            settled = t
    return SettlingTrial(speed, settled, v0, tuple(trace))


def settling_trials(speeds: tuple[float, ...] = DEFAULT_SPEEDS, **kw: Any) -> list[SettlingTrial]:
    return [settling_trial(v, **kw) for v in speeds]


class _Ahead:
    """Probe device: drives straight ahead at PROBE_SPEED (ramped) in the current mode."""

    def predict(self, context: PredictionContext) -> dict[str, Any]:
        h = 16
        v0 = max(context.observation.proprio.vx, 0.0)
        vx = np.minimum(v0 + 0.12 * np.arange(1, h + 1), PROBE_SPEED)
        return {"latent": np.zeros((h, 2), np.float32),
                "action": np.stack([vx, np.zeros(h), np.zeros(h)], axis=1),
                "posture": np.full(h, context.observation.proprio.body_height),
                "mode": (context.mode,) * h, "action_entropy": np.full(h, 0.1),
                "disagreement": np.zeros(h)}


class _NoRisk:
    def step_risk(self, observation: object, prediction: object) -> np.ndarray:
        return np.full(16, 1e-3)


@dataclass(frozen=True)
class CancellationProbe:
    k: int
    interruption: bool
    offset_s: float  # schedule shift of the crossing
    delay_s: float | None  # reaction latency of the first invalidation (None: none seen)
    response: str | None
    pending_steps: int | None
    # no ground-truth invalidation was ever seen because the runtime's own (inflated) swept
    # check had already cancelled the prefix: a response ahead of the event, delay 0
    preempted: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"k": self.k, "interruption": self.interruption, "offset_s": self.offset_s,
                "delay_s": self.delay_s, "response": self.response,
                "pending_steps": self.pending_steps, "preempted": self.preempted}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CancellationProbe:
        """The probe `to_dict` wrote."""
        return cls(**d)


def cancellation_probe(k: int, interruption: bool, offset_s: float,
                       config: SimConfig | None = None) -> CancellationProbe:
    """One scheduled invalidation: at ``APPEAR + offset_s`` a mover darts from the side wall
    into the corridor ~2 m ahead of the robot's expected spot and stays there for seconds
    (it jitters by 5 cm on the axis: a mover's schedule runs at one constant speed)."""
    appear = APPEAR + offset_s
    cross_x = PROBE_SPEED * max(appear - 0.4, 0.0) + 2.0
    jitter = tuple((cross_x, 0.05 * (i % 2)) for i in range(1, 1 + STAY_POINTS))
    mover = MovingObstacle(radius=0.25, height=1.0, rgba=(0.9, 0.2, 0.2, 1.0),
                           waypoints=((cross_x, 1.7), (cross_x, 0.0), *jitter),
                           speed=CROSS_SPEED, start_time=appear)
    world = World(_hall(), (0.0, 0.0, 0.0), [mover], config or SimConfig(),
                  np.random.default_rng(0))
    plant = SimPlant(world)
    runtime = Runtime(predictor=_Ahead(), risk=_NoRisk(), selector=FixedK(k),
                      goal_image=np.zeros((8, 8, 3), np.uint8),
                      task_state=initial_task_state(None),
                      config=RuntimeConfig(interruption=interruption, clearance=ClearanceConfig(
                          estop_distance=0.02, depth=None)),
                      audit=CountingAudit(MemoryAudit()))
    monitor = ReactionMonitor(world)
    cmd: Command | None = None
    end = appear + 6.0
    while world.time < end and not monitor.events:
        obs = plant.tick(cmd)
        monitor.observed(obs, cmd, runtime.pending())
        cmd = runtime.tick(obs)
        monitor.published(cmd)
    monitor.finish()
    if not monitor.events:
        pre = runtime.counters.cancels.get(VetoCode.CLEARANCE, 0) > 0
        return CancellationProbe(k, interruption, offset_s, None, None, None, preempted=pre)
    ev = monitor.events[0]
    return CancellationProbe(k, interruption, offset_s, ev.latency, ev.response,
                             ev.pending_steps)


def cancellation_probes(n: int = 18, ks: tuple[int, ...] = (4, 8, 16),
                        span_s: float = 1.7) -> list[CancellationProbe]:
    """``n`` scheduled invalidations per (K, interruption), offsets spread over ``span_s``."""
    offsets = [round(span_s * i / n, 4) for i in range(n)]
    return [cancellation_probe(k, intr, off) for k in ks for intr in (True, False)
            for off in offsets]


def summarize_cancellation(probes: list[CancellationProbe]) -> list[dict[str, Any]]:
    """Mean / max delay per (K, interruption): pre-empted probes count as delay 0 in
    ``mean_s``; ``mean_events_s`` averages the observed invalidations only; ``missed`` probes
    saw neither (they count in neither mean)."""
    out = []
    for k in sorted({p.k for p in probes}):
        for intr in (True, False):
            sel = [p for p in probes if p.k == k and p.interruption == intr]
            got = [p.delay_s for p in sel if p.delay_s is not None]
            pre = sum(p.preempted for p in sel)
            eff = got + [0.0] * pre  # a pre-empted probe was answered before the event
            out.append({"k": k, "interruption": intr, "n": len(sel), "events": len(got),
                        "preempted": pre, "missed": len(sel) - len(got) - pre,
                        "mean_s": float(np.mean(eff)) if eff else None,
                        "mean_events_s": float(np.mean(got)) if got else None,
                        "max_s": float(np.max(eff)) if eff else None})
    return out


def settling_range(trials: list[SettlingTrial]) -> tuple[float, float] | None:
    got = [t.settling_s for t in trials if t.settling_s is not None]
    return (min(got), max(got)) if got else None


def monotone_in_speed(trials: list[SettlingTrial]) -> bool:
    """Settling delay grows with commanded speed: never shorter by more than one tick at a
    higher speed, and longer at the highest than at the lowest."""
    got = sorted((t.commanded, t.settling_s) for t in trials if t.settling_s is not None)
    if len(got) < 2:
        return False
    steady = all(b[1] >= a[1] - 0.02 - 1e-9 for a, b in itertools.pairwise(got))
    return steady and got[-1][1] > got[0][1] + 1e-9
