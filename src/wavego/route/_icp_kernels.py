"""Compiled loops of the lock-step ICP (`wavego.route._icp`): nearest scan points and the fit.

Each gives, bit for bit, the answer of the numpy code it stands in for (tests/route/
test_icp_kernels.py compares them, and tests/route/test_register_exact.py compares the whole
registration with the one-start-at-a-time reference):

* `nearest` — each query point's nearest scan point (index, distance) as ``cKDTree.query``
  names it. The scan points are binned on a uniform grid; a query searches rings of cells
  around its own until no unsearched cell can hold a point nearer than the best found by
  more than `MARGIN`. A point whose two nearest lie within MARGIN of each other is flagged
  and answered by the tree itself (which of two equidistant points cKDTree names depends on
  its search order). Distances are computed as cKDTree computes them, the square root of
  ``dx*dx + dy*dy``.
* `fit_sums` — `_icp.fit_many`'s reductions: per run of pairs the centroids (numpy's
  ``np.add.reduce(·, axis=0)`` on an (n, 2) array adds the rows in order) and the two
  cross sums (numpy's ``np.add.reduce`` on a contiguous 1-D array is its pairwise sum:
  eight accumulators over blocks of at most 128, halves split at a multiple of 8), the
  elementwise products as numpy's separate multiply and add (no fused multiply-add).

Where numba is not installed (`KERNEL` "numpy") the callers run their numpy code instead.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from wavego import _numba
from wavego.types import F64

KERNEL = "numba" if _numba.available() else "numpy"  # which implementation runs
# m: how much closer a certified nearest is than any other scan point (here and in
# `_icp.Nearest`'s certificates); squared, 1e-10 m², still far above the rounding of any
# distance here (~1e-13 m² at 12 m), so a nearest certified by it is cKDTree's
MARGIN = 1e-5
_SLACK = 1e-9  # m taken off a ring's distance bound: the rounding of binning a point
_PER_CELL = 2.0  # scan points per cell of the bounding box, on average


class Grid:
    """Scan points ``dst`` (N, 2) binned on a uniform grid (CSR: cell -> its points)."""

    def __init__(self, dst: F64) -> None:
        self.x, self.y = np.ascontiguousarray(dst[:, 0]), np.ascontiguousarray(dst[:, 1])
        self.x0, self.y0 = float(self.x.min()), float(self.y.min())
        w, h = float(self.x.max()) - self.x0, float(self.y.max()) - self.y0
        self.h = max(math.sqrt(max(w * h, max(w, h) * 1e-3) * _PER_CELL / len(dst)), 1e-3)
        self.nx, self.ny = int(w / self.h) + 1, int(h / self.h) + 1
        cx = np.minimum(((self.x - self.x0) / self.h).astype(np.intp), self.nx - 1)
        cy = np.minimum(((self.y - self.y0) / self.h).astype(np.intp), self.ny - 1)
        cell = cx * self.ny + cy
        self.order = np.argsort(cell, kind="stable").astype(np.intp)
        self.start = np.searchsorted(cell[self.order],
                                     np.arange(self.nx * self.ny + 1)).astype(np.intp)
        self._dst = dst
        self._tree: cKDTree | None = None

    @property
    def tree(self) -> cKDTree:
        """The k-d tree of the same points, built on the first near-tie (few registrations
        meet one)."""
        if self._tree is None:
            self._tree = cKDTree(self._dst)
        return self._tree


def nearest(grid: Grid, pts: F64) -> tuple[np.ndarray, F64]:
    """(index, distance) of the scan point nearest each of ``pts`` (N, 2), cKDTree's
    answers."""
    q = np.ascontiguousarray(pts, np.float64)
    n = len(q)
    idx, dist = np.empty(n, np.intp), np.empty(n)
    tie = np.zeros(n, np.bool_)
    _numba.compiled(_nearest_loops)(q, grid.x, grid.y, grid.order, grid.start, grid.x0,
                                    grid.y0, grid.h, grid.nx, grid.ny, MARGIN, _SLACK, idx,
                                    dist, tie)
    if tie.any():
        where = np.flatnonzero(tie)
        d1, i1 = grid.tree.query(q[where])
        idx[where], dist[where] = i1, d1
    return idx, dist


class GridNearest:
    """`_icp.Nearest`'s interface on a `Grid`: the answers of ``cKDTree(dst).query``."""

    def __init__(self, dst: F64) -> None:
        self.grid = Grid(dst)

    def query(self, slots: np.ndarray, moved: F64) -> tuple[np.ndarray, F64]:
        """``moved`` (R, n_src, 2), one row per start of ``slots`` (unused: nothing is kept
        between calls); (R, n_src) indices and distances."""
        shape = moved.shape[:2]
        idx, dist = nearest(self.grid, moved.reshape(-1, 2))
        return idx.reshape(shape), dist.reshape(shape)


def _nearest_loops(q: F64, px: F64, py: F64, order: np.ndarray,
                   start: np.ndarray, x0: float, y0: float, h: float, nx: int, ny: int,
                   margin: float, slack: float, idx: np.ndarray, dist: F64,
                   tie: np.ndarray) -> None:
    """`nearest` as loops (what numba compiles): rings of cells around each query's own
    (clamped to the grid) until every cell not searched is further than the best by more
    than ``margin``; ``tie`` where the second nearest is within ``margin`` of the best."""
    for n in range(q.shape[0]):
        x, y = q[n, 0], q[n, 1]
        ci = min(max(math.floor((x - x0) / h), 0), nx - 1)
        cj = min(max(math.floor((y - y0) / h), 0), ny - 1)
        best, second, bi = math.inf, math.inf, -1  # squared distances
        r = 0
        while True:
            for i in range(max(ci - r, 0), min(ci + r, nx - 1) + 1):
                # the ring's first and last rows whole, the rows between at their two ends
                step = 1 if (i == ci - r or i == ci + r) else 2 * r
                for j in range(cj - r, cj + r + 1, step):
                    if j < 0 or j >= ny:
                        continue
                    cell = i * ny + j
                    for k in range(start[cell], start[cell + 1]):
                        p = order[k]
                        ex, ey = px[p] - x, py[p] - y
                        d = ex * ex + ey * ey
                        if d < best:
                            second, best, bi = best, d, p
                        elif d < second:
                            second = d
            # how near an unsearched cell comes: the query's distance to each side of the
            # square of cells searched (a side with no cell beyond it: none)
            bound = math.inf
            if ci - r > 0:
                bound = min(bound, x - (x0 + (ci - r) * h))
            if ci + r < nx - 1:
                bound = min(bound, x0 + (ci + r + 1) * h - x)
            if cj - r > 0:
                bound = min(bound, y - (y0 + (cj - r) * h))
            if cj + r < ny - 1:
                bound = min(bound, y0 + (cj + r + 1) * h - y)
            if bound - slack - math.sqrt(best) > margin:
                break
            r += 1
        # the square root is monotone and correctly rounded: the nearest's distance is the
        # root of its squared distance, as cKDTree computes it
        d1 = math.sqrt(best)
        idx[n], dist[n] = bi, d1
        tie[n] = not (math.sqrt(second) - d1 > margin)


def fit_sums(src: F64, dst: F64, sel: np.ndarray, pair: np.ndarray, counts: list[int]
             ) -> tuple[F64, F64, F64, F64]:
    """Per run of ``counts`` consecutive pairs (``src[sel]``, ``dst[pair]``): the centroids
    ca, cb (R, 2) and the sums sxx, sxy (R,) of `_icp.fit_many`, to the bit."""
    ends = np.cumsum(np.asarray(counts, np.intp))
    r = len(counts)
    ca, cb, sxx, sxy = np.empty((r, 2)), np.empty((r, 2)), np.empty(r), np.empty(r)
    total = int(ends[-1]) if r else 0
    _numba.compiled(_fit_loops)(src, dst, np.asarray(sel, np.intp), np.asarray(pair, np.intp),
                                ends, ca, cb, sxx, sxy, np.empty(total), np.empty(total),
                                np.empty(64, np.intp), np.empty(64, np.intp),
                                np.empty(64, np.intp), np.empty(64))
    return ca, cb, sxx, sxy


def _fit_loops(src: F64, dst: F64, sel: np.ndarray, pair: np.ndarray, ends: np.ndarray,
               ca: F64, cb: F64, sxx: F64, sxy: F64, pxx: F64, pxy: F64,
               st_lo: np.ndarray, st_n: np.ndarray, st_kind: np.ndarray, st_val: F64
               ) -> None:
    """`fit_sums` as loops; ``st_*``: the explicit stack of the pairwise sums."""
    lo = 0
    for r in range(ends.shape[0]):
        hi = ends[r]
        n = hi - lo
        a0, a1 = src[sel[lo], 0], src[sel[lo], 1]
        b0, b1 = dst[pair[lo], 0], dst[pair[lo], 1]
        for i in range(lo + 1, hi):
            a0 += src[sel[i], 0]
            a1 += src[sel[i], 1]
            b0 += dst[pair[i], 0]
            b1 += dst[pair[i], 1]
        a0, a1, b0, b1 = a0 / n, a1 / n, b0 / n, b1 / n
        ca[r, 0], ca[r, 1], cb[r, 0], cb[r, 1] = a0, a1, b0, b1
        for i in range(lo, hi):
            ax, ay = src[sel[i], 0] - a0, src[sel[i], 1] - a1
            bx, by = dst[pair[i], 0] - b0, dst[pair[i], 1] - b1
            pxx[i] = ax * bx + ay * by
            pxy[i] = ax * by - ay * bx
        for which in range(2):
            v = pxx if which == 0 else pxy
            # numpy's pairwise sum of v[lo:hi], its recursion on an explicit stack
            st_lo[0], st_n[0], st_kind[0] = lo, n, 0
            top, vals = 1, 0
            while top:
                top -= 1
                s_lo, s_n, kind = st_lo[top], st_n[top], st_kind[top]
                if kind == 1:  # both halves summed: add them, left + right
                    vals -= 1
                    st_val[vals - 1] = st_val[vals - 1] + st_val[vals]
                elif s_n < 8:
                    acc = -0.0
                    for i in range(s_lo, s_lo + s_n):
                        acc += v[i]
                    st_val[vals] = acc
                    vals += 1
                elif s_n <= 128:
                    q0, q1, q2, q3 = v[s_lo], v[s_lo + 1], v[s_lo + 2], v[s_lo + 3]
                    q4, q5, q6, q7 = v[s_lo + 4], v[s_lo + 5], v[s_lo + 6], v[s_lo + 7]
                    i = 8
                    while i < s_n - s_n % 8:
                        b = s_lo + i
                        q0 += v[b]
                        q1 += v[b + 1]
                        q2 += v[b + 2]
                        q3 += v[b + 3]
                        q4 += v[b + 4]
                        q5 += v[b + 5]
                        q6 += v[b + 6]
                        q7 += v[b + 7]
                        i += 8
                    acc = ((q0 + q1) + (q2 + q3)) + ((q4 + q5) + (q6 + q7))
                    while i < s_n:
                        acc += v[s_lo + i]
                        i += 1
                    st_val[vals] = acc
                    vals += 1
                else:
                    n2 = s_n // 2
                    n2 -= n2 % 8
                    # popped in reverse: the left half first, then the right, then the add
                    st_lo[top], st_n[top], st_kind[top] = 0, 0, 1
                    st_lo[top + 1], st_n[top + 1], st_kind[top + 1] = s_lo + n2, s_n - n2, 0
                    st_lo[top + 2], st_n[top + 2], st_kind[top + 2] = s_lo, n2, 0
                    top += 3
            if which == 0:
                sxx[r] = st_val[0]
            else:
                sxy[r] = st_val[0]
        lo = hi
