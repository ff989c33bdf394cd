"""Statistics the paper does not give: bootstrap intervals and paired tests on shared episodes.

- `bootstrap_ci`: percentile 95 % intervals of every `aggregate` metric, resampling whole
  episodes with replacement (so ratio metrics such as collisions per 100 m resample numerator
  and denominator together, and reaction p95 pools the resampled episodes' latencies) —
  except SR, a proportion, whose interval is the exact one below.
- `clopper_pearson` / `wilson`: intervals of a proportion k / n (exact binomial; score). A
  bootstrap of 0/4 gives [0, 0]; Clopper–Pearson gives [0, 60.2] %.
- `holm`: Holm's step-down adjustment of the p-values of a claim that is a conjunction of
  several tests.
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
from scipy.stats import beta, binom, norm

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
    out = {k: _percentiles(samples[k], level) for k in keys}
    if "sr" in out:  # a proportion: the exact interval, in percent like the metric
        lo, hi = clopper_pearson(sum(bool(r["success"]) for r in rows), n, level)
        out["sr"] = (100.0 * lo, 100.0 * hi)
    return out


def _check_proportion(k: int, n: int, level: float) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidValue("n", n, "must be an integer >= 1")
    if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= n:
        raise InvalidValue("k", k, f"must be an integer in [0, {n}]")
    if not 0 < level < 1:
        raise InvalidValue("level", level, "must be in (0, 1)")


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of the proportion k / n, as fractions."""
    _check_proportion(k, n, level)
    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return lo, hi


def wilson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the proportion k / n, as fractions."""
    _check_proportion(k, n, level)
    z = float(norm.ppf(1.0 - (1.0 - level) / 2.0))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * float(np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)))
    return max(0.0, centre - half), min(1.0, centre + half)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm step-down adjusted p-values (same order as given): a conjunction of m tests holds
    at level α when every adjusted p is ≤ α."""
    m = len(p_values)
    for i, p in enumerate(p_values):
        if not (isinstance(p, int | float) and 0.0 <= p <= 1.0):
            raise InvalidValue(f"p_values[{i}]", p, "must lie in [0, 1]")
    order = sorted(range(m), key=lambda i: p_values[i])
    out = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(p_values[i])))
        out[i] = running
    return out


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
