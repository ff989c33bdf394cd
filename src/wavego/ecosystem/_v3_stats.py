"""``meta/stats.json`` of a LeRobotDataset v3, accumulated episode by episode.

Per feature: min, max, mean, std, count and the quantiles q01, q10, q50, q90, q99 (LeRobot's
`DEFAULT_QUANTILES`). Vectors and scalars per entry (shape as the feature's), exact: their
values are kept (frames x dims floats, small). Images per channel, in [0, 1], shape (3, 1, 1),
exact too: uint8 pixels are counted in 256-bin histograms. A 2-D float feature (depth) has
one set of figures over all its pixels, shape (1,); its quantiles come from every 7th pixel.
"""

from __future__ import annotations

from typing import Any

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
_SUBSAMPLE = 7  # pixels of a 2-D float feature kept for its quantiles


def _qkey(q: float) -> str:
    return f"q{round(q * 100):02d}"


class Stats:
    """Running statistics of the frame features and the videos."""

    def __init__(self) -> None:
        self._values: dict[str, list[np.ndarray]] = {}
        self._hist: dict[str, np.ndarray] = {}  # (3, 256) pixel counts per channel
        self._moments: dict[str, np.ndarray] = {}  # 2-D float: count, sum, sum sq, min, max
        self._frames: dict[str, int] = {}  # frames per image key

    def add(self, key: str, values: np.ndarray) -> None:
        v = np.asarray(values, np.float64)
        if v.ndim <= 2:
            self._values.setdefault(key, []).append(v.reshape(len(v), -1))
            return
        flat = v.reshape(-1)
        m = self._moments.setdefault(key, np.array([0.0, 0.0, 0.0, np.inf, -np.inf]))
        m += [flat.size, flat.sum(), np.square(flat).sum(), 0.0, 0.0]
        m[3], m[4] = min(m[3], flat.min()), max(m[4], flat.max())
        self._values.setdefault(key, []).append(flat[::_SUBSAMPLE, None])

    def add_image(self, key: str, frames: np.ndarray) -> None:
        """uint8 frames (n, H, W, 3)."""
        hist = self._hist.setdefault(key, np.zeros((3, 256), np.int64))
        for c in range(3):
            hist[c] += np.bincount(frames[..., c].reshape(-1), minlength=256)
        self._frames[key] = self._frames.get(key, 0) + len(frames)

    def merge(self, other: Stats) -> None:
        """Add everything ``other`` holds (the same figures as adding its inputs here)."""
        for key, parts in other._values.items():
            self._values.setdefault(key, []).extend(parts)
        for key, hist in other._hist.items():
            self._hist.setdefault(key, np.zeros((3, 256), np.int64))[...] += hist
        for key, (n, total, sq, lo, hi) in other._moments.items():
            m = self._moments.setdefault(key, np.array([0.0, 0.0, 0.0, np.inf, -np.inf]))
            m += [n, total, sq, 0.0, 0.0]
            m[3], m[4] = min(m[3], lo), max(m[4], hi)
        for key, frames in other._frames.items():
            self._frames[key] = self._frames.get(key, 0) + frames

    def to_dict(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for key, parts in self._values.items():
            v = np.concatenate(parts)  # (N, D)
            if key in self._moments:
                n, s, s2, lo, hi = self._moments[key]
                mean = s / n
                out[key] = {"min": [lo], "max": [hi], "mean": [mean],
                            "std": [float(np.sqrt(max(s2 / n - mean * mean, 0.0)))],
                            "count": [int(n)]}
                out[key] |= {_qkey(q): [float(np.quantile(v, q))] for q in QUANTILES}
                continue
            out[key] = {"min": v.min(0).tolist(), "max": v.max(0).tolist(),
                        "mean": v.mean(0).tolist(), "std": v.std(0).tolist(),
                        "count": [len(v)]}
            out[key] |= {_qkey(q): np.quantile(v, q, axis=0).tolist() for q in QUANTILES}
        for key, hist in self._hist.items():
            levels = np.arange(256) / 255.0
            n = hist.sum(1)  # (3,)
            mean = hist @ levels / n
            std = np.sqrt(np.maximum(hist @ levels**2 / n - mean**2, 0.0))
            cum = np.cumsum(hist, 1) / n[:, None]

            def chan(x: np.ndarray) -> list[list[list[float]]]:
                return [[[float(c)]] for c in x]

            out[key] = {"min": chan(levels[np.argmax(hist > 0, 1)]),
                        "max": chan(levels[255 - np.argmax(hist[:, ::-1] > 0, 1)]),
                        "mean": chan(mean), "std": chan(std), "count": [self._frames[key]]}
            out[key] |= {_qkey(q): chan(levels[np.argmax(cum >= q, 1)]) for q in QUANTILES}
        return out
