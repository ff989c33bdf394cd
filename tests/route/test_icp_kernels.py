"""The compiled ICP loops answer exactly as cKDTree and numpy do, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from wavego.route import _icp_kernels as kernels
from wavego.route._icp import _poses, fit_many

needs_numba = pytest.mark.skipif(kernels.KERNEL != "numba", reason="numba is not installed")


def _scan(rng: np.random.Generator, kind: int) -> np.ndarray:
    """Scan points: random, on a lattice (exact ties), with duplicates, on one line, in a
    tight cluster, or two points."""
    n = int(rng.integers(9, 500))
    pts = rng.uniform(-5.0, 5.0, (n, 2)) * rng.uniform(0.01, 3.0)
    if kind == 1:
        pts = np.round(pts / 0.05) * 0.05
    elif kind == 2:
        pts = np.concatenate([pts, pts[: n // 3]])
    elif kind == 3:
        pts[:, 1] = 0.3
    elif kind == 4:
        pts = 1.0 + rng.normal(0.0, 1e-4, (n, 2))
    elif kind == 5:
        pts = pts[:2]
    return pts


@needs_numba
@pytest.mark.parametrize("kind", range(6))
def test_nearest_is_the_trees_answer(kind: int) -> None:
    """Index and distance equal to ``cKDTree.query``'s for queries near the scan, far
    outside its bounding box and midway between lattice points (exact ties)."""
    rng = np.random.default_rng(kind)
    for trial in range(60):
        scan = _scan(rng, kind)
        if trial % 3 == 0:
            q = rng.uniform(-20.0, 20.0, (300, 2))
        else:
            q = scan[rng.integers(len(scan), size=300)] + rng.normal(0.0, 0.05, (300, 2))
        if kind == 1:
            q = np.round(q / 0.025) * 0.025
        got_i, got_d = kernels.nearest(kernels.Grid(scan), q)
        want_d, want_i = cKDTree(scan).query(q)
        assert np.array_equal(got_i, want_i)
        assert got_d.tobytes() == np.asarray(want_d).tobytes()


@needs_numba
def test_a_far_away_nearest_is_found_across_empty_cells() -> None:
    """One point far from a dense cluster: a query beside it searches out to it."""
    rng = np.random.default_rng(3)
    scan = np.concatenate([rng.normal(0.0, 0.05, (300, 2)), [[8.0, 8.0]]])
    q = np.array([[7.0, 7.5], [9.0, 9.0], [4.0, 4.0], [0.0, 0.0]])
    got_i, got_d = kernels.nearest(kernels.Grid(scan), q)
    want_d, want_i = cKDTree(scan).query(q)
    assert got_i[0] == got_i[1] == 300
    assert np.array_equal(got_i, want_i)
    assert got_d.tobytes() == np.asarray(want_d).tobytes()


@needs_numba
def test_fit_sums_are_fit_manys_reductions() -> None:
    """Runs of 1 to 600 pairs (the pairwise sum's every branch: under 8, under 128, split
    in halves): centroids and cross sums equal to numpy's, so the poses are too."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        counts = [int(rng.integers(1, 600)) for _ in range(int(rng.integers(1, 10)))]
        src, dst = rng.normal(0.0, 3.0, (300, 2)), rng.normal(0.0, 3.0, (400, 2))
        sel = rng.integers(0, 300, sum(counts))
        pair = rng.integers(0, 400, sum(counts))
        a, b = np.take(src, sel, axis=0), np.take(dst, pair, axis=0)
        ends = np.cumsum(counts).tolist()
        spans = list(zip([0, *ends[:-1]], ends, strict=True))
        n = np.array(counts)
        ca = np.stack([np.add.reduce(a[i:j], axis=0) for i, j in spans]) / n[:, None]
        cb = np.stack([np.add.reduce(b[i:j], axis=0) for i, j in spans]) / n[:, None]
        aa, bb = a - np.repeat(ca, n, axis=0), b - np.repeat(cb, n, axis=0)
        pxx = aa[:, 0] * bb[:, 0] + aa[:, 1] * bb[:, 1]
        pxy = aa[:, 0] * bb[:, 1] - aa[:, 1] * bb[:, 0]
        want = (ca, cb, np.array([np.add.reduce(pxx[i:j]) for i, j in spans]),
                np.array([np.add.reduce(pxy[i:j]) for i, j in spans]))
        got = kernels.fit_sums(src, dst, sel, pair, counts)
        for g, w in zip(got, want, strict=True):
            assert g.tobytes() == w.tobytes()
        assert repr(_poses(*got)) == repr(fit_many(a, b, counts))
