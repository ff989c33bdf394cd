"""One observation encoding: the same simulator state reaches the model as the same tensors
whether it went through collection (shards -> dataset -> training batch) or through the
runtime's `PredictionContext` (`LearnedPredictor`'s path); c_t is the runner's."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from predictor_helpers import tiny_config

from wavego.executor.protocols import PredictionContext
from wavego.predictor.batch import NODE_ABSENT, NODE_DIM, TASK_DIM, encode_node
from wavego.predictor.collect import CollectConfig, collect
from wavego.predictor.dataset import ShardDataset
from wavego.predictor.encoding import FrameRecord, model_arrays, runtime_history
from wavego.predictor.inference import context_arrays, run_torch
from wavego.predictor.model import ModelInputs, build_model
from wavego.predictor.record import RecordConfig, record_episode
from wavego.predictor.synthetic import synthetic_observation
from wavego.predictor.taskstate import TaskStateConfig
from wavego.predictor.tensors import batch_inputs
from wavego.robot_spec import Mode
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import make_suite
from wavego.types import PROPRIO_FIELDS, NodeRef

SEED, STEPS = 11, 24
PROBE = (0, 1, 2, 3, 9, 23)  # the padded start, a full history, the last step


@pytest.fixture(scope="module", params=["route", "image"])
def both_paths(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
               ) -> tuple[dict[int, dict[str, np.ndarray]], ShardDataset]:
    """Runtime-path arrays at the probe steps, and the collected dataset of the same run."""
    record = RecordConfig(max_steps=STEPS, task=TaskStateConfig(setting=request.param))
    config = CollectConfig(split="train", episodes=1, seed=SEED, record=record)
    out = tmp_path_factory.mktemp(f"enc-{request.param}")
    collect(out, config, progress=False)
    cfg = tiny_config().model
    runtime: dict[int, dict[str, np.ndarray]] = {}

    def observe(t: int, ctx: PredictionContext) -> None:
        if t in PROBE:
            runtime[t] = context_arrays(ctx, cfg)

    spec = make_suite("train", 1, SEED)[0]
    record_episode(ImageNavEnv(), spec, 0, SEED, record, observer=observe)
    return runtime, ShardDataset(out)


def test_collection_and_runtime_give_identical_tensors(
        both_paths: tuple[dict[int, dict[str, np.ndarray]], ShardDataset]) -> None:
    runtime, data = both_paths
    assert sorted(runtime) == list(PROBE)
    batch = data.batch(np.array(PROBE))  # one episode: anchor index = step
    trained = batch_inputs(batch)
    for k, t in enumerate(PROBE):
        for name in ModelInputs._fields:
            a = getattr(trained, name)[k].numpy()
            b = runtime[t][name][0]
            assert a.dtype == b.dtype, (t, name)
            assert np.array_equal(a, b), (t, name)
    # and so the model's outputs agree bit for bit (batch 1 both: batched BLAS rounds apart)
    model = build_model(tiny_config().model, 0).eval()
    for k, t in enumerate(PROBE):
        with torch.no_grad():
            out = model(ModelInputs(*(v[k: k + 1] for v in trained)))
        one = run_torch(model, runtime[t])
        assert np.array_equal(one["act_mean"], out.act_mean.numpy()), t


def test_depth_and_lidar_are_float16_on_both_sides(
        both_paths: tuple[dict[int, dict[str, np.ndarray]], ShardDataset]) -> None:
    runtime, data = both_paths
    assert data.array("frame.depth").dtype == np.float16
    depth = runtime[PROBE[-1]]["depth"]
    assert depth.dtype == np.float32  # fed float32 ...
    assert np.array_equal(depth.astype(np.float16).astype(np.float32), depth)  # ... fp16 values


def test_route_setting_carries_the_node_image_setting_the_flag(
        both_paths: tuple[dict[int, dict[str, np.ndarray]], ShardDataset]) -> None:
    _, data = both_paths
    node = data.array("step.node")
    valid = data.array("step.displacement_valid")
    if (node[:, NODE_ABSENT] == 1).all():  # image setting: no node, no node label
        assert (node[:, :NODE_ABSENT] == 0).all() and (valid[:, 0] == 0).all()
    else:
        assert (node[:, NODE_ABSENT] == 0).all() and (valid[:, 0] == 1).all()
        assert np.abs(data.array("step.displacement")[:, :2]).max() < 3.0  # nodes are near
    assert (valid[:, 1] == 1).all()  # the goal label always exists


def test_history_padding_and_proprio_order() -> None:
    rng = np.random.default_rng(0)
    obs = [synthetic_observation(rng, 1.0 + 0.1 * k) for k in range(2)]
    h = runtime_history(obs, [(0.2, 0.0, 0.1, 0.33)])
    assert h["rgb"].shape[:2] == (1, 4)
    assert all(np.array_equal(h["rgb"][0, k], obs[0].rgb) for k in range(3))  # oldest repeats
    np.testing.assert_array_equal(h["past_actions"][0, :2, :3], 0.0)  # the rest command ...
    assert h["past_actions"][0, 0, 3] == np.float32(obs[0].proprio.body_height)  # ... holding
    np.testing.assert_allclose(h["past_actions"][0, 2], (0.2, 0.0, 0.1, 0.33), rtol=1e-6)
    rec = FrameRecord.from_observation(obs[-1])
    assert rec.proprio.tolist() == [pytest.approx(getattr(obs[-1].proprio, f))
                                    for f in PROPRIO_FIELDS]
    arrays = model_arrays({**h, "goal_rgb": obs[0].rgb[None],
                           "language": np.array([[70, 3] + [0] * 14], np.int32),
                           "has_language": np.array([True]),
                           "task_state": np.zeros((1, TASK_DIM), np.float32),
                           "node": encode_node(None)[None]}, vocab_size=64)
    assert arrays["language"][0, 0] == 1 and arrays["language"].dtype == np.int64  # UNK


def test_node_encoding_is_clipped_and_flags_absence() -> None:
    none = encode_node(None)
    assert none.shape == (NODE_DIM,) and none[NODE_ABSENT] == 1 and none.sum() == 1
    far = encode_node(NodeRef(3, 30.0, -4.0, 0.5, Mode.WHEEL, True))
    assert far[0] == 1.0 and far[1] == -1.0 and far[6] == 1.0  # clipped to NODE_RANGE
    assert np.abs(far[:7]).max() <= 1.0 and far[NODE_ABSENT] == 0
    np.testing.assert_allclose(far[2:4], np.array([30.0, -4.0]) / np.hypot(30.0, -4.0), rtol=1e-6)
    assert far[-2] == 1.0  # last


def test_old_collections_read_as_no_node() -> None:
    from wavego.predictor.shards import OPTIONAL, fill_optional

    filled = fill_optional({"step.exec_action": np.zeros((3, 4), np.float32)})
    assert set(OPTIONAL) <= set(filled) and (filled["step.node"][:, NODE_ABSENT] == 1).all()
