"""Trimmed 2-D ICP from many starts at once, with the answers of one start at a time.

`wavego.route.register` aligns a node's view points with the live scan from a grid of starts
(9 per estimate), each up to 2 × ``iterations`` steps, and every step needs each view
point's nearest scan point. Run one start after the other with a `cKDTree.query` per step,
that was most of a closed-loop episode's wall time. Here the same steps cost less, and every
answer is the same to the bit (tests/route/test_register_exact.py keeps the plain algorithm
and compares):

* the starts advance in lock step (`icp_from`): each round looks up the poses of all of them
  at once, then takes one step of each;
* a step's outcome depends on the pose alone (same view, same scan), so a pose met before —
  two starts that fell into the same pose, a start that cycles — reuses its look-up and its
  step (`_Table`, and the step memo);
* `Nearest` answers a look-up as cKDTree does, point by point, but skips the tree where a
  certificate proves the answer (the nearest of a few scan points known to be near, by a
  margin) and computes the distance as cKDTree computes it; the rest go to the tree in one
  query (cKDTree answers each point on its own, whatever else is in the call);
* the arithmetic of each step is the one-start code's: the same selection of pairs, in the
  same order (`_steps`), the same fit (`fit_many`: the reductions on each start's own slice,
  only the elementwise operations over all starts at once), the same rotation (one BLAS
  product per pose, `transform_many`) and the same convergence test;
* where numba is installed, `wavego.route._icp_kernels` answers the look-ups (a uniform
  grid instead of the certificates and the tree, `GridNearest`) and the fit's reductions
  (`fit_sums`) in compiled loops, with the same answers (about half the time of a
  registration; docs/performance.md).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from wavego._angles import wrap
from wavego.route import _icp_kernels
from wavego.types import F64

Pose = tuple[float, float, float]
Intp = np.ndarray  # (…) np.intp

K = 8  # scan points kept per view point for the certificates
MARGIN = _icp_kernels.MARGIN  # m: one margin for the certificates and the compiled grid
_CONVERGED = 1e-4  # a step moving the pose less than this ends a phase


def transform_many(pts: F64, poses: list[Pose]) -> F64:
    """(R, n, 2): ``pts`` (n, 2; a body frame) seen from the frame in which that body sits at
    each of ``poses``. Per pose the arithmetic of ``pts @ [[c, s], [-s, c]] + [x, y]``: one
    stacked matmul is numpy calling the same BLAS product once per pose."""
    rot = np.array([[[c, s], [-s, c]] for c, s in
                    ((math.cos(yaw), math.sin(yaw)) for _, _, yaw in poses)])
    out: F64 = np.matmul(pts, rot) + np.array([[[x, y]] for x, y, _ in poses])
    return out


def fit_many(a: F64, b: F64, counts: list[int]) -> list[Pose]:
    """The rigid 2-D transform taking points ``a`` onto ``b`` (least squares), one per run of
    ``counts`` consecutive rows. Per run the arithmetic is that of one pair of (n, 2) arrays,
    ``ca = a.mean(axis=0)`` (ndarray.mean is np.add.reduce, then / n), ``aa = a - ca``, ``sxx
    = (aa[:, 0] * bb[:, 0] + aa[:, 1] * bb[:, 1]).sum()``: the reductions run on each run's
    own slice, only the elementwise operations on all rows at once."""
    n = np.array(counts)
    ends = np.cumsum(n).tolist()
    spans = list(zip([0, *ends[:-1]], ends, strict=True))
    ca = np.stack([np.add.reduce(a[i:j], axis=0) for i, j in spans]) / n[:, None]
    cb = np.stack([np.add.reduce(b[i:j], axis=0) for i, j in spans]) / n[:, None]
    aa, bb = a - np.repeat(ca, n, axis=0), b - np.repeat(cb, n, axis=0)
    pxx = aa[:, 0] * bb[:, 0] + aa[:, 1] * bb[:, 1]
    pxy = aa[:, 0] * bb[:, 1] - aa[:, 1] * bb[:, 0]
    sxx = [np.add.reduce(pxx[i:j]) for i, j in spans]
    sxy = [np.add.reduce(pxy[i:j]) for i, j in spans]
    return _poses(ca, cb, sxx, sxy)


def _poses(ca: F64, cb: F64, sxx: F64 | list[float], sxy: F64 | list[float]) -> list[Pose]:
    """`fit_many`'s transforms from its centroids (R, 2) and cross sums (R,)."""
    out: list[Pose] = []
    for r in range(len(ca)):
        yaw = math.atan2(float(sxy[r]), float(sxx[r]))
        c, s = math.cos(yaw), math.sin(yaw)
        a0, b0 = ca[r], cb[r]
        out.append((b0[0] - (c * a0[0] - s * a0[1]), b0[1] - (s * a0[0] + c * a0[1]), yaw))
    return out


class Nearest:
    """Nearest scan point (index, distance) of the moved view points of several starts, the
    answers of ``cKDTree(dst).query`` point by point; ``n_src`` view points per start.

    For each view point of each start (flat index ``start * n_src + point``) it keeps an
    anchor, the two scan points nearest to it and a bound below which no other scan point
    comes to it; and the origin, where the point was last looked up in the tree, its `K`
    nearest scan points there and the distance to the K-th. A point ``d`` from its anchor and
    ``e`` from its origin is answered, cheapest first, by
    (1) the nearer of the anchor's two, when it is nearer than the other one and than the
        bound less ``d``, each by more than `MARGIN`;
    (2) the nearest of the origin's K, when it is nearer than each other one and than the
        K-th distance less ``e``, each by more than `MARGIN` (the point becomes its anchor);
    (3) a K-nearest look-up (the point becomes its anchor and its origin);
    (4) a one-nearest look-up where (3) finds the nearest two within `MARGIN` of each other:
        which of two equidistant points cKDTree names depends on its search order.
    In (1) and (2) a distance is computed as cKDTree computes it, the square root of ``dx*dx
    + dy*dy``, scan point minus query point, x then y. A nearest certified by `MARGIN` is at
    least MARGIN² nearer, in squared distance, than any other scan point: so far above the
    rounding of cKDTree's search that it finds that same point."""

    def __init__(self, dst: F64, n_src: int, n_starts: int) -> None:
        self.tree = cKDTree(dst)
        self.dst_x, self.dst_y = dst[:, 0].copy(), dst[:, 1].copy()
        self.n_src = n_src
        self.k = K if len(dst) > K else 0  # 0: too few scan points to certify, look up all
        size = n_starts * n_src
        # nan: never looked up, so no test passes
        self.ax, self.ay = np.full(size, np.nan), np.full(size, np.nan)  # the anchors
        self.near = np.zeros((2, size), np.intp)  # the two scan points nearest the anchor
        self.third = np.full(size, np.nan)  # no other scan point is nearer the anchor
        self.ox, self.oy = np.full(size, np.nan), np.full(size, np.nan)  # the origins
        self.cand = np.zeros((K, size), np.intp)  # the K scan points nearest the origin
        self.kth = np.full(size, np.nan)  # no other scan point is nearer the origin
        self.fresh = np.ones(n_starts, bool)  # starts not looked up yet

    def query(self, slots: Intp, moved: F64) -> tuple[Intp, F64]:
        """``moved`` (R, n_src, 2): the view points of starts ``slots`` (R,), each start at most
        once; (R, n_src) indices and distances."""
        shape = moved.shape[:2]
        if not self.k:
            dist, idx = self.tree.query(moved.reshape(-1, 2))
            return np.asarray(idx).reshape(shape), np.asarray(dist).reshape(shape)
        flat = (slots[:, None] * self.n_src + np.arange(self.n_src)).ravel()
        qx, qy = moved[..., 0].ravel(), moved[..., 1].ravel()
        fresh = bool(self.fresh[slots].all())
        self.fresh[slots] = False
        if fresh:  # nothing to certify with yet: all to the tree
            idx, dist = np.empty(len(qx), np.intp), np.empty(len(qx))
            self._look_up(flat, qx, qy, np.arange(len(qx)), idx, dist)
            return idx.reshape(shape), dist.reshape(shape)
        idx, dist, ok = self._anchored(flat, qx, qy)
        todo = np.flatnonzero(~ok)
        if len(todo):
            todo = self._candidates(flat, todo, qx, qy, idx, dist)
        if len(todo):
            self._look_up(flat[todo], qx[todo], qy[todo], todo, idx, dist)
        return idx.reshape(shape), dist.reshape(shape)

    def _anchored(self, flat: Intp, qx: F64, qy: F64) -> tuple[Intp, F64, np.ndarray]:
        """(1): the nearer of each point's anchor's two, its distance, and whether certified."""
        dx, dy = qx - self.ax[flat], qy - self.ay[flat]
        moved_by = np.sqrt(dx * dx + dy * dy)
        two = np.take(self.near, flat, axis=1)  # (2, N)
        ex, ey = self.dst_x[two] - qx, self.dst_y[two] - qy
        f = np.sqrt(ex * ex + ey * ey)
        dist = f.min(axis=0)
        ok = np.minimum(f.max(axis=0), self.third[flat] - moved_by) - dist > MARGIN
        idx: Intp = np.where(f[1] < f[0], two[1], two[0])
        return idx, dist, ok

    def _candidates(self, flat: Intp, todo: Intp, qx: F64, qy: F64, idx: Intp, dist: F64
                    ) -> Intp:
        """(2) for the points ``todo``, which become their anchors where it answers; the
        rest."""
        f, px, py = flat[todo], qx[todo], qy[todo]
        cand = np.take(self.cand, f, axis=1)  # (K, n)
        dx, dy = self.dst_x[cand] - px, self.dst_y[cand] - py
        s = dx * dx + dy * dy
        best = np.sqrt(s.min(axis=0))
        close = s <= (best + MARGIN) ** 2  # the nearest, and any other within MARGIN of it
        ox, oy = px - self.ox[f], py - self.oy[f]
        kth = self.kth[f] - np.sqrt(ox * ox + oy * oy)  # no scan point but the K is nearer
        ok = (_count(close) == 1) & (kth - best > MARGIN)
        first = np.where(close, cand, -1).max(axis=0)  # the one close candidate where ok
        # the anchor's second: the next nearest candidate (where that is not unique, the
        # first twice, which (1) never certifies); the bound: the next after it, or the K-th
        rest = np.where(close, np.inf, s)
        second = rest.min(axis=0)
        at = rest == second
        unique = _count(at) == 1
        third = np.sqrt(np.where(unique, np.where(at, np.inf, rest).min(axis=0), second))
        g = f[ok]
        self.ax[g], self.ay[g] = px[ok], py[ok]
        self.near[0, g] = first[ok]
        self.near[1, g] = np.where(unique, np.where(at, cand, -1).max(axis=0), first)[ok]
        self.third[g] = np.minimum(third, kth)[ok]
        hit = todo[ok]
        idx[hit], dist[hit] = first[ok], best[ok]
        out: Intp = todo[~ok]
        return out

    def _look_up(self, f: Intp, px: F64, py: F64, where: Intp, idx: Intp, dist: F64
                 ) -> None:
        """(3) and (4) for the points (``px``, ``py``) (flat indices ``f``), written into
        ``idx``, ``dist`` at ``where``."""
        pts = np.stack([px, py], axis=1)
        dk, ik = self.tree.query(pts, k=self.k)
        self.ax[f], self.ay[f], self.ox[f], self.oy[f] = px, py, px, py
        self.near[:, f], self.third[f] = ik[:, :2].T, dk[:, 2]
        self.cand[:, f], self.kth[f] = ik.T, dk[:, -1]
        idx[where], dist[where] = ik[:, 0], dk[:, 0]
        tie = ~(dk[:, 1] - dk[:, 0] > MARGIN)
        if tie.any():
            d1, i1 = self.tree.query(np.compress(tie, pts, axis=0))
            idx[where[tie]], dist[where[tie]] = i1, d1


def _count(mask: np.ndarray) -> np.ndarray:
    """True entries per column of a (K, n) mask, K < 256."""
    out: np.ndarray = mask.view(np.uint8).sum(axis=0, dtype=np.uint8)
    return out


@dataclass
class _Start:
    """One start's place in its run: ``phase`` 0 trimmed, 1 refined, 2 scored, 3 done."""

    pose: Pose
    phase: int = 0
    steps: int = 0  # ICP steps taken in this phase
    share: float = 0.0
    key: bytes = b""  # the pose, bit for bit (-0.0 and 0.0 apart)

    def __post_init__(self) -> None:
        self.move(self.pose)

    def move(self, pose: Pose) -> None:
        self.pose, self.key = pose, struct.pack("3d", *pose)


class _Table:
    """The nearest scan point (index, squared distance) of each view point at each pose
    looked up so far: one row per pose, found by the pose's key."""

    def __init__(self, rows: int, n_src: int) -> None:
        self.idx = np.empty((rows, n_src), np.intp)
        self.d2 = np.empty((rows, n_src))
        self.row: dict[bytes, int] = {}

    def add(self, keys: list[bytes], idx: Intp, d2: F64) -> None:
        n = len(self.row)
        self.idx[n:n + len(keys)], self.d2[n:n + len(keys)] = idx, d2
        self.row.update((key, n + r) for r, key in enumerate(keys))


def icp_from(src: F64, dst: F64, starts: list[Pose], iterations: int, trim: float,
             inlier_m: float) -> list[tuple[float, Pose]]:
    """(inlier share, pose) of ICP of ``src`` onto ``dst`` from each of ``starts``, in their
    order. Per start: up to ``iterations`` steps on the closest ``trim`` share of pairs
    (trimmed: robust while far off), then up to ``iterations`` on every pair within 2
    ``inlier_m`` (refined: trimming alone can settle where the dropped share is the part that
    does not fit); a phase ends early once a step moves the pose less than 1e-4 (m + rad), a
    refinement with fewer than 3 pairs where it is. The share: of ``src`` points within
    ``inlier_m`` of a ``dst`` point at the final pose."""
    near: Nearest | _icp_kernels.GridNearest
    if _icp_kernels.KERNEL == "numba" and len(dst) > K:
        near = _icp_kernels.GridNearest(dst)
    else:
        near = Nearest(dst, len(src), len(starts))
    keep = max(3, round(trim * len(src)))
    table = _Table(len(starts) * (2 * iterations + 1), len(src))  # no start sees more poses
    stepped: dict[tuple[int, bytes], tuple[Pose, bool] | None] = {}  # (phase, pose) -> step
    runs = [_Start(p) for p in starts]
    live = list(range(len(runs)))
    while live:
        _look_up(near, table, src, [runs[s] for s in live], live)
        todo: dict[tuple[int, bytes], tuple[int, Pose, bool]] = {}  # -> row, pose, refine
        for s in live:
            run = runs[s]
            row = table.row[run.key]
            if run.phase == 2:
                run.share, run.phase = float(np.mean(table.d2[row] <= inlier_m ** 2)), 3
            elif (run.phase, run.key) not in stepped:
                todo[run.phase, run.key] = (row, run.pose, run.phase == 1)
        stepped.update(zip(todo, _steps(src, dst, table, list(todo.values()), keep, inlier_m),
                           strict=True))
        for s in live:
            run = runs[s]
            if run.phase < 2:
                out = stepped[run.phase, run.key]
                run.steps += 1
                if out is not None:
                    run.move(out[0])
                if out is None or out[1] or run.steps == iterations:
                    run.phase, run.steps = run.phase + 1, 0
        live = [s for s in live if runs[s].phase < 3]
    return [(r.share, r.pose) for r in runs]


def _look_up(near: Nearest | _icp_kernels.GridNearest, table: _Table, src: F64,
             runs: list[_Start], slots: list[int]) -> None:
    """Look up, in one query, the poses of ``runs`` (starts ``slots``) not in ``table``."""
    todo: dict[bytes, tuple[int, Pose]] = {}
    for run, slot in zip(runs, slots, strict=True):
        if run.key not in table.row and run.key not in todo:
            todo[run.key] = (slot, run.pose)
    if todo:
        moved = transform_many(src, [pose for _, pose in todo.values()])
        idx, dist = near.query(np.array([slot for slot, _ in todo.values()], np.intp), moved)
        table.add(list(todo), idx, dist ** 2)


def _steps(src: F64, dst: F64, table: _Table, todo: list[tuple[int, Pose, bool]], keep: int,
           inlier_m: float) -> list[tuple[Pose, bool] | None]:
    """One ICP step from each (table row, pose, refine) of ``todo``: the new pose and whether
    it converged; None when refining finds fewer than 3 pairs within 2 ``inlier_m`` (the
    phase ends where it is). The pairs, in the order one start at a time took them: the
    ``keep`` closest, ``np.argsort(d2)[:keep]`` (trimmed; a row of a 2-D argsort is that
    same sort), or every one within 2 ``inlier_m`` in index order (refined)."""
    fitted: list[int] = []  # entries of todo that take a step
    sel: list[Intp] = []  # the view point of each pair, entry after entry
    pair: list[Intp] = []  # and its scan point
    counts: list[int] = []
    trim = [r for r, t in enumerate(todo) if not t[2]]
    if trim:
        rows = [todo[r][0] for r in trim]
        order = np.argsort(table.d2[rows], axis=1)[:, :keep]
        sel.append(order.ravel())
        pair.append(np.take_along_axis(table.idx[rows], order, 1).ravel())
        fitted += trim
        counts += [order.shape[1]] * len(trim)
    refine = [r for r, t in enumerate(todo) if t[2]]
    if refine:
        rows = [todo[r][0] for r in refine]
        close = table.d2[rows] <= (2.0 * inlier_m) ** 2
        n = np.add.reduce(close, axis=1, dtype=np.intp).tolist()
        close &= (np.array(n) >= 3)[:, None]  # fewer than 3 pairs: no step
        sel.append(np.nonzero(close)[1])  # row by row, in index order
        pair.append(table.idx[rows][close])
        fitted += [r for r, c in zip(refine, n, strict=True) if c >= 3]
        counts += [c for c in n if c >= 3]
    out: list[tuple[Pose, bool] | None] = [None] * len(todo)
    if fitted:
        if _icp_kernels.KERNEL == "numba":
            fits = _poses(*_icp_kernels.fit_sums(src, dst, np.concatenate(sel),
                                                 np.concatenate(pair), counts))
        else:
            fits = fit_many(np.take(src, np.concatenate(sel), axis=0),
                            np.take(dst, np.concatenate(pair), axis=0), counts)
        for r, new in zip(fitted, fits, strict=True):
            pose = todo[r][1]
            step = math.hypot(new[0] - pose[0], new[1] - pose[1]) + abs(wrap(new[2] - pose[2]))
            out[r] = (new, step < _CONVERGED)
    return out
