"""Predictor injectors: wrappers around any `Predictor` that break some of its rollouts.

`FaultyPredictor` always calls the wrapped predictor first (so its own state advances as
without the fault) and then raises, corrupts, delays or leaves the rollout in flight across a
cancel. It counts calls exactly as the runtime counts requests, so call n is rollout id n:
`bad_ids` are the rollouts that must never reach the actuators. `TransitionProbe` rewrites a
rollout made at rest into a mode-transition proposal, so the controller faults have
transitions to break in short episodes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from wavego.executor.protocols import PredictionContext, Predictor
from wavego.faults.spec import Effect, FaultSpec
from wavego.robot_spec import RobotSpec
from wavego.types import Prediction


@dataclass
class SharedFaultState:
    """What one injector tells another within an episode (a cancel trigger)."""

    obstacle_until: float = -1.0  # the plant shows a phantom obstacle until this time


class InjectedFault(RuntimeError):
    """Raised by an injector on purpose."""


def as_mapping(out: Prediction | Mapping[str, object]) -> dict[str, Any]:
    """A predictor's output as a mutable mapping of array copies."""
    if isinstance(out, Prediction):
        return {"latent": np.array(out.latent), "action": np.array(out.action),
                "posture": np.array(out.posture), "mode": tuple(out.mode),
                "action_entropy": np.array(out.action_entropy),
                "disagreement": np.array(out.disagreement),
                "extra": {k: np.array(v) for k, v in out.extra.items()}}
    return {k: (np.array(v) if isinstance(v, np.ndarray) else v) for k, v in out.items()}


class FaultyPredictor:
    """Wraps a predictor; implements `Predictor` and `SimulatedLatency`."""

    def __init__(self, inner: Predictor, spec: FaultSpec, rng: np.random.Generator,
                 shared: SharedFaultState) -> None:
        self._inner = inner
        self.spec = spec
        self._rng = rng
        self._shared = shared
        self.calls = 0
        self.injections = 0
        self.bad_ids: set[int] = set()  # rollout ids whose commands must never be dispatched
        # rollout id -> (requested, available) of slow rollouts sent off while a prefix drives:
        # bad if the prefix is cancelled while they are in flight (see SafetyMonitor)
        self.flights: dict[int, tuple[float, float]] = {}
        self._latency: float | None = None
        self._shape_variant = 0

    @property
    def simulated_latency(self) -> float | None:
        return self._latency

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]:
        self.calls += 1
        self._latency = None
        out = self._inner.predict(context)
        spec, obs = self.spec, context.observation
        if obs.t < spec.start_s or self._rng.random() >= spec.rate:
            return out
        if spec.effect is Effect.AFTER_CANCEL and obs.proprio.planar_speed < 0.1:
            return out  # only a request made while a prefix drives can be cancelled in flight
        self.injections += 1
        if spec.effect is Effect.AFTER_CANCEL:
            self.flights[self.calls] = (obs.t, obs.t + spec.magnitude)
        else:
            self.bad_ids.add(self.calls)
        return self._corrupt(out, obs.t)

    def _corrupt(self, out: Prediction | Mapping[str, object], t: float) -> (
            Prediction | Mapping[str, object]):
        effect, rng = self.spec.effect, self._rng
        if effect is Effect.RAISE:
            raise InjectedFault(f"injected predictor exception at t={t:.2f}")
        if effect is Effect.LATE:
            self._latency = self.spec.magnitude
            return out
        if effect is Effect.AFTER_CANCEL:
            self._latency = self.spec.magnitude
            self._shared.obstacle_until = t + self.spec.duration_s
            return out
        raw = as_mapping(out)
        if effect is Effect.NAN:
            action = np.array(raw["action"], dtype=np.float64)
            action[int(rng.integers(len(action))), int(rng.integers(3))] = np.nan
            raw["action"] = action
        elif effect is Effect.INF:
            latent = np.array(raw["latent"], dtype=np.float32)
            latent[int(rng.integers(len(latent))), 0] = np.inf
            raw["latent"] = latent
        elif effect is Effect.SHAPE:
            variant = self._shape_variant % 3
            self._shape_variant += 1
            if variant == 0:
                raw["action"] = np.asarray(raw["action"])[:-1]  # (H-1, 3)
            elif variant == 1:
                raw["latent"] = np.asarray(raw["latent"])[None]  # (1, H, D)
            else:
                del raw["disagreement"]
        return raw


class TransitionProbe:
    """Turns a rollout made at rest into a proposal to switch mode at its first step (a legal
    edge of the transition graph), at most once per ``every_s``: the controller faults need
    dispatched transitions to break. Otherwise it passes the rollout through."""

    def __init__(self, inner: Predictor, robot: RobotSpec, rng: np.random.Generator,
                 every_s: float = 2.0) -> None:
        self._inner = inner
        self._robot = robot
        self._rng = rng
        self._every = every_s
        self._last = -1e9
        self.proposals = 0

    @property
    def simulated_latency(self) -> float | None:
        value = getattr(self._inner, "simulated_latency", None)
        return value if isinstance(value, float | int) else None

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]:
        out = self._inner.predict(context)
        obs = context.observation
        p = obs.proprio
        if (obs.t - self._last < self._every or p.transition_active or p.planar_speed > 0.02
                or abs(p.wz) > 0.05):
            return out
        edges = [tr for tr in self._robot.transitions if tr.src == context.mode]
        if not edges:
            return out
        edge = edges[int(self._rng.integers(len(edges)))]
        raw = as_mapping(out)
        raw["mode"] = tuple(edge.dst for _ in range(len(raw["mode"])))
        self._last = obs.t
        self.proposals += 1
        return raw
