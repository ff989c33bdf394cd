"""Bootstrap intervals, exact McNemar and the paired bootstrap."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from wavego.errors import InvalidValue
from wavego.eval.stats import (
    bootstrap_ci,
    clopper_pearson,
    holm,
    mcnemar_exact,
    paired_bootstrap,
    wilson,
)


def _rows(success: list[bool], prefix: str = "e") -> list[dict[str, Any]]:
    return [{"episode_id": f"{prefix}{i}", "success": s, "spl": 1.0 if s else 0.0,
             "path_length": 2.0, "collisions": 0, "replans": 3, "latencies": [],
             "cmd_variation": None, "reaction_events": 0, "reaction_unanswered": 0,
             "reaction_preempted": 0, "reaction_contact": 0,
             "transitions_dispatched": 0, "transitions_failed": 0, "transitions_rejected": 0,
             "completion_time": 5.0, "deadlock": False, "timed_out": False, "sim_s": 5.0,
             "selection_rounds": 1} for i, s in enumerate(success)]


def test_mcnemar_exact_by_hand() -> None:
    # b = 5 (A only), c = 0: p = 2 * 0.5**5 = 0.0625
    a = [True] * 5 + [True, False]
    b = [False] * 5 + [True, False]
    mc = mcnemar_exact(a, b)
    assert (mc.b, mc.c) == (5, 0) and mc.p_value == pytest.approx(0.0625)
    assert mcnemar_exact([True], [True]).p_value == 1.0
    with pytest.raises(InvalidValue):
        mcnemar_exact([True], [])


def test_bootstrap_ci_brackets_the_estimate_and_is_seeded() -> None:
    rows = _rows([True] * 6 + [False] * 4)
    ci = bootstrap_ci(rows, np.random.default_rng(0), n_boot=300)
    lo, hi = ci["sr"]  # type: ignore[misc]
    assert lo <= 60.0 <= hi and lo < hi
    assert ci == bootstrap_ci(rows, np.random.default_rng(0), n_boot=300)
    assert ci["reaction_p95"] is None  # no latencies at all
    with pytest.raises(InvalidValue):
        bootstrap_ci(rows, np.random.default_rng(0), n_boot=0)


def test_paired_bootstrap_pairs_by_episode_id() -> None:
    a = _rows([True] * 8 + [False] * 2)
    b = _rows([True] * 3 + [False] * 7)
    d = paired_bootstrap(a, list(reversed(b)), "sr", np.random.default_rng(1), n_boot=300)
    assert d.n == 10 and d.diff == pytest.approx(50.0)
    assert d.ci is not None and d.ci[0] > 0 and d.p_value is not None and d.p_value < 0.05
    same = paired_bootstrap(a, a, "sr", np.random.default_rng(1), n_boot=50)
    assert same.diff == 0.0 and same.p_value == 1.0


def test_clopper_pearson_by_hand() -> None:
    """0/4: [0, 1 - 0.025^(1/4)] = [0, 0.6024]; n/n mirrors it; 5/10 is symmetric."""
    assert clopper_pearson(0, 4) == pytest.approx((0.0, 1 - 0.025 ** 0.25))
    assert clopper_pearson(4, 4) == pytest.approx((0.025 ** 0.25, 1.0))
    lo, hi = clopper_pearson(5, 10)
    assert lo == pytest.approx(1 - hi) and lo == pytest.approx(0.18709, abs=1e-5)
    with pytest.raises(InvalidValue, match="k"):
        clopper_pearson(5, 4)
    with pytest.raises(InvalidValue, match="n"):
        clopper_pearson(0, 0)


def test_wilson_by_hand() -> None:
    """Wilson 95 % of 8/10 (z = 1.95996): [0.4902, 0.9433]; never outside [0, 1]."""
    assert wilson(8, 10) == pytest.approx((0.49016, 0.94332), abs=1e-4)
    lo, hi = wilson(0, 4)
    assert lo == 0.0 and 0.0 < hi < 1.0


def test_bootstrap_sr_interval_is_exact_not_degenerate() -> None:
    rows = _rows([False] * 4)
    ci = bootstrap_ci(rows, np.random.default_rng(0), n_boot=50)
    assert ci["sr"] == pytest.approx((0.0, 100 * (1 - 0.025 ** 0.25)))


def test_holm_by_hand() -> None:
    """p = (0.01, 0.04, 0.03): sorted 0.01·3, 0.03·2, 0.04·1 → 0.03, 0.06, 0.06 (monotone)."""
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([]) == []
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    with pytest.raises(InvalidValue, match=r"p_values\[1\]"):
        holm([0.1, 1.5])
