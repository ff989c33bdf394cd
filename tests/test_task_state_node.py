"""c_t's next node (route memory): validated, round-trips, optional, and not a task change
while the robot drives towards it."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from wavego.errors import InvalidValue, MalformedTaskState
from wavego.executor.audit import read_audit
from wavego.robot_spec import Mode
from wavego.types import NodeRef, Subgoal, TaskState, parse_task_state

CHAIN = (Subgoal.EXPLORE, Subgoal.APPROACH, Subgoal.STOP, Subgoal.DONE)
NODE = NodeRef(index=3, dx=0.42, dy=-0.1, dyaw=0.2, mode=Mode.WHEEL, last=False)


def _state(node: NodeRef | None = None, subgoal: Subgoal = Subgoal.EXPLORE) -> TaskState:
    return TaskState(0.25, 0.0, subgoal, 0.0, CHAIN, node)


def test_round_trip_with_and_without_the_node() -> None:
    for state in (_state(), _state(NODE)):
        text = json.dumps(state.to_dict())
        assert parse_task_state(json.loads(text)) == state


def test_without_a_node_the_record_is_todays_byte_for_byte() -> None:
    state = TaskState(0.5, 1.25, Subgoal.APPROACH, 0.75, CHAIN)
    today = ('{"progress": 0.5, "evidence": 1.25, "subgoal": "approach", "confidence": 0.75, '
             '"dependencies": ["explore", "approach", "stop", "done"]}')
    assert json.dumps(state.to_dict()) == today
    assert "next_node" not in state.to_dict()


def test_absent_or_null_node_parses_as_none() -> None:
    raw: dict[str, Any] = _state().to_dict()
    assert parse_task_state(raw) == _state()
    parsed = parse_task_state({**raw, "next_node": None})
    assert isinstance(parsed, TaskState) and parsed.next_node is None


@pytest.mark.parametrize(("patch", "field"), [
    ({"index": -1}, "next_node.index"),
    ({"index": 2.0}, "next_node.index"),
    ({"index": True}, "next_node.index"),
    ({"dx": "0.4"}, "next_node.dx"),
    ({"dy": math.nan}, "next_node.dy"),
    ({"dyaw": math.inf}, "next_node.dyaw"),
    ({"mode": "fly"}, "next_node.mode"),
    ({"last": 1}, "next_node.last"),
    ({"extra": 0}, "next_node.extra"),
])
def test_malformed_node_names_the_field(patch: dict[str, Any], field: str) -> None:
    raw = _state(NODE).to_dict()
    raw["next_node"].update(patch)
    err = parse_task_state(raw)
    assert isinstance(err, MalformedTaskState) and err.field == field


def test_missing_node_field_and_wrong_type_are_refused() -> None:
    raw = _state(NODE).to_dict()
    del raw["next_node"]["mode"]
    err = parse_task_state(raw)
    assert isinstance(err, MalformedTaskState) and err.field == "next_node.mode"
    err = parse_task_state({**_state().to_dict(), "next_node": [1, 2]})
    assert isinstance(err, MalformedTaskState) and err.field == "next_node"


def test_constructor_validates_the_node() -> None:
    with pytest.raises(InvalidValue, match=r"next_node\.dx"):
        NodeRef(index=0, dx=math.nan, dy=0.0, dyaw=0.0, mode=Mode.WHEEL, last=False)
    with pytest.raises(InvalidValue, match="next_node"):
        TaskState(0.0, 0.0, Subgoal.EXPLORE, 0.0, CHAIN, {"index": 0})  # type: ignore[arg-type]
    with pytest.raises(AttributeError):
        NODE.dx = 1.0  # type: ignore[misc]


def test_driving_towards_the_node_and_moving_on_are_not_task_changes() -> None:
    moved = NodeRef(index=3, dx=0.1, dy=0.05, dyaw=0.0, mode=Mode.WHEEL, last=False)
    next_one = NodeRef(index=4, dx=0.5, dy=0.0, dyaw=0.1, mode=Mode.WHEEL, last=False)
    assert _state(NODE).same_task(_state(moved))
    assert _state(NODE).same_task(_state(next_one))


def test_a_new_mode_the_goal_node_or_a_new_subgoal_are_task_changes() -> None:
    walk = NodeRef(index=4, dx=0.5, dy=0.0, dyaw=0.0, mode=Mode.WALK, last=False)
    goal = NodeRef(index=4, dx=0.5, dy=0.0, dyaw=0.0, mode=Mode.WHEEL, last=True)
    assert not _state(NODE).same_task(_state(walk))
    assert not _state(NODE).same_task(_state(goal))
    assert not _state(NODE).same_task(_state(None))
    assert not _state(NODE).same_task(_state(NODE, Subgoal.APPROACH))
    assert _state().same_task(_state())  # the image-goal setting: as before


# a line of `wavego run --suite id --episode 0 --predictor reference --selector risk` on main
# 57ff3c8, before route memory: the audit format did not change
OLD_AUDIT_LINE = (
    '{"seq":2,"t":0.24,"rejected":false,"kind":"drive","command_id":2,"prediction_id":1,"offs'
    'et":0,"obs":{"t":0.24,"rgbd_stamp":0.1,"lidar_stamp":0.2,"proprio_stamp":0.24,"min_range'
    '":0.6732218861579895,"measured":[0.0,-0.0,0.0],"mode":"wheel","transition_active":false,'
    '"body_height":0.34},"z_hat":[0.0,-0.0,0.029999999329447746,0.0,0.30000001192092896,1.0,0'
    '.0,0.0],"a_hat":[0.0,0.0,0.30000000000000004],"a_exec":[0.0,0.0,0.30000000000000004],"po'
    'sture":null,"mode_target":null,"r_hat":0.001998001332666921,"prefix_risk":0.001998001332'
    '666921,"k_selected":8,"selector":"risk","authorized":true,"gate":{"fresh":true,"stable":'
    'true,"clear":true,"goal":true,"valid":true},"veto":"ok","note":"","task_subgoal":"explor'
    'e","extra":{},"version":1}'
)


def test_an_audit_record_written_before_route_memory_still_reads(tmp_path: Any) -> None:
    path = tmp_path / "audit.jsonl"
    path.write_text(OLD_AUDIT_LINE + "\n")
    (record,) = read_audit(path)
    assert record.task_subgoal == "explore" and record.prediction_id == 1
    assert record.to_json() == OLD_AUDIT_LINE
