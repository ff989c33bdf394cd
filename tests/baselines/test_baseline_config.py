"""Baseline configs: the shipped files match the main model's data split and its whole training
budget (every stage of scripts/train_predictor.sh); bad fields are refused."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest
from baseline_helpers import ROOT, tiny

from wavego.baselines import BaselineConfig, CEMConfig, baseline_names
from wavego.errors import ConfigError
from wavego.predictor.config import TrainConfig


@pytest.mark.parametrize("method", baseline_names())
def test_shipped_config_has_the_main_models_data_split_and_budget(method: str) -> None:
    cfg = BaselineConfig.load(ROOT / "configs" / f"{method}.json")
    main = TrainConfig.load(ROOT / "configs" / "predictor_route.json")  # the shipped chain's
    assert cfg.method == method
    t = cfg.train
    # the budget is the whole chain that builds the shipped predictor, stage by stage
    chain = re.findall(r"--config (configs/\S+\.json)",
                       (ROOT / "scripts" / "train_predictor.sh").read_text())
    assert len(chain) == 2  # the expert-data model, the DAgger fine-tune
    stages = [TrainConfig.load(ROOT / c) for c in chain]
    assert t.steps == sum(s.steps for s in stages) == 7500
    assert {s.batch_size for s in stages} == {t.batch_size}
    assert (t.batch_size, t.seed) == (main.batch_size, main.seed)
    assert (t.val_fraction, t.lr, t.warmup_steps) == (main.val_fraction, main.lr,
                                                       main.warmup_steps)
    # the same encoders' shape and inputs (the route's next node included), but not the main
    # model's own auxiliary head (target displacement: a part of eq:loss the baselines lack);
    # NWM + CEM's world model reads no node (its CEM cost is toward the goal image's latent)
    same = dataclasses.replace(main.model, displacement_head=False,
                               node_input=method != "nwm_cem")
    assert t.model == same


def test_round_trip_and_step_override() -> None:
    cfg = tiny("nwm_cem")
    assert BaselineConfig.from_json(cfg.to_json()) == cfg
    short = cfg.with_steps(3)
    assert short.train.steps == 3 and short.train.warmup_steps <= 2 and short.cem == cfg.cem


def test_a_weight_on_a_term_the_method_lacks_is_refused() -> None:
    raw = json.loads(tiny("action_only").to_json())
    raw["loss"]["future"] = 1.0
    with pytest.raises(ConfigError, match=r"loss\.future"):
        BaselineConfig.from_dict(raw)


@pytest.mark.parametrize(("field", "value"), [("method", "dreamer"), ("cem.elites", 16),
                                              ("cem.population", 1), ("cem.min_std", 0.9),
                                              ("cem.bogus", 1)])
def test_bad_fields_are_named(field: str, value: object) -> None:
    raw = json.loads(tiny("nwm_cem").to_json())
    if field.startswith("cem."):
        raw["cem"][field[4:]] = value
    else:
        raw[field] = value
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        BaselineConfig.from_dict(raw)


def test_cem_defaults_are_valid() -> None:
    c = CEMConfig()
    assert c.elites < c.population and c.min_std <= c.init_std
