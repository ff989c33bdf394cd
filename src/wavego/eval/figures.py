"""The report's PNG figures, readable with any data.

Each figure has fixed axes where the quantity has a natural range (SR 0-100 %, a CDF 0-1), so
all-zero data does not shrink an axis to a sliver around 0; points and curves are named in a
legend rather than by annotations that pile up; a series equal to an earlier one (same points,
same curve) is drawn dashed on top and its legend label says "(identical to X)", so no curve
hides under another unsaid; an empty panel says "no data".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

_MARKERS = "osD^vP*Xh<>"
_DPI = 120


@dataclass(frozen=True)
class Drawn:
    """What a figure shows: its file, each panel's y range and legend labels."""

    path: Path
    ylims: tuple[tuple[float, float], ...]
    labels: tuple[tuple[str, ...], ...]


def mark_identical(series: Sequence[tuple[str, np.ndarray]]) -> list[str]:
    """Each series' label, with " (identical to X)" where its values equal an earlier
    series X's (X the first of them)."""
    out: list[str] = []
    for i, (name, values) in enumerate(series):
        twin = next((n for n, v in series[:i] if np.shape(v) == np.shape(values)
                     and np.allclose(v, values, equal_nan=True)), None)
        out.append(name if twin is None else f"{name} (identical to {twin})")
    return out


def _no_data(ax: Any) -> None:
    ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes,
            color="0.4")


def _finish(fig: Any, axes: Sequence[Any], path: Path) -> Drawn:
    labels = tuple(tuple(ax.get_legend_handles_labels()[1]) for ax in axes)
    ylims = tuple(tuple(float(v) for v in ax.get_ylim()) for ax in axes)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return Drawn(path, ylims, labels)  # type: ignore[arg-type]


def _legend(ax: Any, fontsize: int = 7) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=fontsize, loc="best")


def sr_vs_replans(points: Sequence[tuple[str, float, float]], path: Path,
                  title: str = "ID: success vs replanning") -> Drawn:
    """One marker per method at (replans per 100 m, SR %), named in the legend."""
    fig, ax = plt.subplots(figsize=(6, 4))
    labels = mark_identical([(m, np.array([x, y])) for m, x, y in points])
    for i, ((_, x, y), label) in enumerate(zip(points, labels, strict=True)):
        same = "identical to" in label
        color = f"C{i % 10}"
        ax.scatter([x], [y], label=label, marker=_MARKERS[i % len(_MARKERS)],
                   s=30 if same else 60, facecolors="none" if same else color,
                   edgecolors=color, zorder=3 if same else 2)
    if not points:
        _no_data(ax)
    ax.set_ylim(-3, 103)  # SR is a percentage: the whole range, whatever the data
    ax.set_yticks(range(0, 101, 20))
    xmax = max([x for _, x, _ in points] + [0.0])
    span = max(1.0, 1.1 * xmax)
    ax.set_xlim(-0.04 * span, span)  # a point at 0 replans stays whole
    ax.set_xlabel("replans per 100 m")
    ax.set_ylabel("SR (%)")
    ax.set_title(title)
    _legend(ax)
    return _finish(fig, [ax], path)


def reaction_cdf(curves: Sequence[tuple[str, Sequence[float]]], path: Path,
                 title: str = "ID: reaction latency") -> Drawn:
    """The empirical CDF of each method's reaction latencies (methods with none skipped)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    kept = [(m, np.sort(np.asarray(v, float))) for m, v in curves if len(v)]
    labels = mark_identical(kept)
    for i, ((_, lat), label) in enumerate(zip(kept, labels, strict=True)):
        same = "identical to" in label
        ax.step(lat, np.arange(1, len(lat) + 1) / len(lat), where="post", label=label,
                color=f"C{i % 10}", ls="--" if same else "-", lw=1.2 if same else 2.0,
                zorder=3 if same else 2)
    if not kept:
        _no_data(ax)
    ax.set_ylim(0, 1.05)
    ax.set_xlim(left=0)
    ax.set_xlabel("reaction latency (s)")
    ax.set_ylabel("CDF")
    ax.set_title(title)
    _legend(ax)
    return _finish(fig, [ax], path)


def stopping(settling: Sequence[Mapping[str, Any]],
             cancellation: Sequence[Mapping[str, Any]], path: Path) -> Drawn:
    """Speed after a zero command, settling delay by speed, cancellation delay by K."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    traces = [(f"{tr['commanded']:.2f} m/s", np.asarray(tr["trace"], float)) for tr in settling]
    for i, ((_, pts), label) in enumerate(zip(traces, mark_identical(traces), strict=True)):
        if pts.size:
            same = "identical to" in label
            axes[0].plot(pts[:, 0], pts[:, 1], lw=1, ls="--" if same else "-",
                         color=f"C{i % 10}", label=label)
    axes[0].set_xlabel("time after zero command (s)")
    axes[0].set_ylabel("speed (m/s)")
    speeds = [tr["commanded"] for tr in settling]
    delays = [np.nan if tr["settling_s"] is None else tr["settling_s"] for tr in settling]
    if speeds:
        axes[1].plot(speeds, delays, "o-")
    axes[1].set_xlabel("commanded speed (m/s)")
    axes[1].set_ylabel("settling delay (s)")
    lines = []
    for intr, name in ((True, "interruption"), (False, "wait for prefix end")):
        rows = [r for r in cancellation if r["interruption"] == intr]
        xy = np.array([[r["k"], np.nan if r["mean_s"] is None else r["mean_s"]]
                       for r in rows], float).reshape(-1, 2)
        if np.isfinite(xy[:, 1]).any():  # a line with no measured delay is left out
            lines.append((name, xy))
    for i, ((_, xy), label) in enumerate(zip(lines, mark_identical(lines), strict=True)):
        same = "identical to" in label
        axes[2].plot(xy[:, 0], xy[:, 1], "o--" if same else "o-", color=f"C{i}", label=label,
                     ms=4 if same else 6)
    axes[2].set_xlabel("K")
    axes[2].set_ylabel("mean cancellation delay (s)")
    for ax, empty in zip(axes, (not any(p.size for _, p in traces),
                                bool(np.all(np.isnan(np.asarray(delays, float)))),
                                not lines),
                         strict=True):
        if empty:
            _no_data(ax)
        ax.set_ylim(bottom=0)
        _legend(ax, 6)
    return _finish(fig, axes, path)
