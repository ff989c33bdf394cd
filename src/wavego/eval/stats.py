"""Statistics the paper does not give: bootstrap intervals and paired tests on shared episodes.

- `bootstrap_ci`: percentile 95 % intervals of every `aggregate` metric, resampling whole
  episodes with replacement (so ratio metrics such as collisions per 100 m resample numerator
  and denominator together, and reaction p95 pools the resampled episodes' latencies).
- `mcnemar_exact`: the exact (binomial) McNemar test on paired success outcomes.
- `paired_bootstrap`: the difference of a metric between two methods on the same episodes,
  resampling episode ids jointly; a percentile interval and a two-sided bootstrap p-value.

Every function takes the `np.random.Generator` it draws from.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import binom

from wavego.errors import InvalidValue
from wavego.eval.metrics import METRIC_KEYS, aggregate

Row = Mapping[str, Any]


def _percentiles(values: list[float], level: float) -> tuple[float, float] | None:
    if not values:
        return None
    a = (1.0 - level) / 2.0
    lo, hi = np.percentile(np.asarray(values, dtype=float), [100 * a, 100 * (1 - a)])
    return float(lo), float(hi)


def bootstrap_ci(rows: Sequence[Row], rng: np.random.Generator, n_boot: int = 1000,
                 level: float = 0.95, keys: Sequence[str] = METRIC_KEYS
                 ) -> dict[str, tuple[float, float] | None]:
    """Percentile bootstrap interval of each metric in ``keys`` (None where undefined)."""
    if n_boot < 1:
        raise InvalidValue("n_boot", n_boot, "must be >= 1")
    if not 0 < level < 1:
        raise InvalidValue("level", level, "must be in (0, 1)")
    n = len(rows)
    samples: dict[str, list[float]] = {k: [] for k in keys}
    if n == 0:
        return dict.fromkeys(keys)
    for _ in range(n_boot):
        idx = rng.integers(0, n, n)
        agg = aggregate([rows[i] for i in idx])
        for k in keys:
            v = agg.get(k)
            if v is not None:
                samples[k].append(float(v))
    return {k: _percentiles(samples[k], level) for k in keys}


@dataclass(frozen=True)
class McNemar:
    """Exact McNemar on paired binary outcomes: b = A only, c = B only."""

    n: int
    b: int
    c: int
    p_value: float


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> McNemar:
    """Two-sided exact McNemar test of success ``a`` vs ``b`` on the same episodes."""
    if len(a) != len(b):
        raise InvalidValue("b", len(b), f"need as many paired outcomes as a ({len(a)})")
    only_a = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    only_b = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    d = only_a + only_b
    p = 1.0 if d == 0 else min(1.0, 2.0 * float(binom.cdf(min(only_a, only_b), d, 0.5)))
    return McNemar(len(a), only_a, only_b, p)


@dataclass(frozen=True)
class PairedDiff:
    """Metric(A) − metric(B) on the paired episodes, with its bootstrap interval and p."""

    key: str
    n: int
    diff: float | None
    ci: tuple[float, float] | None
    p_value: float | None


def pair_rows(rows_a: Sequence[Row], rows_b: Sequence[Row]) -> tuple[list[Row], list[Row]]:
    """The rows of both runs on the episodes they share, in the same order (by episode id)."""
    by_b = {str(r["episode_id"]): r for r in rows_b}
    ids = sorted({str(r["episode_id"]) for r in rows_a} & set(by_b))
    by_a = {str(r["episode_id"]): r for r in rows_a}
    return [by_a[i] for i in ids], [by_b[i] for i in ids]


def paired_bootstrap(rows_a: Sequence[Row], rows_b: Sequence[Row], key: str,
                     rng: np.random.Generator, n_boot: int = 1000, level: float = 0.95
                     ) -> PairedDiff:
    """Paired bootstrap of metric ``key``: A − B, resampling shared episode ids jointly."""
    pa, pb = pair_rows(rows_a, rows_b)
    n = len(pa)
    va, vb = aggregate(pa).get(key) if n else None, aggregate(pb).get(key) if n else None
    if va is None or vb is None:
        return PairedDiff(key, n, None, None, None)
    diffs: list[float] = []
    for _ in range(n_boot):
        idx = rng.integers(0, n, n)
        x = aggregate([pa[i] for i in idx]).get(key)
        y = aggregate([pb[i] for i in idx]).get(key)
        if x is not None and y is not None:
            diffs.append(float(x) - float(y))
    if not diffs:
        return PairedDiff(key, n, float(va) - float(vb), None, None)
    d = np.asarray(diffs)
    p = min(1.0, 2.0 * min(float(np.mean(d <= 0)), float(np.mean(d >= 0))))
    return PairedDiff(key, n, float(va) - float(vb), _percentiles(diffs, level), p)
