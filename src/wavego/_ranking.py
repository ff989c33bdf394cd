"""Rank statistics shared by the offline predictor report and the risk calibration report."""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata


def rank_auc(score: np.ndarray, label: np.ndarray) -> float | None:
    """Area under the ROC curve: P(score of a positive > score of a negative), ties counted
    one half (the Mann–Whitney statistic over n₁ n₀); None without both classes."""
    y = np.asarray(label, dtype=bool)
    n1, n0 = int(y.sum()), int((~y).sum())
    if n1 == 0 or n0 == 0:
        return None
    ranks = rankdata(np.asarray(score, np.float64))  # average ranks of ties
    return float((ranks[y].sum() - n1 * (n1 + 1) / 2.0) / (n1 * n0))
