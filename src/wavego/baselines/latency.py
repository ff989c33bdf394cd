"""Measured compute cost as simulated latency: `MeasuredPredictor`.

The runtime makes a rollout available `TimingConfig.predictor_latency` after the request,
unless the predictor offers ``simulated_latency`` (`wavego.executor.protocols.SimulatedLatency`):
then after that. `MeasuredPredictor` times every call of the predictor it wraps with
`time.perf_counter` (the real compute on this machine, at the threads it runs with) and offers

    simulated_latency = max(floor, measured wall time of the last call)

``floor`` is the nominal latency every other predictor gets (sensing, transport, one forward
pass; `TimingConfig.predictor_latency` by default): a planner that computes longer than that
waits longer, one that is faster is not given an edge over the single-pass predictors. The
measured times are kept (``latencies``) for the report.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

from wavego.errors import ConfigError
from wavego.executor.config import TimingConfig
from wavego.executor.protocols import PredictionContext, Predictor
from wavego.types import Prediction


class MeasuredPredictor:
    """Wraps ``inner``; its measured call time becomes the rollout's simulated latency."""

    def __init__(self, inner: Predictor, floor: float = TimingConfig().predictor_latency) -> None:
        if not (isinstance(floor, float | int) and 0.0 <= floor < 60.0):
            raise ConfigError("floor", floor, "must be a latency in [0, 60) s")
        self.inner = inner
        self.floor = float(floor)
        self.last_latency: float | None = None  # measured wall time of the last call (s)
        self.latencies: list[float] = []

    @property
    def simulated_latency(self) -> float | None:
        return None if self.last_latency is None else max(self.floor, self.last_latency)

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]:
        t0 = time.perf_counter()
        try:
            return self.inner.predict(context)
        finally:
            self.last_latency = time.perf_counter() - t0
            self.latencies.append(self.last_latency)
