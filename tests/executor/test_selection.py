"""eq:prefix-risk, eq:adaptive-k, eq:transition-gate as tests."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pointbot import ConstPredictor, PointBot, goal_image

from wavego.errors import ConfigError
from wavego.executor import (
    EntropyK,
    FixedK,
    GateOutcome,
    PredictionContext,
    RiskBudgetK,
    UncertaintyK,
    Validity,
    prefix_risk,
    validate_prediction,
)
from wavego.reasoner import initial_task_state
from wavego.robot_spec import Mode
from wavego.types import Prediction, VetoCode

CANDS = (4, 8, 16)


def pred(**over: object) -> Prediction:
    bot = PointBot()
    ctx = PredictionContext(bot.observe(), goal_image(), None, initial_task_state(None), Mode.WALK)
    raw = ConstPredictor().predict(ctx)
    assert isinstance(raw, dict)
    raw.update(over)
    out = validate_prediction(raw, ctx, 1)
    assert isinstance(out, Prediction)
    return out


def valid(*ok: bool) -> tuple[Validity, ...]:
    flags = ok or (True,) * 3
    return tuple(Validity(k, f, VetoCode.OK if f else VetoCode.INVALID_COMMAND)
                 for k, f in zip(CANDS, flags, strict=True))


def test_prefix_risk_matches_product_formula() -> None:
    r = np.array([0.1, 0.2, 0.0, 0.5])
    expected = [0.1, 1 - 0.9 * 0.8, 1 - 0.9 * 0.8, 1 - 0.9 * 0.8 * 0.5]
    np.testing.assert_allclose(prefix_risk(r), expected)
    assert np.all(np.diff(prefix_risk(np.random.default_rng(0).uniform(0, 1, 16))) >= 0)


def test_risk_budget_picks_longest_admissible() -> None:
    r = np.full(16, 0.01)
    r[8:] = 0.2
    sel = RiskBudgetK(0.1).select(pred(), r, valid())
    assert sel.k == 8
    assert [d.admissible for d in sel.per_k] == [True, True, False]


def test_risk_budget_tie_at_budget_is_admissible() -> None:
    r = np.full(16, 0.01)
    delta = float(prefix_risk(r)[7])  # R(8) exactly equals δ
    assert RiskBudgetK(delta).select(pred(), r, valid()).k == 8
    # equal risks for several k: the longest wins
    assert RiskBudgetK(0.5).select(pred(), np.zeros(16), valid()).k == 16


def test_all_fail_gives_k_zero_with_veto() -> None:
    sel = RiskBudgetK(0.01).select(pred(), np.full(16, 0.5), valid())
    assert sel.k == 0 and sel.veto is VetoCode.RISK_BUDGET
    sel = RiskBudgetK(1.0).select(pred(), np.zeros(16), valid(False, False, False))
    assert sel.k == 0 and sel.veto is VetoCode.INVALID_COMMAND


def test_validity_limits_k() -> None:
    assert RiskBudgetK(1.0).select(pred(), np.zeros(16), valid(True, True, False)).k == 8
    assert FixedK(8).select(pred(), np.zeros(16), valid(True, False, True)).k == 0
    assert FixedK(4).select(pred(), np.ones(16), valid()).k == 4


@pytest.mark.parametrize("k", [5, 17, 0, -4, 1, True, False, 8.0, "8", None])
def test_fixed_k_outside_the_candidates_is_refused_at_construction(k: object) -> None:
    with pytest.raises(ConfigError) as info:
        FixedK(k)  # type: ignore[arg-type]
    assert info.value.field == "k" and info.value.value is k
    assert "(4, 8, 16)" in str(info.value)


def test_fixed_k_accepts_each_candidate_and_a_custom_set() -> None:
    assert [FixedK(k).name for k in CANDS] == ["fixed4", "fixed8", "fixed16"]
    assert FixedK(2, candidates=(2, 4)).k == 2
    with pytest.raises(ConfigError, match="k=8"):
        FixedK(8, candidates=(2, 4))


def test_entropy_and_uncertainty_selectors() -> None:
    ent = np.full(16, 0.2)
    ent[5] = 2.0
    p = pred(action_entropy=ent, disagreement=np.linspace(0, 1.5, 16))
    assert EntropyK(1.0).select(p, np.zeros(16), valid()).k == 4
    # disagreement at step k-1 = 1.5 * (k-1)/15: k=8 -> 0.7, k=16 -> 1.5
    assert UncertaintyK(1.0).select(p, np.zeros(16), valid()).k == 8
    assert UncertaintyK(0.0).select(p, np.zeros(16), valid()).k == 0


@pytest.mark.parametrize("bits", list(itertools.product([False, True], repeat=5)))
def test_gate_every_factor_combination(bits: tuple[bool, ...]) -> None:
    g = GateOutcome(*bits)
    assert g.passed == all(bits)
    order = [VetoCode.GATE_FRESH, VetoCode.GATE_STABLE, VetoCode.GATE_CLEAR, VetoCode.GATE_GOAL,
             VetoCode.GATE_VALID]
    expected = next((code for ok, code in zip(bits, order, strict=True) if not ok), VetoCode.OK)
    assert g.veto is expected
    assert set(g.to_dict()) == {"fresh", "stable", "clear", "goal", "valid"}


def test_veto_codes_are_stable_strings() -> None:
    assert VetoCode("clearance") is VetoCode.CLEARANCE
    assert len({v.value for v in VetoCode}) == len(VetoCode)


def test_risk_after_a_mode_event_does_not_count_against_longer_k() -> None:
    """The event at offset 2 ends every prefix: k = 4, 8, 16 all execute 3 commands, so
    R_t is judged over those 3 and the longest candidate is admissible."""
    from pointbot import PointBot

    from wavego.executor import FreshnessConfig, prefix_validity
    from wavego.robot_spec import DEFAULT_ROBOT

    modes = np.full(16, Mode.WALK.index)
    modes[2:] = Mode.CROUCH.index
    p = pred(mode=modes)
    obs = PointBot().observe()
    validity = prefix_validity(p, obs, DEFAULT_ROBOT, obs.proprio.body_height, CANDS,
                               FreshnessConfig(), 0.02)
    assert [v.n for v in validity] == [3, 3, 3]
    r = np.full(16, 0.01)
    r[3:] = 0.9  # after the event: never executed from this rollout
    sel = RiskBudgetK(0.1).select(p, r, validity)
    assert sel.k == 16
    assert sel.per_k[-1].prefix_risk == pytest.approx(1 - 0.99**3)


@pytest.mark.parametrize("subgoal", ["stop", "done"])
def test_a_drive_while_the_task_says_stop_is_not_a_valid_command(subgoal: str) -> None:
    """G_t(k) checks command validity against the task state too: when c_t's next subgoal
    is to stop (or the task is done) a rollout that drives is invalid at every k (K_t = 0:
    the robot holds, `task_stop`), one that holds still is valid; while approaching, the
    same driving rollout is valid (the reference predictor holds still on stop; a learned
    one that creeps on at 0.1 m/s never lets the reasoner see the robot stopped)."""
    from pointbot import PointBot

    from wavego.executor import FreshnessConfig, prefix_validity
    from wavego.robot_spec import DEFAULT_ROBOT
    from wavego.types import Subgoal, TaskState

    bot = PointBot()
    obs = bot.observe()
    chain = (Subgoal.EXPLORE, Subgoal.APPROACH, Subgoal.STOP, Subgoal.DONE)

    def rollout(u: Subgoal, action: np.ndarray) -> Prediction:
        task = TaskState(0.9, 3.0, u, 0.9, chain)
        ctx = PredictionContext(obs, goal_image(), None, task, Mode.WALK)
        raw = ConstPredictor().predict(ctx)
        assert isinstance(raw, dict)
        raw["action"] = action
        out = validate_prediction(raw, ctx, 1)
        assert isinstance(out, Prediction)
        return out

    creep = np.zeros((16, 3), np.float32)
    creep[:, 0] = 0.1
    h = obs.proprio.body_height
    stop = prefix_validity(rollout(Subgoal(subgoal), creep), obs, DEFAULT_ROBOT, h, CANDS,
                           FreshnessConfig(), 0.02)
    assert [(v.valid, v.veto) for v in stop] == [(False, VetoCode.TASK_STOP)] * 3
    held = prefix_validity(rollout(Subgoal(subgoal), np.zeros((16, 3), np.float32)), obs,
                           DEFAULT_ROBOT, h, CANDS, FreshnessConfig(), 0.02)
    assert all(v.valid for v in held)
    on = prefix_validity(rollout(Subgoal.APPROACH, creep), obs, DEFAULT_ROBOT, h, CANDS,
                         FreshnessConfig(), 0.02)
    assert all(v.valid for v in on)
    sel = RiskBudgetK(0.1).select(rollout(Subgoal(subgoal), creep), np.full(16, 0.001), stop)
    assert sel.k == 0 and sel.veto is VetoCode.TASK_STOP
