"""Frozen, validated configuration of a baseline: the method, its trainer, its planner.

A baseline config file is a predictor `TrainConfig` JSON (same model shape, optimiser, budget
and data split as ``configs/predictor_default.json``) with two more keys::

    {"method": "nwm_cem", "cem": {...}, "nwm": {...}, <every TrainConfig field>}

``method`` names the baseline (a folder of `wavego.baselines`, `wavego.baselines.registry`);
``cem`` and ``nwm`` are read by ``nwm_cem`` only. Each method uses only some of the loss
weights of `LossWeights` (its `BaselineSpec.terms`); a non-zero weight on a term the method
does not have is refused (a config must say what it trains).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from wavego import _json
from wavego.baselines.registry import baseline_names, get_baseline
from wavego.errors import ConfigError
from wavego.predictor.config import TrainConfig


def _int(name: str, value: Any, lo: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(name, value, f"must be an integer >= {lo}")


def _float(name: str, value: Any, lo: float, hi: float = math.inf) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not lo < value <= hi:
        raise ConfigError(name, value, f"must be a finite number in ({lo}, {hi}]")


@dataclass(frozen=True)
class CEMConfig:
    """Cross-entropy-method planning over H-step drive sequences (normalised units).

    A candidate is ``knots`` control points per drive channel, linearly interpolated to the
    H command steps (fewer dimensions than H × 3, smoother commands). Each of ``iterations``
    rounds samples ``population`` candidates from a diagonal Gaussian, scores them with the
    world model, and refits the Gaussian to the ``elites`` cheapest; ``smoothing`` blends the
    refit with the previous distribution (0: plain CEM).
    """

    population: int = 64
    iterations: int = 5
    elites: int = 8
    knots: int = 4
    init_std: float = 0.5  # normalised drive units (action_scale: 1.5 m/s, 0.4 m/s, 1.5 rad/s)
    min_std: float = 0.05  # σ floor; also the reference of the entropy cue
    smoothing: float = 0.0  # new = (1 - s) * refit + s * old
    terminal_weight: float = 4.0  # cost weight of the last step relative to each other step
    seed: int = 0  # the planner's np.random.Generator

    def __post_init__(self) -> None:
        _int("cem.population", self.population, 2)
        _int("cem.iterations", self.iterations, 1)
        _int("cem.elites", self.elites, 1)
        _int("cem.knots", self.knots, 2)
        _int("cem.seed", self.seed, 0)
        if self.elites >= self.population:
            raise ConfigError("cem.elites", self.elites,
                              f"must be < population={self.population}")
        _float("cem.init_std", self.init_std, 0.0)
        _float("cem.min_std", self.min_std, 0.0, self.init_std)
        if not (isinstance(self.smoothing, int | float) and 0.0 <= self.smoothing < 1.0):
            raise ConfigError("cem.smoothing", self.smoothing, "must lie in [0, 1)")
        _float("cem.terminal_weight", self.terminal_weight, 0.0)


@dataclass(frozen=True)
class NWMConfig:
    """Shape of the action-conditioned latent world model (see `wavego.baselines.nwm_cem.nwm`)."""

    context_hidden: int = 128  # MLP over the history latents, proprio, past actions, LiDAR
    context_dim: int = 64
    dynamics_hidden: int = 128  # residual step z_{k+1} = z_k + f(z_k, a_k, c, k)

    def __post_init__(self) -> None:
        for name in ("context_hidden", "context_dim", "dynamics_hidden"):
            _int(f"nwm.{name}", getattr(self, name), 1)


@dataclass(frozen=True)
class BaselineConfig:
    """One baseline: ``method`` plus the trainer config and the planner's settings."""

    method: str
    train: TrainConfig = field(default_factory=TrainConfig)
    cem: CEMConfig = field(default_factory=CEMConfig)
    nwm: NWMConfig = field(default_factory=NWMConfig)

    def __post_init__(self) -> None:
        if self.method not in baseline_names():
            raise ConfigError("method", self.method, f"must be one of {baseline_names()}")
        for name, kind in (("train", TrainConfig), ("cem", CEMConfig), ("nwm", NWMConfig)):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(name, type(getattr(self, name)).__name__,
                                  f"must be a {kind.__name__}")
        used = get_baseline(self.method).terms
        for f in fields(self.train.loss):
            w = getattr(self.train.loss, f.name)
            if f.name not in used and w != 0:
                raise ConfigError(f"loss.{f.name}", w, f"method {self.method!r} has no such term "
                                                       f"(it trains {sorted(used)}); set it to 0")
        if not any(getattr(self.train.loss, t) > 0 for t in used):
            raise ConfigError("loss", asdict(self.train.loss), "every used weight is 0")

    # ------------------------------------------------------------ JSON

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "cem": asdict(self.cem), "nwm": asdict(self.nwm),
                **self.train.to_dict()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, raw: Any) -> BaselineConfig:
        if not isinstance(raw, dict):
            raise ConfigError("config", type(raw).__name__, "must be a JSON object")
        raw = dict(raw)
        method = raw.pop("method", None)
        cem = _section(CEMConfig, raw.pop("cem", {}), "cem")
        nwm = _section(NWMConfig, raw.pop("nwm", {}), "nwm")
        return cls(method=str(method), train=TrainConfig.from_dict(raw), cem=cem, nwm=nwm)

    @classmethod
    def from_json(cls, text: str) -> BaselineConfig:
        try:
            raw = _json.loads(text)
        except _json.JsonError as err:  # malformed, nested too deeply, a huge integer
            raise ConfigError("config", str(err), "is not valid JSON") from None
        return cls.from_dict(raw)

    @classmethod
    def load(cls, path: str | Path) -> BaselineConfig:
        return cls.from_json(Path(path).read_text())

    def with_steps(self, steps: int) -> BaselineConfig:
        """The same config with another step budget (warm-up kept below it)."""
        t = self.train.to_dict()
        t.update(steps=steps, warmup_steps=min(self.train.warmup_steps, max(steps - 1, 0)))
        return BaselineConfig(self.method, TrainConfig.from_dict(t), self.cem, self.nwm)


def _section(kind: Any, raw: Any, prefix: str) -> Any:
    if not isinstance(raw, dict):
        raise ConfigError(prefix, type(raw).__name__, "must be a JSON object")
    known = {f.name for f in fields(kind)}
    for key in raw:
        if key not in known:
            raise ConfigError(f"{prefix}.{key}", raw[key], "unknown field")
    return kind(**raw)
