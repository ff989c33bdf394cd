"""Prefix-level calibration of R_t(k) (eq:prefix-risk): ECE, Brier, reliability diagrams.

The paper evaluates cumulative risk at each candidate length because stepwise calibration
alone does not ensure prefix-level calibration; `prefix_metrics` does the former and
`stepwise_metrics` the latter, so the two can be compared. ECE uses ``bins`` equal-width
bins of the predicted probability, weighted by their counts. AUC (`rank_auc`) says whether the
risk *ranks* failures above the rest, which calibration alone does not (a constant at the base
rate is calibrated and ranks nothing).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from wavego._ranking import rank_auc
from wavego.errors import ShapeError
from wavego.risk.labels import failed_within
from wavego.types import F64

KS: tuple[int, ...] = (4, 8, 16)


def cumulative_risk(hazard: F64) -> F64:
    """R_t(k) for k = 1..H along the last axis: 1 − Π_{j≤k}(1 − r̂_j)."""
    out: F64 = -np.expm1(np.cumsum(np.log1p(-np.clip(hazard, 0.0, 1.0 - 1e-12)), axis=-1))
    return out


@dataclass(frozen=True)
class Reliability:
    edges: tuple[float, ...]
    predicted: tuple[float, ...]  # mean prediction per bin (nan when empty)
    observed: tuple[float, ...]
    counts: tuple[int, ...]


def reliability(p: F64, y: np.ndarray, bins: int = 10) -> Reliability:
    if p.shape != y.shape or p.ndim != 1:
        raise ShapeError("p/y", (p.shape, y.shape), "must be equal 1-d shapes")
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.searchsorted(edges, p, side="right") - 1, 0, bins - 1)
    pred, obs, cnt = [], [], []
    for b in range(bins):
        m = idx == b
        cnt.append(int(m.sum()))
        pred.append(float(p[m].mean()) if m.any() else float("nan"))
        obs.append(float(y[m].mean()) if m.any() else float("nan"))
    return Reliability(tuple(edges.tolist()), tuple(pred), tuple(obs), tuple(cnt))


def ece(p: F64, y: np.ndarray, bins: int = 10) -> float:
    """Expected calibration error: Σ_b n_b/n · |mean p_b − mean y_b|."""
    rel = reliability(p, np.asarray(y, dtype=np.float64), bins)
    n = max(sum(rel.counts), 1)
    return float(sum(c / n * abs(a - o) for a, o, c in zip(rel.predicted, rel.observed,
                                                          rel.counts, strict=True) if c))


def ece_null(p: F64, rng: np.random.Generator, q: float = 0.95, draws: int = 400,
             bins: int = 10) -> float:
    """The ``q`` quantile of the ECE a *perfectly calibrated* model would show on these
    predictions: outcomes drawn y ~ Bernoulli(p), ``draws`` times. An observed ECE above it
    is a miscalibration the sample can see; below it, finite-sample noise can explain it."""
    if p.size == 0:
        return float("nan")
    null = [ece(p, (rng.random(p.size) < p).astype(np.float64), bins) for _ in range(draws)]
    return float(np.quantile(null, q))


def brier(p: F64, y: np.ndarray) -> float:
    return float(np.mean((p - np.asarray(y, dtype=np.float64)) ** 2)) if p.size else float("nan")


@dataclass(frozen=True)
class Metrics:
    n: int
    observed_rate: float
    mean_predicted: float
    ece: float
    brier: float
    auc: float = float("nan")  # `rank_auc`

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _nan(v: float | None) -> float:
    return float("nan") if v is None else v


def _metrics(p: F64, y: np.ndarray, bins: int) -> Metrics:
    yf = np.asarray(y, dtype=np.float64)
    if p.size == 0:
        return Metrics(0, float("nan"), float("nan"), float("nan"), float("nan"))
    return Metrics(int(p.size), float(yf.mean()), float(p.mean()), ece(p, yf, bins),
                   brier(p, yf), _nan(rank_auc(p, yf)))


def prefix_outcomes(risk: F64, fail_j: np.ndarray, n_obs: np.ndarray, k: int
                    ) -> tuple[F64, np.ndarray]:
    """(R_t(k), failure-within-k) over the records whose outcome within k is known."""
    y, known = failed_within(fail_j, n_obs, k)
    return risk[known, k - 1], y[known]


def prefix_metrics(risk: F64, fail_j: np.ndarray, n_obs: np.ndarray,
                   ks: tuple[int, ...] = KS, bins: int = 10) -> dict[int, Metrics]:
    """Per k: predicted R_t(k) against the observed failure-within-k."""
    out = {}
    for k in ks:
        p, y = prefix_outcomes(risk, fail_j, n_obs, k)
        out[k] = _metrics(p, y, bins)
    return out


def stepwise_metrics(hazard_rows: F64, y_rows: np.ndarray, bins: int = 10) -> Metrics:
    """r̂ against F on person-period rows (the stepwise view)."""
    return _metrics(hazard_rows, y_rows, bins)


def plot_reliability(path: Path, curves: dict[str, tuple[F64, np.ndarray]], title: str,
                     bins: int = 10) -> None:
    """One reliability diagram (PNG): observed frequency against mean prediction per bin,
    one line per named (p, y) pair, with the bin counts of the first underneath."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, axc) = plt.subplots(2, 1, figsize=(4.6, 5.4), height_ratios=(3, 1),
                                  sharex=True)
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfect")
    first: Reliability | None = None
    for name, (p, y) in curves.items():
        rel = reliability(p, np.asarray(y, dtype=np.float64), bins)
        first = first or rel
        pts = [(a, o, c) for a, o, c in zip(rel.predicted, rel.observed, rel.counts,
                                             strict=True) if c]
        line = ax.plot([q[0] for q in pts], [q[1] for q in pts], marker="o", ms=4,
                       label=f"{name} (ECE {ece(p, y, bins):.3f}, n={p.size})")
        for a, o, c in pts:  # a bin of a handful of records is noise: say how many
            ax.annotate(str(c), (a, o), fontsize=5, color=line[0].get_color(),
                        xytext=(2, 2), textcoords="offset points")
    ax.set_ylabel("observed failure frequency")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    if first is not None:
        centres = 0.5 * (np.array(first.edges[:-1]) + np.array(first.edges[1:]))
        axc.bar(centres, first.counts, width=0.9 / bins, color="0.5")
        axc.set_yscale("log")
    axc.set_xlabel("predicted risk")
    axc.set_ylabel("count")
    fig.subplots_adjust(left=0.2, right=0.97, top=0.94, bottom=0.1, hspace=0.12)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)
