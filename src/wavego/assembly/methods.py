"""The methods and execution rules the benchmark compares, by name, as `RunConfig` values:
the method table that ``wavego evaluate --method``, the harness and the report read.

    from wavego.assembly.methods import method_config
    config = method_config("wavego")        # learned predictor + risk selector + interruption

Main-results rows (Table main-results): every baseline folder of `wavego.baselines` in its
`BaselineSpec.order` (each its own predictor, fixed K = 8, interruption on), then ``navwam``
(the learned joint world–action predictor with fixed K = 8 and interruption: the paper's
NavWAM-style row equals its fixed-K = 8 row) and ``wavego`` (learned predictor,
calibrated-risk selector, interruption). Ablation rows (Table ablations) all use the one
frozen learned predictor; ``fixed8`` is ``navwam`` and ``full`` is ``wavego``, so the harness
runs each once.

A method whose predictor is not registered in `wavego.assembly.config.PREDICTORS`, or whose
checkpoint folder has no ``manifest.json``, raises `ConfigError` saying which command trains
it; the reproduction then marks its rows as not run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wavego import paths
from wavego.assembly.config import PREDICTORS, SELECTORS, RunConfig, Setting
from wavego.baselines.registry import baseline_names, baselines
from wavego.baselines.spec import BaselineSpec
from wavego.errors import ConfigError


@dataclass(frozen=True)
class Method:
    """One row's execution: predictor, selector, interruption, and where its weights live."""

    name: str
    label: str  # as the paper's table names it
    predictor: str
    selector: str
    interruption: bool
    checkpoint: str | None  # None: nothing to load (the privileged reference predictor)
    train_hint: str  # the command that makes the checkpoint

    def __post_init__(self) -> None:
        if self.selector not in SELECTORS:
            raise ConfigError("selector", self.selector, f"must be one of {SELECTORS}")


_TRAIN_LEARNED = ("wavego train --config configs/predictor_default.json --data data/train "
                  f"--out {paths.PREDICTOR}/")


def _learned(name: str, label: str, selector: str, interruption: bool = True) -> Method:
    return Method(name, label, "learned", selector, interruption, paths.PREDICTOR,
                  _TRAIN_LEARNED)


def _baseline(spec: BaselineSpec) -> Method:
    """A baseline's row: its own predictor, fixed K = 8, interruption on (docs/baselines.md)."""
    folder = paths.method_checkpoint(spec.name)
    return Method(spec.name, spec.label, spec.name, "fixed8", True, folder,
                  f"wavego train --method {spec.name} --out {folder}/")


METHODS: dict[str, Method] = {m.name: m for m in (
    *(_baseline(spec) for spec in baselines()),  # every folder of wavego.baselines
    _learned("navwam", "NavWAM-style joint W–A", "fixed8"),
    _learned("wavego", "WAVE-Go", "risk"),
    # ablation-only rows (the rest of Table ablations reuses navwam and wavego)
    _learned("fixed4", "Fixed K=4", "fixed4"),
    _learned("fixed16", "Fixed K=16", "fixed16"),
    _learned("entropy", "Action entropy only", "entropy"),
    _learned("uncertainty", "World uncertainty only", "uncertainty"),
    _learned("risk_nointerrupt", "Calibrated risk", "risk", interruption=False),
    # the privileged reference predictor (plans on the true map): a test device and an upper
    # reference, never a compared method
    Method("oracle", "Reference predictor (privileged)", "reference", "risk", True, None, ""),
)}

MAIN_METHODS: tuple[str, ...] = (*baseline_names(), "navwam", "wavego")
# (row label, method that runs it) in the paper's order
ABLATIONS: tuple[tuple[str, str], ...] = (
    ("Fixed K=4", "fixed4"), ("Fixed K=8", "navwam"), ("Fixed K=16", "fixed16"),
    ("Action entropy only", "entropy"), ("World uncertainty only", "uncertainty"),
    ("Calibrated risk", "risk_nointerrupt"), ("Full WAVE-Go", "wavego"),
)
EVAL_SUITES: tuple[str, ...] = ("id", "scene_ood", "dynamic_ood")


def get_method(name: str) -> Method:
    if name not in METHODS:
        raise ConfigError("method", name, f"must be one of {tuple(METHODS)}")
    return METHODS[name]


def method_config(name: str, root: str | Path = ".", seed: int = 0,
                  setting: Setting | str = Setting.ROUTE) -> RunConfig:
    """The `RunConfig` of method ``name`` in ``setting``; checkpoints (and the route cache)
    are resolved under ``root``. With the default root ``"."`` the config holds the default
    names (``checkpoints/predictor`` ...), which open under the project home wherever the
    command runs (`wavego.paths.locate`).

    Raises `ConfigError` (field ``checkpoint`` or ``predictor``) when the method cannot run
    here: the message names the command that makes what is missing."""
    m = get_method(name)
    if m.predictor not in PREDICTORS:
        raise ConfigError("predictor", m.predictor,
                          f"not available in this build (known: {PREDICTORS}); "
                          f"it comes with its checkpoint: {m.train_hint}")
    base = Path(root)
    mode, routes = Setting(setting), str(base / paths.ROUTES)
    if m.checkpoint is None:
        return RunConfig(predictor=m.predictor, selector=m.selector,
                         interruption=m.interruption, seed=seed, goal_head=None,
                         setting=mode, route_cache=routes)
    ckpt = base / m.checkpoint
    # a default name (root ".") is looked for under the project home (wavego.paths.locate);
    # the config records the name itself
    if not (paths.locate(str(ckpt)) / "manifest.json").is_file():
        raise ConfigError("checkpoint", str(ckpt),
                          f"checkpoint missing, train it with `{m.train_hint}`")
    head = base / paths.GOAL_HEAD
    goal_head = str(head) if (paths.locate(str(head)) / "manifest.json").is_file() else None
    # the calibrated risk model (`wavego calibrate`) is resolved under the same root; the
    # runner falls back to its heuristic where it is absent or was made for another model
    return RunConfig(predictor=m.predictor, selector=m.selector,
                     interruption=m.interruption, seed=seed, checkpoint=str(ckpt),
                     goal_head=goal_head, risk_artifact=str(base / paths.RISK),
                     setting=mode, route_cache=routes)


def availability(root: str | Path = ".") -> dict[str, str | None]:
    """For each method: None if it can run here, else why not (the ConfigError text)."""
    out: dict[str, str | None] = {}
    for name in METHODS:
        try:
            method_config(name, root)
            out[name] = None
        except ConfigError as err:
            out[name] = str(err)
    return out
