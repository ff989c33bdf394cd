"""The task-state answer schema, its chat-completion envelope, and the progression rule.

Three layers of checks, each returning the first problem as a `MalformedTaskState` that names
the field and quotes the value:

1. the envelope (`read_completion`): a ``choices[0].message`` with string content, no refusal,
   ``finish_reason`` "stop" (or absent); "length" means the answer was truncated;
2. the answer (`wavego.types.parse_task_state` on the strictly parsed JSON): exactly the five
   fields, numbers (not strings or bools), p and κ in [0, 1], s >= 0, u and every entry of b in
   the `Subgoal` vocabulary, b without repeats, u in b;
3. progression against the previous validated state (`check_progression`):
   - b is the task's chain and may not be rewritten: it must equal the previous b (or, when the
     previous b is empty, the chain of the episode's terminal-mode requirement);
   - u never goes back to a subgoal that b already counts as completed, with one exception the
     built-in reasoner shares: approach → explore, the goal was lost from view (configurable);
   - u advances at most ``max_advance`` places along b per update (default 1), so a single
     answer cannot declare a dependency done that was never the current subgoal;
4. in the route setting (`task_state_schema(route=True)`), the answer's ``next_node`` must
   name the node the route tracker gave (`adopt_next_node`); the tracker's exact values then
   replace the copy (a model echoes numbers rounded, and odometry is not its to estimate).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from wavego.errors import MalformedTaskState
from wavego.reasoner._http import strict_json
from wavego.robot_spec import MODES
from wavego.types import NodeRef, Subgoal, TaskState, parse_task_state

FIELDS = ("progress", "evidence", "subgoal", "confidence", "dependencies")
NODE_FIELDS = ("index", "dx", "dy", "dyaw", "mode", "last")


def next_node_schema() -> dict[str, Any]:
    """The JSON Schema of c_t's next node (`wavego.types.NodeRef`)."""
    return {
        "type": "object",
        "properties": {
            "index": {"type": "integer", "minimum": 0},
            "dx": {"type": "number"},
            "dy": {"type": "number"},
            "dyaw": {"type": "number"},
            "mode": {"type": "string", "enum": [m.value for m in MODES]},
            "last": {"type": "boolean"},
        },
        "required": list(NODE_FIELDS),
        "additionalProperties": False,
    }


def task_state_schema(route: bool = False) -> dict[str, Any]:
    """The JSON Schema of c_t = (p, s, u, κ, b) sent as the constrained-output format; with
    ``route`` also the next node, required and nullable (strict structured-output modes
    require every property; without ``route`` the schema is the image-goal one unchanged)."""
    schema = _base_schema()
    if route:
        schema["properties"]["next_node"] = {"anyOf": [next_node_schema(), {"type": "null"}]}
        schema["required"] = [*FIELDS, "next_node"]
    return schema


def _base_schema() -> dict[str, Any]:
    vocab = [s.value for s in Subgoal]
    return {
        "type": "object",
        "properties": {
            "progress": {"type": "number", "minimum": 0, "maximum": 1},
            "evidence": {"type": "number", "minimum": 0},
            "subgoal": {"type": "string", "enum": vocab},
            "confidence": {"type": "number", "minimum": 0, "maximum": 1},
            "dependencies": {"type": "array", "items": {"type": "string", "enum": vocab},
                             "uniqueItems": True},
        },
        "required": list(FIELDS),
        "additionalProperties": False,
    }


def response_format(kind: str, route: bool = False) -> dict[str, Any] | None:
    """The ``response_format`` request field for ``kind`` (json_schema, json_object, none)."""
    if kind == "json_schema":
        return {"type": "json_schema",
                "json_schema": {"name": "task_state", "schema": task_state_schema(route),
                                "strict": True}}
    if kind == "json_object":
        return {"type": "json_object"}
    return None


class AnswerError(MalformedTaskState):
    """The server answered, but not with a usable task state; ``kind`` says how."""

    def __init__(self, kind: str, field: str, value: Any, reason: str) -> None:
        self.kind = kind  # malformed | truncated | refused | schema | dependency
        super().__init__(field, value, reason)


@dataclass(frozen=True)
class Completion:
    """What a chat-completion body carries for us."""

    content: str
    finish_reason: str | None
    tokens: int | None  # usage.total_tokens (or prompt + completion) when reported


def usage_tokens(doc: Any) -> int | None:
    """Tokens a chat-completion body reports as used, or None when it does not say."""
    usage = doc.get("usage") if isinstance(doc, dict) else None
    if not isinstance(usage, dict):
        return None
    total = usage.get("total_tokens")
    if isinstance(total, int) and not isinstance(total, bool) and total >= 0:
        return total
    parts = [usage.get("prompt_tokens"), usage.get("completion_tokens")]
    if all(isinstance(p, int) and not isinstance(p, bool) and p >= 0 for p in parts):
        return int(sum(p for p in parts if isinstance(p, int)))
    return None


def _message(doc: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    if not isinstance(doc, dict):
        raise AnswerError("malformed", "response", type(doc).__name__, "must be a JSON object")
    choices = doc.get("choices")
    if not isinstance(choices, list) or not choices:
        raise AnswerError("malformed", "choices", choices, "must be a non-empty list")
    choice = choices[0]
    if not isinstance(choice, dict) or not isinstance(choice.get("message"), dict):
        raise AnswerError("malformed", "choices[0].message", choice, "must be an object")
    return choice, choice["message"]


def read_completion(doc: Any) -> Completion:
    """Check the envelope of a chat-completion body; raises `AnswerError`."""
    choice, message = _message(doc)
    tokens = usage_tokens(doc)
    refusal = message.get("refusal")
    if refusal not in (None, ""):
        raise AnswerError("refused", "message.refusal", refusal, "the model refused to answer")
    finish = choice.get("finish_reason")
    if finish == "length":
        raise AnswerError("truncated", "finish_reason", finish,
                          "the answer was cut at max_tokens (raise max_tokens)")
    if finish == "content_filter":
        raise AnswerError("refused", "finish_reason", finish, "the server filtered the answer")
    if finish not in (None, "stop"):
        raise AnswerError("malformed", "finish_reason", finish, "must be 'stop'")
    content = message.get("content")
    if not isinstance(content, str):
        raise AnswerError("malformed", "message.content", content, "must be a string")
    return Completion(content, finish, tokens)


def parse_answer(content: str) -> TaskState:
    """The task state in ``content`` (one JSON object, nothing around it, no NaN, no
    duplicate keys); raises `AnswerError`."""
    try:
        raw = strict_json(content.strip())
    except ValueError as err:
        raise AnswerError("malformed", "message.content", content,
                          f"is not one JSON object ({err})") from None
    parsed = parse_task_state(raw)
    if isinstance(parsed, MalformedTaskState):
        raise AnswerError("schema", parsed.field, parsed.value, parsed.reason)
    return parsed


def check_progression(previous: TaskState, new: TaskState, chain: tuple[Subgoal, ...], *,
                      max_advance: int, allow_goal_lost: bool) -> None:
    """Raise `AnswerError` (kind "dependency") when ``new`` does not follow ``previous``."""
    expected = previous.dependencies or chain
    if new.dependencies != expected:
        raise AnswerError("dependency", "dependencies", [d.value for d in new.dependencies],
                          f"must equal the task chain {[d.value for d in expected]}")
    i_prev = expected.index(previous.subgoal) if previous.subgoal in expected else 0
    i_new = expected.index(new.subgoal)
    if i_new < i_prev:
        lost = previous.subgoal is Subgoal.APPROACH and new.subgoal is Subgoal.EXPLORE
        if not (allow_goal_lost and lost):
            raise AnswerError("dependency", "subgoal", new.subgoal.value,
                              f"goes back from {previous.subgoal.value!r} to a completed subgoal")
    if i_new - i_prev > max_advance:
        raise AnswerError("dependency", "subgoal", new.subgoal.value,
                          f"skips {i_new - i_prev - 1} subgoal(s) after "
                          f"{previous.subgoal.value!r} (at most {max_advance} step per update)")


def adopt_next_node(new: TaskState, given: NodeRef) -> TaskState:
    """``new`` with the route tracker's node, when the answer names that node; raises
    `AnswerError` (kind "dependency") when it names none or another one."""
    got = new.next_node
    if got is None or got.index != given.index:
        raise AnswerError("dependency", "next_node.index",
                          None if got is None else got.index,
                          f"must copy the route's next node (index {given.index})")
    return dataclasses.replace(new, next_node=given)
