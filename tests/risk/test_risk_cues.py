"""Cues come only from information available at t; each cue responds to what it measures."""

from __future__ import annotations

import numpy as np
from risk_helpers import observation, prediction, ring_scan

from wavego.risk.cues import SCALAR_CUES, STEP_CUES, CueTracker, compute_cues, remember
from wavego.robot_spec import Mode
from wavego.types import Observation

S = {n: i for i, n in enumerate(STEP_CUES)}
C = {n: i for i, n in enumerate(SCALAR_CUES)}


def _stream(discs_at: list[list[tuple[float, float, float]]]) -> list[Observation]:
    """Observations every 0.2 s, the robot still, obstacles as scripted per step."""
    return [observation(0.2 * (i + 1), ring_scan(d)) for i, d in enumerate(discs_at)]


def test_cues_at_t_do_not_change_when_future_data_changes() -> None:
    scene = [[(2.0, 0.0, 0.3)]] * 6
    future = scene[:3] + [[(0.6, 0.0, 0.3), (1.0, 1.0, 0.2)]] * 3  # obstacles appear later
    shifted = scene[:3] + [[(3.0, -1.0, 0.4)]] * 3
    runs = []
    for stream in (scene, future, shifted):
        obs = _stream(stream)
        tracker = CueTracker()
        runs.append([tracker(o, prediction(o.t, vx=0.4 + 0.1 * i)) for i, o in enumerate(obs)])
    for i in range(3):  # up to and including t = step 3: identical
        for other in runs[1:]:
            np.testing.assert_array_equal(runs[0][i].step, other[i].step)
            np.testing.assert_array_equal(runs[0][i].scalar, other[i].scalar)
    # ... and the test can fail: the changed future does change the later cues
    assert not np.array_equal(runs[0][3].step, runs[1][3].step)


def test_compute_cues_is_a_pure_function_of_its_inputs() -> None:
    obs = observation(1.0, ring_scan([(1.5, 0.0, 0.3)]))
    pred = prediction(1.0)
    mem = remember(observation(0.8, ring_scan([(1.5, 0.0, 0.3)])))
    a, b = compute_cues(obs, pred, mem), compute_cues(obs, pred, mem)
    np.testing.assert_array_equal(a.step, b.step)
    np.testing.assert_array_equal(a.scalar, b.scalar)


def test_proximity_follows_the_predicted_motion_towards_an_obstacle() -> None:
    obs = observation(1.0, ring_scan([(1.5, 0.0, 0.2)]))
    ahead = compute_cues(obs, prediction(1.0, vx=0.8), None).step[:, S["gap"]]
    still = compute_cues(obs, prediction(1.0, vx=0.0), None).step[:, S["gap"]]
    assert np.all(np.diff(ahead) <= 1e-9) and ahead[-1] < 0.0 < still[-1]  # drives into it
    np.testing.assert_allclose(still, still[0])
    assert abs(still[0] - (1.3 - 0.35)) < 0.05  # disc edge minus the half length


def test_dynamic_cue_sees_a_moved_obstacle_but_not_a_static_scene() -> None:
    before = observation(0.8, ring_scan([(1.5, 0.0, 0.3)]))
    static = observation(1.0, ring_scan([(1.5, 0.0, 0.3)]))
    moved = observation(1.0, ring_scan([(1.5, 0.6, 0.3)]))
    mem = remember(before)
    pred = prediction(1.0, vx=0.0)
    assert compute_cues(static, pred, mem).scalar[C["dynamic"]] < 0.02
    assert compute_cues(moved, pred, mem).scalar[C["dynamic"]] > 0.3
    none = compute_cues(moved, pred, None).scalar
    assert none[C["dynamic"]] == 0.0 and none[C["dynamic_known"]] == 0.0


def test_mode_status_and_sensor_age() -> None:
    obs = observation(1.0, ring_scan([]), lidar_age=0.09)
    pred = prediction(1.0)
    crouch = list(pred.mode)
    crouch[5:] = [Mode.CROUCH] * 11
    from dataclasses import replace

    pending = compute_cues(obs, replace(pred, mode=tuple(crouch)), None).step[:, S["event"]]
    assert pending[:5].sum() == 0 and pending[5:].min() == 1
    wrong = compute_cues(obs, replace(pred, assumed_mode=Mode.WALK), None).scalar
    assert wrong[C["mismatch"]] == 1.0
    assert abs(compute_cues(obs, pred, None).scalar[C["lidar_age"]] - 0.09) < 1e-9


def test_tracker_compares_with_a_strictly_older_scan() -> None:
    tracker = CueTracker()
    first = observation(0.8, ring_scan([(1.5, 0.0, 0.3)]))
    moved = observation(1.0, ring_scan([(1.5, 0.6, 0.3)]))
    tracker(first, prediction(0.8, vx=0.0))
    a = tracker(moved, prediction(1.0, vx=0.0)).scalar[C["dynamic"]]
    b = tracker(moved, prediction(1.0, vx=0.0)).scalar[C["dynamic"]]  # same scan again
    assert a > 0.3 and a == b


def test_unexplained_returns_are_those_of_the_full_distance_matrix() -> None:
    """The k-d tree shortcut of the scene-change cue answers as the (P, Q) np.hypot matrix:
    random clouds, lattices whose distances fall exactly on the threshold, and points whose
    match lies at the threshold to within rounding (the tree's distance alone gets about
    2 % of those wrong)."""
    from wavego.risk.cues import _unexplained

    rng = np.random.default_rng(0)
    thr = 0.15
    for trial in range(300):
        p = rng.uniform(-3.0, 3.0, (int(rng.integers(1, 300)), 2))
        q = p[rng.permutation(len(p))] + rng.normal(0.0, float(rng.choice([0.02, 0.15, 1.0])),
                                                   p.shape)
        if trial % 3 == 0:  # on a 0.05 m lattice: distances of exactly 0.15 m
            p, q = np.round(p / 0.05) * 0.05, np.round(q / 0.05) * 0.05
        if trial % 3 == 1:  # each point's match at the threshold, give or take an ulp:
            a = rng.uniform(0.0, 2.0 * np.pi, len(p))  # where the tree's distance and
            q = p + thr * np.stack([np.cos(a), np.sin(a)], axis=1)  # np.hypot disagree
        q = q[: int(rng.integers(1, len(q) + 1))]
        want = np.hypot(p[:, 0][:, None] - q[:, 0][None, :],
                        p[:, 1][:, None] - q[:, 1][None, :]).min(axis=1) > thr
        got = _unexplained(p[:, 0].copy(), p[:, 1].copy(), q[:, 0].copy(), q[:, 1].copy(), thr)
        assert np.array_equal(got, want)
