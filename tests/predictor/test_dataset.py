"""The reader: Batch shapes and values, padding and validity, stratified sampling, scene splits,
hash verification."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from wavego.predictor.batch import ACTION_DIM, HISTORY, LANG_LEN, TASK_DIM, Batch
from wavego.predictor.collect import CollectConfig, collect
from wavego.predictor.dataset import ShardDataset
from wavego.predictor.language import LanguageConfig, detokenize
from wavego.predictor.record import RecordConfig
from wavego.predictor.shards import ShardError, read_index
from wavego.predictor.tags import TAGS, StratConfig, Tag
from wavego.sim.noise import NoiseConfig
from wavego.types import HORIZON

CFG = CollectConfig(split="train", episodes=4, seed=3, episodes_per_shard=2,
                    record=RecordConfig(noise=NoiseConfig(premature_prob=1.0,
                                                          premature_window=(5, 12)),
                                        language=LanguageConfig(share=0.5), max_steps=45))


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("data")
    collect(out, CFG, progress=False)
    return out


@pytest.fixture(scope="module")
def ds(folder: Path) -> ShardDataset:
    return ShardDataset(folder)


def test_samples_have_the_batch_shapes_and_finite_values(ds: ShardDataset) -> None:
    b = ds.sample(np.random.default_rng(0), 16)
    t = HISTORY + 1
    assert b.rgb.shape == (16, t, 64, 64, 3) and b.rgb.dtype == np.uint8
    assert b.depth.dtype == np.float16 and b.lidar.dtype == np.float16
    assert b.past_actions.shape == (16, HISTORY, ACTION_DIM)
    assert b.target_action.shape == (16, HORIZON, ACTION_DIM)
    assert b.future_rgb.shape == (16, HORIZON, 64, 64, 3)
    assert b.task_state.shape == (16, TASK_DIM) and b.language.shape == (16, LANG_LEN)
    for f in fields(Batch):
        arr = getattr(b, f.name)
        if arr.dtype.kind == "f":
            assert np.isfinite(arr.astype(np.float64)).all(), f.name
    assert b.language.dtype == np.int32 and b.mode_hist.dtype == np.int64
    assert b.has_language.dtype == bool and b.valid.dtype == bool


def test_history_padding_and_validity_at_the_episode_edges(ds: ShardDataset) -> None:
    n0 = int((ds.anchor_episode == ds.episodes[0]).sum())
    b = ds.batch(np.array([0, n0 - 1, 2]))  # first, last and third step of episode 0
    assert all(np.array_equal(b.rgb[0, k], b.rgb[0, -1]) for k in range(HISTORY))
    assert np.all(b.past_actions[0, :, :3] == 0.0)
    assert b.valid[0].all() and b.valid[1, 0] and not b.valid[1, 1:].any()
    exec_a = ds.array("step.exec_action")
    assert np.array_equal(b.past_actions[2, -2:], exec_a[:2])  # executed, not labels
    labels = ds.array("step.label_action")
    assert np.array_equal(b.target_action[2], labels[2:2 + HORIZON])
    assert np.array_equal(b.target_mode[2], ds.array("step.label_mode")[2:2 + HORIZON])
    assert np.array_equal(b.future_rgb[2, 0], ds.array("frame.rgb")[3])  # o_{t+1}
    assert np.array_equal(b.task_state[2], ds.array("step.task_state")[2])


def test_language_is_optional_and_decodes(ds: ShardDataset) -> None:
    has = ds.array("episode.has_language").astype(bool)
    lang = ds.array("episode.language")
    assert (lang[~has] == 0).all()
    for ids in lang[has]:
        text = detokenize(ids)
        assert "panel" in text and "<unk>" not in text


def test_stratification_raises_the_share_of_tagged_anchors(ds: ShardDataset) -> None:
    present = [t for t in TAGS if ds.tag_share(t, weighted=False) > 0]
    assert Tag.MODE in present and Tag.FAILURE in present
    for t in present:
        if ds.tag_share(t, weighted=False) < 0.9:
            assert ds.tag_share(t, weighted=True) > ds.tag_share(t, weighted=False), t
    drawn = ds.sample_anchors(np.random.default_rng(1), 20000)
    assert (ds.anchor_tags[drawn] > 0).mean() > float((ds.anchor_tags > 0).mean()) + 0.02
    flat = ShardDataset(ds.folder, StratConfig(factors={}))
    assert np.all(flat.anchor_weight == 1.0)


def test_sampling_is_deterministic_under_a_generator(ds: ShardDataset) -> None:
    a = ds.sample(np.random.default_rng(5), 8)
    b = ds.sample(np.random.default_rng(5), 8)
    assert all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in fields(Batch))


def test_split_by_scene_is_disjoint_and_complete(ds: ShardDataset) -> None:
    train, val = ds.split_by_scene(0.25, seed=0)
    assert set(train.scene_seeds).isdisjoint(set(val.scene_seeds))
    assert len(train) + len(val) == len(ds) and len(val) > 0
    vb = next(val.iter_batches(8))
    assert set(vb.episode) <= set(val.episode_index)


def test_iteration_visits_every_anchor_once(ds: ShardDataset) -> None:
    seen = [(int(e), int(s)) for b in ds.iter_batches(37, np.random.default_rng(0))
            for e, s in zip(b.episode, b.step, strict=True)]
    assert len(seen) == len(ds) == len(set(seen))
    assert sum(len(b) for b in ds.iter_batches(37, drop_last=True)) == len(ds) // 37 * 37


def test_a_tampered_shard_is_refused(folder: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    copy.mkdir()
    for p in folder.iterdir():
        (copy / p.name).write_bytes(p.read_bytes())
    victim = read_index(copy)[1][1].file
    data = bytearray((copy / victim).read_bytes())
    data[len(data) // 2] ^= 0x01
    (copy / victim).write_bytes(bytes(data))
    with pytest.raises(ShardError, match=victim):
        ShardDataset(copy)


def test_homing_marks_the_last_node_while_the_goal_is_still_away() -> None:
    from wavego.predictor.batch import DISP_DIM, NODE_DIM, NODE_LAST
    from wavego.predictor.tags import homing_bits

    node = np.zeros((4, NODE_DIM), np.float32)
    node[[0, 1, 3], NODE_LAST] = 1.0  # rows 0, 1, 3: the next node is the goal
    disp = np.zeros((4, DISP_DIM), np.float32)
    disp[:, 2:] = [[0.6, 0.0], [0.1, 0.1], [2.0, 0.0], [0.3, 0.3]]
    valid = np.ones((4, 2), np.uint8)
    valid[3, 1] = 0  # no goal label: never tagged
    bits = homing_bits(node, disp, valid, homing_min=0.25)
    assert bits.tolist() == [int(Tag.HOMING), 0, 0, 0]
    assert homing_bits(node, disp, valid, homing_min=0.7).tolist() == [0, 0, 0, 0]


def test_homing_is_a_state_not_an_onset_and_is_weighted(ds: ShardDataset) -> None:
    from wavego.predictor.tags import ONSET_TAGS, tag_weights

    assert Tag.HOMING not in ONSET_TAGS and Tag.HOMING in TAGS
    windows = np.array([int(Tag.HOMING), 0, int(Tag.HOMING | Tag.FAILURE)], np.uint8)
    w = tag_weights(windows, StratConfig(factors={"homing": 6.0, "failure": 9.0}))
    assert w.tolist() == [6.0, 1.0, 9.0]
    with pytest.raises(Exception, match="homing_min"):
        StratConfig(homing_min=float("nan"))
