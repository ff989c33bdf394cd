"""rank_auc: the Mann–Whitney AUC, ties counted one half."""

from __future__ import annotations

import numpy as np

from wavego._ranking import rank_auc


def test_rank_auc_counts_pairs_and_ties() -> None:
    s = np.array([0.1, 0.4, 0.35, 0.8])
    assert rank_auc(s, np.array([False, False, True, True])) == 0.75
    assert rank_auc(np.array([0.5, 0.5, 0.5]), np.array([True, False, False])) == 0.5
    assert rank_auc(np.array([1.0, 0.0]), np.array([True, False])) == 1.0
    assert rank_auc(s, np.zeros(4, bool)) is None and rank_auc(s, np.ones(4, bool)) is None
    # brute force over all positive/negative pairs on random scores with ties
    rng = np.random.default_rng(0)
    x, y = rng.integers(0, 5, 200).astype(float), rng.random(200) < 0.3
    pairs = (x[y][:, None] > x[~y][None]).mean() + 0.5 * (x[y][:, None] == x[~y][None]).mean()
    assert abs(rank_auc(x, y) - pairs) < 1e-12  # type: ignore[operator]
