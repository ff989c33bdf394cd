"""What a baseline method registers: `BaselineSpec` (light) and `BaselineModel` (its torch
half). A baseline is one folder of `wavego.baselines` (docs/baselines.md, "Adding a method"):

    wavego/baselines/<name>/__init__.py   SPEC = BaselineSpec(name="<name>", ...)  no torch
    wavego/baselines/<name>/model.py      MODEL = BaselineModel(build=..., ...)    torch

`wavego.baselines.registry` finds the folders by that convention (LeRobot's pattern: a name
maps to its modules, the heavy one imported only when a model is built, trained or run), and
the CLI's choices, the trainer, the runner's factories and the method table all read it — so
adding a method touches its own folder and nothing else.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

from wavego.errors import ConfigError
from wavego.predictor.config import LossWeights

if TYPE_CHECKING:
    import numpy as np
    from torch import Tensor, nn

    from wavego.baselines.config import BaselineConfig
    from wavego.executor.protocols import Predictor
    from wavego.predictor.losses import TargetEncoder
    from wavego.predictor.model import ModelInputs
    from wavego.predictor.tensors import Targets
    from wavego.robot_spec import RobotSpec

LOSS_TERMS = frozenset(f.name for f in fields(LossWeights))


@dataclass(frozen=True)
class BaselineSpec:
    """A baseline's name and what the method table and the trainer need to know of it."""

    name: str  # the folder's name; the value of --method / --predictor
    label: str  # as Table main-results names the row
    order: int  # the row's place in Table main-results (the paper's order)
    terms: frozenset[str]  # the `LossWeights` terms it trains; every other weight must be 0
    measured_latency: bool = False  # its measured compute per call is its simulated latency
    # in the route setting its goal image is the next route node's image (`baselines.subgoal`):
    # a planner toward a goal latent cannot read c_t's node vector
    route_subgoal: bool = False

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ConfigError("name", self.name, "must be a Python identifier (a folder name)")
        if not self.terms or not self.terms <= LOSS_TERMS:
            raise ConfigError("terms", sorted(self.terms),
                              f"must be a non-empty subset of {sorted(LOSS_TERMS)}")

    @property
    def uses_target(self) -> bool:
        """Whether its loss has a future-latent term (and so needs an EMA target encoder)."""
        return "future" in self.terms


BuildFn = Callable[["BaselineConfig", int], "nn.Module"]
PredictorFn = Callable[["nn.Module", "BaselineConfig", "RobotSpec", "np.random.Generator | None"],
                       "Predictor"]
LossFn = Callable[["nn.Module", "TargetEncoder | None", "ModelInputs", "Targets",
                   "BaselineConfig", "Tensor"], "tuple[Tensor, dict[str, float]]"]


@dataclass(frozen=True)
class BaselineModel:
    """A baseline's model: how it is built, run and trained.

    ``build(cfg, seed)``: a freshly initialised model, deterministic in ``seed``;
    ``predictor(model, cfg, robot, rng)``: a fresh executor `Predictor` on a loaded model (the
    model is shared, not copied; ``rng`` is a planner's generator where it has one);
    ``loss(model, target, x, y, cfg, future_idx)``: the training loss of one batch and its
    logs (``target`` is the EMA target encoder when `BaselineSpec.uses_target`).
    """

    build: BuildFn
    predictor: PredictorFn
    loss: LossFn
