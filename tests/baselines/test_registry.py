"""The baseline registry: one folder per method, found by convention, read by every consumer.

A conformance test over every registered method (dm_control style): its registration is
light, names its folder, and its ``model.py`` builds a model whose predictor and loss run.
"""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import pytest

from wavego.assembly import MAIN_METHODS, METHODS, PREDICTORS
from wavego.baselines import BaselineModel, BaselineSpec, baseline_model, baseline_names, baselines
from wavego.baselines.registry import spec_of
from wavego.errors import ConfigError


def test_the_papers_baselines_are_registered_in_its_order() -> None:
    """(A new method may join anywhere: only the paper's three are pinned.)"""
    paper = ["action_only", "nwm_cem", "futurenav"]
    assert [n for n in baseline_names() if n in paper] == paper
    assert len({s.order for s in baselines()}) == len(baselines())


def test_every_consumer_reads_the_registry() -> None:
    names = baseline_names()
    assert ("reference", "learned", *names) == PREDICTORS
    assert MAIN_METHODS[: len(names)] == names
    for spec in baselines():
        row = METHODS[spec.name]
        assert (row.label, row.predictor, row.selector, row.interruption) == (
            spec.label, spec.name, "fixed8", True)


@pytest.mark.parametrize("name", baseline_names())
def test_each_folder_has_a_model(name: str) -> None:
    assert isinstance(baseline_model(name), BaselineModel)


def test_registration_needs_no_torch() -> None:
    code = ("import sys; from wavego.assembly.config import PREDICTORS; "
            "from wavego.baselines import baseline_names; baseline_names(); "
            "assert 'torch' not in sys.modules, 'torch'")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr


def test_a_folder_without_spec_or_with_another_name_is_refused() -> None:
    with pytest.raises(ConfigError, match="must define SPEC"):
        spec_of(SimpleNamespace(), "mine")  # type: ignore[arg-type]
    spec = BaselineSpec(name="other", label="x", order=9, terms=frozenset({"action"}))
    with pytest.raises(ConfigError, match="must equal its folder"):
        spec_of(SimpleNamespace(SPEC=spec), "mine")  # type: ignore[arg-type]


def test_a_spec_with_an_unknown_loss_term_is_refused() -> None:
    with pytest.raises(ConfigError, match="terms"):
        BaselineSpec(name="mine", label="x", order=9, terms=frozenset({"acton"}))
