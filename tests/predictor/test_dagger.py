"""On-policy (DAgger) collection: the learner executes, the expert labels; several folders
make one dataset; fine-tuning starts from a checkpoint's weights."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from predictor_helpers import tiny_config

from wavego.errors import ConfigError
from wavego.predictor.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from wavego.predictor.collect import CollectConfig, collect
from wavego.predictor.dagger import PolicyConfig
from wavego.predictor.dataset import ShardDataset
from wavego.predictor.model import build_model
from wavego.predictor.record import RecordConfig, record_episode
from wavego.predictor.synthetic import SyntheticDataset
from wavego.predictor.train import fresh_state, init_from, train
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import make_suite
from wavego.sim.noise import PERTURB_POLICY, NoiseConfig

SPEC = make_suite("train", 1, 3)[0]


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = tiny_config()
    return save_checkpoint(tmp_path_factory.mktemp("ck") / "p", build_model(cfg.model, 0), cfg)


def _record(policy: PolicyConfig | None, steps: int = 30) -> dict[str, np.ndarray]:
    rec = record_episode(ImageNavEnv(), SPEC, 0, 5, RecordConfig(max_steps=steps,
                                                                 policy=policy))
    return rec.steps


def test_learner_executes_and_expert_labels(ckpt: Path) -> None:
    st = _record(PolicyConfig(str(ckpt), expert_share=0.0))
    mine = st["perturb"] == PERTURB_POLICY
    assert mine.sum() >= 10  # the learner drove (the expert keeps switch points only)
    gap = np.abs(st["exec_action"][mine, :3] - st["label_action"][mine, :3]).max(axis=1)
    assert (gap > 1e-3).mean() > 0.5  # an untrained learner does not do what the expert says
    assert np.isfinite(st["label_action"]).all() and np.isfinite(st["exec_action"]).all()


def test_expert_share_one_is_the_expert_recording(ckpt: Path) -> None:
    plain = _record(None)
    on = _record(PolicyConfig(str(ckpt), expert_share=1.0))
    assert (on["perturb"] != PERTURB_POLICY).all()
    for key in ("exec_action", "label_action", "task_state"):
        np.testing.assert_array_equal(plain[key], on[key])


def test_policy_config_is_validated_and_enters_the_digest(ckpt: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="expert_share"):
        PolicyConfig(str(ckpt), expert_share=1.5)
    with pytest.raises(ConfigError, match="chunk"):
        PolicyConfig(str(ckpt), chunk=0)
    with pytest.raises(ConfigError, match="checkpoint"):
        PolicyConfig(str(tmp_path / "none")).to_dict()
    plain = CollectConfig(episodes=1, record=RecordConfig(max_steps=5))
    assert "policy" not in plain.to_dict()["record"]  # old collections keep their digest
    on = CollectConfig(episodes=1, record=RecordConfig(max_steps=5,
                                                       policy=PolicyConfig(str(ckpt))))
    assert on.digest() != plain.digest()


def test_several_folders_make_one_dataset(tmp_path: Path) -> None:
    record = RecordConfig(noise=NoiseConfig(scale=0.0), max_steps=12)
    a = collect(tmp_path / "a", CollectConfig(episodes=1, seed=1, record=record),
                progress=False)
    b = collect(tmp_path / "b", CollectConfig(episodes=2, seed=2, record=record),
                progress=False)
    both = ShardDataset([tmp_path / "a", tmp_path / "b"])
    assert len(both) == a.steps + b.steps and both.n_episodes == 3
    batch = both.batch(np.array([0, len(both) - 1]))
    assert batch.rgb.shape[0] == 2
    with pytest.raises(ConfigError, match="data"):
        ShardDataset([])


def test_fine_tuning_starts_from_the_checkpoint(ckpt: Path, tmp_path: Path) -> None:
    cfg = replace(tiny_config(), seed=99)  # a fresh model of another seed ...
    st = fresh_state(cfg)
    src = load_checkpoint(ckpt).model.state_dict()
    assert any(not torch.equal(src[k], v) for k, v in st.model.state_dict().items())
    init_from(st, ckpt, cfg)  # ... holds the checkpoint's weights afterwards
    assert all(torch.equal(src[k], v) for k, v in st.model.state_dict().items())
    res = train(cfg, SyntheticDataset(8, seed=0), None, tmp_path / "ft", progress=False,
                init=ckpt, stop_after=2)
    assert res.step == 2
    bigger = replace(cfg.model, d_model=48)
    other = save_checkpoint(tmp_path / "other", build_model(bigger, 0),
                            replace(cfg, model=bigger))
    with pytest.raises(CheckpointError, match="model config"):
        init_from(fresh_state(cfg), other, cfg)
