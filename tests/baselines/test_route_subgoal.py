"""NWM + CEM in the route setting plans toward the next route node's image (baselines.subgoal)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wavego.assembly import RunConfig, Setting, make_predictor
from wavego.baselines.subgoal import RouteSubgoalPredictor
from wavego.errors import ShapeError
from wavego.executor.protocols import PredictionContext
from wavego.reasoner import initial_task_state
from wavego.robot_spec import Mode
from wavego.sim.episodes import make_suite
from wavego.teach.cache import RouteCache
from wavego.types import NodeRef, Observation, Proprio


class Recorder:
    """Keeps the goal image of every call; answers nothing useful."""

    def __init__(self) -> None:
        self.goals: list[np.ndarray] = []

    def predict(self, context: PredictionContext) -> dict[str, Any]:
        self.goals.append(context.goal_image)
        return {}


def context(node: NodeRef | None) -> PredictionContext:
    prop = Proprio(vx=0.0, vy=0.0, wz=0.0, body_height=0.27, roll=0.0, pitch=0.0,
                   mode=Mode.WALK, transition_active=False, transition_target=None, stamp=0.0)
    obs = Observation(t=0.0, rgb=np.zeros((6, 8, 3), np.uint8),
                      depth=np.full((6, 8), 9.0, np.float32), rgbd_stamp=0.0,
                      lidar=np.full(360, 8.0, np.float32), lidar_stamp=0.0,
                      lidar_max_range=8.0, proprio=prop)
    return PredictionContext(obs, np.full((6, 8, 3), 7, np.uint8), None,
                             initial_task_state(None, node), Mode.WALK)


def node(index: int) -> NodeRef:
    return NodeRef(index=index, dx=1.0, dy=0.0, dyaw=0.0, mode=Mode.WALK, last=False)


def chain(p: object) -> list[object]:
    """A predictor and every predictor it wraps (``inner``), outermost first."""
    out = []
    while p is not None:
        out.append(p)
        p = getattr(p, "inner", None)
    return out


IMAGES = np.stack([np.full((6, 8, 3), 10 * (i + 1), np.uint8) for i in range(3)])


def test_the_next_node_image_is_the_goal() -> None:
    inner = Recorder()
    p = RouteSubgoalPredictor(inner, IMAGES)
    ctx = context(node(1))
    p.predict(ctx)
    assert inner.goals[-1] is IMAGES[1] or np.array_equal(inner.goals[-1], IMAGES[1])
    assert p.subgoal_calls == 1
    # the rest of the context is the same object (nothing else rewritten)
    p.predict(context(node(2)))
    assert np.array_equal(inner.goals[-1], IMAGES[2])


def test_no_node_or_an_index_off_the_route_keeps_the_goal_image() -> None:
    inner = Recorder()
    p = RouteSubgoalPredictor(inner, IMAGES)
    for n in (None, node(3)):
        ctx = context(n)
        p.predict(ctx)
        assert inner.goals[-1] is ctx.goal_image
    assert p.subgoal_calls == 0


def test_bad_route_images_are_refused() -> None:
    with pytest.raises(ShapeError, match="route images"):
        RouteSubgoalPredictor(Recorder(), IMAGES[0])
    p = RouteSubgoalPredictor(Recorder(), np.zeros((2, 4, 4, 3), np.uint8))
    with pytest.raises(ShapeError, match="route node image"):
        p.predict(context(node(0)))


@pytest.mark.parametrize("setting", list(Setting))
def test_assembly_wraps_nwm_in_the_route_setting_only(setting: Setting,
                                                      tiny_ckpts: dict[str, Path],
                                                      tmp_path: Path) -> None:
    episode = dataclasses.replace(make_suite("id", 1, 0)[0], timeout_s=2.0)
    config = RunConfig(predictor="nwm_cem", selector="fixed8", goal_head=None,
                       checkpoint=str(tiny_ckpts["nwm_cem"]), setting=setting,
                       route_cache=str(tmp_path / "routes"))
    wrapped = [q for q in chain(make_predictor(config, None, episode))  # type: ignore[arg-type]
               if isinstance(q, RouteSubgoalPredictor)]
    assert len(wrapped) == (1 if setting is Setting.ROUTE else 0)
    if wrapped:  # the teach run's images, the goal image last
        route = RouteCache(config.route_cache).get(episode)
        assert np.array_equal(wrapped[0].images, route.rgb)
    for other in ("action_only", "futurenav"):  # they read the node vector, not an image
        cfg = dataclasses.replace(config, predictor=other, checkpoint=str(tiny_ckpts[other]))
        assert not any(isinstance(q, RouteSubgoalPredictor)
                       for q in chain(make_predictor(cfg, None, episode)))  # type: ignore[arg-type]
