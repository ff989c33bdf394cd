"""The baselines by name, found by folder: every subpackage of `wavego.baselines` is one
method, its ``__init__.py`` holds ``SPEC`` and its ``model.py`` holds ``MODEL``
(`wavego.baselines.spec`).

Finding them imports only the light ``__init__.py`` files, so ``wavego train --help`` and
``RunConfig(predictor=...)`` validation never load torch; `baseline_model` imports a
method's ``model.py`` when a model is built, trained or run.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from pathlib import Path
from types import ModuleType

from wavego.baselines.spec import BaselineModel, BaselineSpec
from wavego.errors import ConfigError

PACKAGE = "wavego.baselines"


def spec_of(module: ModuleType, folder: str) -> BaselineSpec:
    """The ``SPEC`` of a method folder's module, checked against the folder's name."""
    spec = getattr(module, "SPEC", None)
    if not isinstance(spec, BaselineSpec):
        raise ConfigError(f"{PACKAGE}.{folder}.SPEC", type(spec).__name__,
                          "a method folder must define SPEC = BaselineSpec(...)")
    if spec.name != folder:
        raise ConfigError(f"{PACKAGE}.{folder}.SPEC.name", spec.name,
                          f"must equal its folder's name {folder!r}")
    return spec


@functools.cache
def baselines() -> tuple[BaselineSpec, ...]:
    """Every baseline, in the order of Table main-results (`BaselineSpec.order`)."""
    folders = [m.name for m in pkgutil.iter_modules([str(Path(__file__).parent)]) if m.ispkg]
    specs = [spec_of(importlib.import_module(f"{PACKAGE}.{f}"), f) for f in folders]
    return tuple(sorted(specs, key=lambda s: (s.order, s.name)))


def baseline_names() -> tuple[str, ...]:
    return tuple(s.name for s in baselines())


def get_baseline(name: str) -> BaselineSpec:
    for spec in baselines():
        if spec.name == name:
            return spec
    raise ConfigError("method", name, f"must be one of {baseline_names()}")


def baseline_model(name: str) -> BaselineModel:
    """The ``MODEL`` of method ``name`` (imports its ``model.py``, and with it torch)."""
    get_baseline(name)
    model = getattr(importlib.import_module(f"{PACKAGE}.{name}.model"), "MODEL", None)
    if not isinstance(model, BaselineModel):
        raise ConfigError(f"{PACKAGE}.{name}.model.MODEL", type(model).__name__,
                          "a method's model.py must define MODEL = BaselineModel(...)")
    return model
