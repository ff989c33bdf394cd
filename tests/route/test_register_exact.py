"""The lock-step ICP of `wavego.route._icp` gives the answers of the plain algorithm to the bit.

`_reference_register` below is registration as it was written before the ICP was batched:
one start after the other, one `cKDTree.query` per step. On a few hundred random cases —
rooms seen from drifted poses, scans with clutter, lattices whose distances tie exactly,
duplicated scan points, scans too small for certificates, varied settings — `register`
returns exactly what it returns (same floats, same types), and so does every start of the
ICP, not only the one `register` keeps.
"""

from __future__ import annotations

import math
import struct
from dataclasses import astuple
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree

from wavego._angles import wrap
from wavego.route import _icp_kernels
from wavego.route._icp import K, Nearest, icp_from
from wavego.route.register import (
    RegisterConfig,
    Registration,
    register,
    spread,
    support_spread,
)

Pose = tuple[float, float, float]


# ---- the reference: registration as written before the batched ICP, one start at a time ----

def _transform(pts: np.ndarray, pose: Pose) -> np.ndarray:
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    out: np.ndarray = pts @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return out


def _nearest(src: np.ndarray, tree: cKDTree) -> tuple[np.ndarray, np.ndarray]:
    dist, idx = tree.query(src)
    return np.asarray(idx), np.asarray(dist) ** 2


def _fit(a: np.ndarray, b: np.ndarray) -> Pose:
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    aa, bb = a - ca, b - cb
    sxx = float((aa[:, 0] * bb[:, 0] + aa[:, 1] * bb[:, 1]).sum())
    sxy = float((aa[:, 0] * bb[:, 1] - aa[:, 1] * bb[:, 0]).sum())
    yaw = math.atan2(sxy, sxx)
    c, s = math.cos(yaw), math.sin(yaw)
    tx = cb[0] - (c * ca[0] - s * ca[1])
    ty = cb[1] - (s * ca[0] + c * ca[1])
    return (tx, ty, yaw)


def _icp(src: np.ndarray, dst: np.ndarray, tree: cKDTree, start: Pose,
         config: RegisterConfig) -> tuple[Pose, float]:
    pose = start
    keep = max(3, round(config.trim * len(src)))
    for refine in (False, True):
        for _ in range(config.iterations):
            moved = _transform(src, pose)
            idx, d2 = _nearest(moved, tree)
            if refine:
                sel = np.flatnonzero(d2 <= (2.0 * config.inlier_m) ** 2)
                if len(sel) < 3:
                    break
            else:
                sel = np.argsort(d2)[:keep]
            new = _fit(src[sel], dst[idx[sel]])
            step = math.hypot(new[0] - pose[0], new[1] - pose[1]) + abs(wrap(new[2] - pose[2]))
            pose = new
            if step < 1e-4:
                break
    _, d2 = _nearest(_transform(src, pose), tree)
    return pose, float(np.mean(d2 <= config.inlier_m ** 2))


def _starts(estimate: Pose, alternatives: tuple[Pose, ...], config: RegisterConfig
            ) -> list[Pose]:
    g, gy = config.search_xy, config.search_yaw
    grid = [(ox, oy, dyaw) for dyaw in ((0.0,) if gy == 0 else (0.0, -gy, gy))
            for ox in (0.0, -g, g) for oy in (0.0, -g, g)]
    one = [(0.0, 0.0, 0.0)]  # an alternative: its own pose alone, unless alternative_grid
    return [(ex + ox, ey + oy, eyaw + dyaw)
            for i, (ex, ey, eyaw) in enumerate((estimate, *alternatives))
            for ox, oy, dyaw in (grid if i == 0 or config.alternative_grid else one)]


def _reference_icp(node: np.ndarray, scan: np.ndarray, starts: list[Pose],
                   config: RegisterConfig) -> list[tuple[float, Pose]]:
    tree = cKDTree(scan)
    out = []
    for start in starts:
        pose, share = _icp(node, scan, tree, start, config)
        out.append((share, pose))
    return out


def _reference_register(node: np.ndarray, scan: np.ndarray, estimate: Pose,
                        config: RegisterConfig, alternatives: tuple[Pose, ...] = (),
                        results: list[tuple[float, Pose]] | None = None
                        ) -> Registration | None:
    """`register` as it was (``results``: `_reference_icp`'s for its starts, when known)."""
    if len(node) < config.min_points or len(scan) < config.min_points:
        return None
    if spread(node) < config.min_spread:
        return None
    weak = support_spread(node, config) < config.min_spread
    if results is None:
        results = _reference_icp(node, scan, _starts(estimate, alternatives, config), config)
    results = sorted(results, key=lambda r: -r[0])
    best_share, best = results[0]
    if best_share < config.min_inlier_share:
        return None
    seeds = (estimate, *alternatives)
    shifts = [math.hypot(best[0] - e[0], best[1] - e[1]) for e in seeds]
    shift = min(shifts)
    if shift > config.max_shift or (weak and shift > config.ambiguity_m):
        return None
    nearest = seeds[shifts.index(shift)]
    if weak and config.weak_max_turn is not None \
            and abs(math.remainder(best[2] - nearest[2], math.tau)) > config.weak_max_turn:
        return None
    for share, pose in results[1:]:
        if share < best_share - config.ambiguity_share:
            break
        if math.hypot(pose[0] - best[0], pose[1] - best[1]) > config.ambiguity_m:
            return None
    return Registration(best[0], best[1], wrap(best[2]), best_share, len(node), weak)


# ---- random cases ----

def _bits(value: Any) -> Any:
    """A value with every float as (type, bit pattern): equal only when identical."""
    if isinstance(value, tuple | list):
        return tuple(_bits(v) for v in value)
    if isinstance(value, float):  # np.float64 included
        return (type(value).__name__, struct.pack("d", value))
    return (type(value).__name__, value)


def _walls(rng: np.random.Generator, n_walls: int, spacing: float) -> np.ndarray:
    """Points along a few random walls: a room corner, a pillar, a corridor side."""
    parts = []
    for _ in range(n_walls):
        a = rng.uniform(-3.0, 3.0, 2)
        b = a + rng.uniform(-2.0, 2.0, 2)
        n = max(2, int(np.hypot(*(b - a)) / spacing))
        t = np.linspace(0.0, 1.0, n)[:, None]
        parts.append(a + t * (b - a))
    return np.concatenate(parts)


def _case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, Pose,
                                             tuple[Pose, ...], RegisterConfig]:
    """A node's view points and a scan of the same walls from elsewhere, an estimate off by
    up to 0.5 m, 0.2 rad, maybe an alternative, and settings around the defaults."""
    kind = int(rng.integers(4))
    world = _walls(rng, int(rng.integers(1, 5)), float(rng.uniform(0.02, 0.08)))
    if kind == 0:  # a lattice: many distances tie exactly, and argsort has ties to order
        world = np.unique(np.round(world / 0.05) * 0.05, axis=0)
    node = world[rng.permutation(len(world))[:int(rng.integers(5, 150))]]
    node = node + rng.normal(0.0, float(rng.choice([0.0, 0.005, 0.02])), node.shape)
    true = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)))
    if kind == 0:
        true = (0.25, -0.5, 0.0)
    scan = _transform(world, true)
    if kind == 1:  # clutter the node's view does not have
        scan = np.concatenate([scan, rng.uniform(-5, 5, (int(rng.integers(1, 80)), 2))])
    if kind == 2:  # duplicated scan points
        scan = np.concatenate([scan, scan[rng.random(len(scan)) < 0.2]])
    if rng.random() < 0.15:  # too few scan points for certificates
        scan = scan[rng.permutation(len(scan))[:int(rng.integers(3, K + 2))]]
    scan = scan[rng.permutation(len(scan))]
    estimate = (true[0] + float(rng.uniform(-0.5, 0.5)), true[1] + float(rng.uniform(-0.5, 0.5)),
                true[2] + float(rng.uniform(-0.2, 0.2)))
    if kind == 0:
        estimate = (0.0, 0.0, 0.0)
    alternatives = ((true[0] + 0.1, true[1], true[2]),) if rng.random() < 0.3 else ()
    config = RegisterConfig(
        iterations=int(rng.choice([1, 3, 25, 25])), trim=float(rng.choice([0.5, 0.8, 1.0])),
        inlier_m=float(rng.choice([0.03, 0.06, 0.2])), min_points=int(rng.choice([3, 30])),
        search_yaw=float(rng.choice([0.0, 0.0, 0.1])), min_spread=0.01,
        min_inlier_share=float(rng.choice([0.3, 0.8])),
        alternative_grid=bool(rng.random() < 0.5))
    return node, scan, estimate, alternatives, config


KERNELS = ["numpy"] + (["numba"] if _icp_kernels.KERNEL == "numba" else [])


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("seed", range(6))
def test_register_equals_the_one_start_at_a_time_reference(seed: int, kernel: str,
                                                           monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    """Every start's (share, pose) and `register`'s answer, bit for bit (50 cases a seed),
    with the numpy look-ups and fit and with the compiled ones."""
    monkeypatch.setattr(_icp_kernels, "KERNEL", kernel)
    rng = np.random.default_rng(seed)
    for _ in range(50):
        node, scan, estimate, alternatives, config = _case(rng)
        starts = _starts(estimate, alternatives, config)
        want = _reference_icp(node, scan, starts, config)
        got = icp_from(node, scan, starts, config.iterations, config.trim, config.inlier_m)
        assert _bits(got) == _bits(want)
        match = register(node, scan, estimate, config, alternatives)
        expected = _reference_register(node, scan, estimate, config, alternatives, want)
        assert (match is None) == (expected is None)
        if match is not None and expected is not None:
            assert _bits(astuple(match)) == _bits(astuple(expected))


def test_nearest_answers_what_the_tree_answers_point_by_point() -> None:
    """Points drifting in small and large steps, on a lattice (exact ties) and off it,
    against a scan with duplicates: index and distance equal to cKDTree's, every step."""
    rng = np.random.default_rng(7)
    for trial in range(40):
        scan = _walls(rng, 3, 0.03)
        if trial % 2:
            scan = np.round(scan / 0.05) * 0.05
            scan = np.concatenate([scan, scan[:10]])
        tree = cKDTree(scan)
        n_starts, n_src = 3, 60
        near = Nearest(scan, n_src, n_starts)
        pts = scan[rng.integers(len(scan), size=(n_starts, n_src))]
        pts = pts + rng.normal(0.0, 0.05, pts.shape)
        if trial % 2:
            pts = np.round(pts / 0.025) * 0.025  # midway between lattice points: ties
        for _ in range(12):
            slots = np.flatnonzero(rng.random(n_starts) < 0.8)
            if not len(slots):
                continue
            idx, dist = near.query(slots, pts[slots])
            want_d, want_i = tree.query(pts[slots].reshape(-1, 2))
            assert np.array_equal(idx.ravel(), want_i)
            assert np.array_equal(dist.ravel(), want_d)
            step = rng.normal(0.0, float(rng.choice([1e-4, 3e-3, 0.05])), pts.shape)
            pts = pts + (np.round(step / 0.025) * 0.025 if trial % 2 else step)
