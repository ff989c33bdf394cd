"""The chat messages sent to a served vision-language model for one task-state update.

The request carries what eq:semantic-state conditions on: the goal image, selected
observations (the current RGB frame and, optionally, a few earlier ones), optional language,
the previous task state and the robot's capabilities (modes, their nominal body heights, the
transition graph, the episode's terminal-mode requirement). The model is asked for c_t only,
never for velocities. In the route setting the facts also carry the route tracker's answer
(next node, route progress) and the model must copy the next node into c_t; without a route
the request is the image-goal one, byte for byte.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from wavego.executor.protocols import ReasonerContext
from wavego.reasoner._png import fit_image, png_data_url
from wavego.reasoner._schema import task_state_schema
from wavego.reasoner.builtin import BuiltinReasonerConfig
from wavego.robot_spec import MODES, RobotSpec
from wavego.route.tracker import RouteFix
from wavego.types import U8, Subgoal

SYSTEM_PROMPT = """You are the semantic task reasoner of a wheel-legged robot that navigates \
to the place shown in a goal image. You never output motion commands. From the goal image, \
the robot's current view and the facts given, estimate the task state and answer with exactly \
one JSON object and nothing else, with these fields:
- "progress": goal progress in [0, 1];
- "evidence": accumulated evidence that the goal is in view, a number >= 0 (it grows while the \
view matches the goal and decays otherwise);
- "subgoal": the next subgoal, one of {vocab};
- "confidence": your confidence in [0, 1] that the current view shows the goal region;
- "dependencies": the task chain, copied unchanged from "task_chain".
Rules: the subgoal moves along the task chain at most one place per answer and never back to \
a completed subgoal, except "approach" -> "explore" when the goal is lost from view. "stop" \
once the view matches the goal; "lower_posture" only when the episode asks for a terminal \
mode and the robot has stopped; "done" once every earlier subgoal is satisfied.
JSON Schema of the answer: {schema}"""


ROUTE_RULES = f"""
Route memory: the robot follows a route recorded on an earlier traversal; "route" in the \
facts gives its next node (index, pose relative to the robot: dx forward and dy left in \
metres, dyaw in radians; the mode the route needs from that node on; whether it is the \
goal) and the route progress. Copy "route.next_node" unchanged into the field \
"next_node" and use "route.progress" as "progress". The goal can only be reached at the \
last node: keep "explore" while "route.next_node.last" is false, "approach" once it is \
true, and "stop" only when the current view matches the goal image at the last node. When \
"route.goal_registered" is true the goal's position has been measured (LiDAR matched to the \
goal view): then "stop" exactly when "route.goal_distance_m" is at most \
{BuiltinReasonerConfig().registered_radius}."""


def system_prompt(route: bool = False) -> str:
    vocab = ", ".join(f'"{s.value}"' for s in Subgoal)
    schema = json.dumps(task_state_schema(route), separators=(",", ":"))
    text = SYSTEM_PROMPT.format(vocab=vocab, schema=schema)
    if route:
        text = text.replace('- "dependencies": the task chain, copied unchanged from '
                            '"task_chain".',
                            '- "dependencies": the task chain, copied unchanged from '
                            '"task_chain";\n- "next_node": the route\'s next node, copied '
                            'unchanged from "route.next_node".') + ROUTE_RULES
    return text


def route_facts(fix: RouteFix) -> dict[str, Any]:
    """The route tracker's answer as the model reads it (numbers to the millimetre)."""
    node = fix.node_ref().to_dict()
    for key in ("dx", "dy", "dyaw"):
        node[key] = round(node[key], 3)
    return {"next_node": node, "progress": round(fix.progress, 3),
            "distance_to_next_node_m": round(fix.distance, 3),
            "goal_registered": fix.registered,
            "goal_distance_m": round(fix.goal_distance, 3) if fix.registered else None}


def capabilities(robot: RobotSpec, ctx: ReasonerContext) -> dict[str, Any]:
    """The robot capabilities the model may rely on."""
    return {
        "modes": [m.value for m in MODES],
        "current_mode": ctx.observation.mode.value,
        "nominal_body_height_m": {m.value: robot.limits[m].nominal_height for m in MODES},
        "transitions": [[t.src.value, t.dst.value] for t in robot.transitions],
        "terminal_mode": ctx.terminal_mode.value if ctx.terminal_mode is not None else None,
    }


def facts(robot: RobotSpec, ctx: ReasonerContext, chain: Sequence[Subgoal],
          route: RouteFix | None = None) -> dict[str, Any]:
    """Everything besides the images, as one JSON-ready mapping."""
    obs = ctx.observation
    p = obs.proprio
    out = {
        "time_s": round(obs.t, 3),
        "language": ctx.language,
        "previous_task_state": ctx.previous.to_dict(),
        "task_chain": [s.value for s in chain],
        "capabilities": capabilities(robot, ctx),
        "robot_state": {
            "planar_speed_mps": round(p.planar_speed, 3),
            "yaw_rate_radps": round(p.wz, 3),
            "body_height_m": round(p.body_height, 3),
            "transition_active": p.transition_active,
            "nearest_obstacle_m": round(float(obs.lidar.min()), 3),
        },
    }
    if route is not None:
        out["route"] = route_facts(route)
    return out


def _image(img: U8, min_side: int, max_side: int) -> dict[str, Any]:
    url = png_data_url(fit_image(img, min_side, max_side))
    return {"type": "image_url", "image_url": {"url": url}}


def messages(robot: RobotSpec, ctx: ReasonerContext, chain: Sequence[Subgoal],
             earlier: Sequence[U8], *, min_side: int, max_side: int,
             route: RouteFix | None = None) -> list[dict[str, Any]]:
    """The ``messages`` of one chat-completion request (``route``: the route setting)."""
    content: list[dict[str, Any]] = [
        {"type": "text", "text": "Facts: " + json.dumps(facts(robot, ctx, chain, route))},
        {"type": "text", "text": "Goal image:"},
        _image(ctx.goal_image, min_side, max_side),
    ]
    for i, frame in enumerate(earlier):
        content.append({"type": "text", "text": f"Earlier view {i + 1} of {len(earlier)}:"})
        content.append(_image(frame, min_side, max_side))
    content.append({"type": "text", "text": "Current view:"})
    content.append(_image(ctx.observation.rgb, min_side, max_side))
    content.append({"type": "text", "text": "Answer with the JSON task state only."})
    return [{"role": "system", "content": system_prompt(route is not None)},
            {"role": "user", "content": content}]
