"""The per-tick clearance kernels: the swept-footprint test and the depth image's points.

Each has a numpy reference and a numba-compiled loop that returns the same answer bit for
bit (same operations in the same order, no fastmath: no reassociation, no fused
multiply-adds):

* `blocked` — does any sample push into any point? The reference `blocked_numpy` cuts the
  points to the sweep's bounding box, then builds the (samples × points) depth matrix; the
  loop stops at the first blocking pair and allocates nothing. The cosines and sines of the
  sample headings come in from numpy on both paths, so the two never depend on two
  trigonometric libraries agreeing.
* `depth_points` — the obstacle points of a depth frame in one pass (the reference is
  `DepthObstacles._compute_numpy`), its range test in the image's float32 as numpy does it.

The loops run where numba is installed (a dependency of the package); the executor itself
needs numpy alone (a robot computer without numba runs the references). Numba is neither
imported nor run at import time: the first call compiles (seconds) or loads the on-disk
cache next to this file where that is writable.
"""

from __future__ import annotations

import math

import numpy as np

from wavego import _numba
from wavego.types import F64

DEEPER = 1e-3  # m: growth of a point's penetration that counts as pushing into it


def blocked_numpy(px: F64, py: F64, xs: F64, ys: F64, c: F64, s: F64, hl: float,
                  hw: float) -> bool:
    """True when some sample after the first (``xs``, ``ys``, heading cos ``c`` / sin ``s``)
    has a point inside the ``hl`` × ``hw`` half-extent footprint that is not already at
    least as deep inside at sample 0 (less `DEEPER`)."""
    r = math.hypot(hl, hw)
    box = (px >= xs.min() - r) & (px <= xs.max() + r) & (py >= ys.min() - r) \
        & (py <= ys.max() + r)
    if not box.any():
        return False
    px, py = px[box], py[box]  # (P',)
    cc, ss = c[:, None], s[:, None]  # (S, 1)
    dx, dy = px[None, :] - xs[:, None], py[None, :] - ys[:, None]  # (S, P')
    bx, by = cc * dx + ss * dy, cc * dy - ss * dx  # each sample's body frame
    depth = np.minimum(hl - np.abs(bx), hw - np.abs(by))  # (S, P') > 0: inside
    # a point that enters the inflated footprint blocks; one already inside blocks only
    # when the motion pushes it deeper (penetration never grows, so backing out of a
    # corner or sliding off a wall stays possible: no deadlock against a wall)
    return bool(((depth[1:] > 0.0) & (depth[1:] > depth[0] + DEEPER)).any())


def _blocked_loops(px: F64, py: F64, xs: F64, ys: F64, c: F64, s: F64, hl: float,
                   hw: float) -> bool:
    """`blocked_numpy` as scalar loops (what numba compiles): the same operations per
    element, NaN handled as ``np.minimum`` does (propagated)."""
    r = math.hypot(hl, hw)
    x_lo, x_hi, y_lo, y_hi = xs.min() - r, xs.max() + r, ys.min() - r, ys.max() + r
    for p in range(px.shape[0]):
        x, y = px[p], py[p]
        if not (x >= x_lo and x <= x_hi and y >= y_lo and y <= y_hi):
            continue
        depth0 = 0.0
        for k in range(xs.shape[0]):
            dx, dy = x - xs[k], y - ys[k]
            bx, by = c[k] * dx + s[k] * dy, c[k] * dy - s[k] * dx
            d1, d2 = hl - abs(bx), hw - abs(by)
            d = d1 if (d1 <= d2 or d1 != d1) else d2
            if k == 0:
                depth0 = d
            elif d > 0.0 and d > depth0 + DEEPER:
                return True
    return False


def _depth_loops(z: np.ndarray, stride: int, ax: F64, ay: F64, az: F64, lift: float,
                 pitch: float, roll: float, low: float, high: float, max_range: np.float32,
                 ox: float, oy: float, out_x: F64, out_y: F64) -> int:
    """`DepthObstacles`'s point selection as one loop (see `depth_points_numpy`): fills
    ``out_x``/``out_y`` and returns how many points it kept."""
    rows, cols = z.shape
    n_cols = (cols + stride - 1) // stride
    kept = 0
    for ri in range((rows + stride - 1) // stride):
        for ci in range(n_cols):
            zf = z[ri * stride, ci * stride]  # float32: the range test is float32 (NEP 50)
            i = ri * n_cols + ci
            zd = np.float64(zf)
            x = zd * ax[i]
            y = zd * ay[i]
            height = zd * az[i] + lift - pitch * x + roll * y
            if height > low and height < high and zf < max_range:
                out_x[kept] = x + ox
                out_y[kept] = y + oy
                kept += 1
    return kept


KERNEL = "numba" if _numba.available() else "numpy"  # which implementation runs


def blocked(px: F64, py: F64, xs: F64, ys: F64, c: F64, s: F64, hl: float,
            hw: float) -> bool:
    """`blocked_numpy`'s answer, from the compiled loop where numba is installed."""
    if KERNEL == "numpy":
        return blocked_numpy(px, py, xs, ys, c, s, hl, hw)
    return bool(_numba.compiled(_blocked_loops)(px, py, xs, ys, c, s, hl, hw))


def depth_points(z: np.ndarray, stride: int, rays: tuple[F64, F64, F64], lift: float,
                 tilt: tuple[float, float], band: tuple[float, float], max_range: float,
                 offset: tuple[float, float]) -> tuple[F64, F64] | None:
    """The compiled `_depth_loops` (None where numba is not installed: the caller's numpy
    path is the reference). ``tilt`` is (pitch, roll), ``band`` (low, high) heights."""
    if KERNEL == "numpy":
        return None
    ax, ay, az = rays
    size = ax.shape[0]
    out_x, out_y = np.empty(size), np.empty(size)
    # the range test in the image's own dtype, as numpy compares an array with a float
    limit = z.dtype.type(max_range)
    n = int(_numba.compiled(_depth_loops)(z, stride, ax, ay, az, lift, tilt[0], tilt[1],
                                          band[0], band[1], limit, offset[0], offset[1],
                                          out_x, out_y))
    return out_x[:n], out_y[:n]


def warm_up() -> None:
    """Compile (or load from the cache) both kernels now, on inputs of the types the checks
    pass (float64 geometry, a float32 depth image), so that the first controller tick of a
    wall-clock run does not wait the 0.5-5 s of it. Nothing happens without numba."""
    if KERNEL == "numpy":
        return
    pts = np.zeros(1)
    blocked(pts, pts, pts, pts, np.ones(1), pts, 0.1, 0.1)
    depth_points(np.ones((2, 2), np.float32), 1, (np.ones(4), np.zeros(4), np.zeros(4)), 0.3,
                 (0.0, 0.0), (0.0, 1.0), 5.0, (0.0, 0.0))
