"""Compute cost as simulated latency: `ChargedPredictor` (a benchmarked figure, repeatable)
and `MeasuredPredictor` (the wall time of each call, not repeatable on a loaded machine).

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

import json
import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

from wavego.errors import ConfigError, InvalidValue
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


LATENCY_FILE = "latency.json"
LATENCY_FORMAT = "wavego-latency"


@dataclass(frozen=True)
class LatencyCharge:
    """A benchmarked compute time per ``predict`` call (``latency.json``)."""

    seconds: float  # the charge: median thread CPU time per call
    calls: int  # timed calls behind the median
    threads: int  # torch intra-op threads during the benchmark
    statistic: str  # how ``seconds`` was taken
    machine: str  # CPU model of the benchmarking machine
    load_avg: float  # 1-min load average when the benchmark started
    command: str  # the command that wrote it

    def __post_init__(self) -> None:
        if not (isinstance(self.seconds, float | int) and math.isfinite(self.seconds)
                and 0.0 < self.seconds < 60.0):
            raise InvalidValue("seconds", self.seconds, "must be a latency in (0, 60) s")
        for name in ("calls", "threads"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise InvalidValue(name, v, "must be an integer >= 1")
        for name in ("statistic", "machine", "command"):
            if not isinstance(getattr(self, name), str):
                raise InvalidValue(name, getattr(self, name), "must be a string")
        if not (isinstance(self.load_avg, float | int) and math.isfinite(self.load_avg)
                and self.load_avg >= 0):
            raise InvalidValue("load_avg", self.load_avg, "must be a finite load >= 0")

    def write(self, folder: str | Path) -> Path:
        path = Path(folder) / LATENCY_FILE
        path.write_text(json.dumps({"format": LATENCY_FORMAT, **asdict(self)}, indent=1) + "\n")
        return path


def load_charge(folder: str | Path) -> LatencyCharge | None:
    """The ``latency.json`` of a checkpoint folder; None if there is none."""
    path = Path(folder) / LATENCY_FILE
    if not path.is_file():
        return None
    from wavego._json import JsonError, loads

    try:
        raw = loads(path.read_bytes(), strict=True, max_chars=1 << 16)
    except JsonError as err:
        raise InvalidValue(LATENCY_FILE, str(path), f"not valid JSON: {err}") from None
    if not isinstance(raw, dict) or raw.get("format") != LATENCY_FORMAT:
        raise InvalidValue("format", raw.get("format") if isinstance(raw, dict) else raw,
                           f"{path} is not a {LATENCY_FORMAT} file")
    keys = set(LatencyCharge.__dataclass_fields__)
    missing = sorted(keys - set(raw))
    if missing:
        raise InvalidValue(missing[0], None, f"{path} lacks it")
    return LatencyCharge(**{k: raw[k] for k in keys})


class ChargedPredictor:
    """Wraps ``inner``; every rollout is charged ``max(floor, charge.seconds)`` of latency."""

    def __init__(self, inner: Predictor, charge: LatencyCharge,
                 floor: float = TimingConfig().predictor_latency) -> None:
        if not (isinstance(floor, float | int) and 0.0 <= floor < 60.0):
            raise ConfigError("floor", floor, "must be a latency in [0, 60) s")
        self.inner = inner
        self.charge = charge
        self.floor = float(floor)
        self.calls = 0

    @property
    def simulated_latency(self) -> float | None:
        return None if not self.calls else max(self.floor, self.charge.seconds)

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]:
        self.calls += 1
        return self.inner.predict(context)
