"""The route setting for a goal-image planner: plan toward the next route node's image.

Route memory gives the main predictor and the action-proposing baselines the next node as a
vector in c_t (`predictor.batch.encode_node`: its body-frame offset, bearing, mode). A
planner that only compares latents with a goal image (NWM + CEM) cannot read a vector; what a
topological map gives it instead — as ViNT/NoMaD deployments do — is the node's *image* as the
subgoal. `RouteSubgoalPredictor` hands the inner predictor, per call, the image the teach run
recorded at ``context.task_state.next_node.index`` as its goal image; with no next node (the
image-goal setting, or a node index outside the route) the episode's goal image stays. The
route's last node is the goal, so the final subgoal is the goal view itself.

Everything else of the context is untouched; the wrapper adds no state of its own but the
route's images (read-only), so a fresh one per episode is cheap.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from wavego.errors import ShapeError
from wavego.executor.protocols import PredictionContext, Predictor
from wavego.types import U8, Prediction


class RouteSubgoalPredictor:
    """``inner`` planning toward the route memory's next node image (module docstring)."""

    def __init__(self, inner: Predictor, images: U8) -> None:
        images = np.asarray(images)
        if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
            raise ShapeError("route images", images.shape, "must be (N, H, W, 3) uint8")
        self.inner = inner
        self.images = images
        self.subgoal_calls = 0  # calls that planned toward a node image

    def subgoal(self, context: PredictionContext) -> U8:
        """The goal image the inner predictor gets for ``context``."""
        node = context.task_state.next_node
        if node is None or node.index >= len(self.images):
            return context.goal_image
        image: U8 = self.images[node.index]
        if image.shape != context.goal_image.shape:
            raise ShapeError("route node image", image.shape,
                             f"must match the goal image {context.goal_image.shape}")
        return image

    def predict(self, context: PredictionContext) -> Prediction | Mapping[str, object]:
        goal = self.subgoal(context)
        if goal is context.goal_image:
            return self.inner.predict(context)
        self.subgoal_calls += 1
        return self.inner.predict(dataclasses.replace(context, goal_image=goal))
