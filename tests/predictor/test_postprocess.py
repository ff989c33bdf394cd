"""The vectorised drive and posture post-processing is the per-step loop it replaced."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wavego.predictor.inference import _limited
from wavego.robot_spec import DEFAULT_ROBOT, MODES


def _loop(act: np.ndarray, mode_ids: np.ndarray, now: int, height: float,
          snap: float) -> tuple[np.ndarray, np.ndarray]:
    """`to_prediction`'s per-step loop as it was (ModeLimits.clip one step at a time)."""
    drive, posture = np.zeros((len(mode_ids), 3)), np.zeros(len(mode_ids))
    for j, i in enumerate(mode_ids):
        m = MODES[int(i)]
        lim = DEFAULT_ROBOT.limits[m]
        drive[j] = lim.clip((float(act[j, 0]), float(act[j, 1]), float(act[j, 2])))
        p = float(act[j, 3])
        if m != MODES[now]:
            posture[j] = lim.nominal_height
        elif abs(p - height) <= snap:
            posture[j] = height
        else:
            posture[j] = min(max(p, lim.height[0]), lim.height[1])
    return drive, posture


# drives well past every mode's limits, heights around and beyond the admissible ones,
# exact zeros of both signs, the limits themselves and NaN
_VALUE = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, -0.0, 0.6, -0.6, 0.34, 0.2]),
                   st.just(float("nan")))


@settings(max_examples=200, deadline=None)
@given(values=st.lists(_VALUE, min_size=64, max_size=64),
       modes=st.lists(st.integers(0, len(MODES) - 1), min_size=16, max_size=16),
       now=st.integers(0, len(MODES) - 1), height=st.floats(0.1, 0.5))
def test_vectorised_limits_are_the_loop_bit_for_bit(values: list[float], modes: list[int],
                                                    now: int, height: float) -> None:
    act = np.array(values).reshape(16, 4)
    ids = np.array(modes)
    drive, posture = _limited(act, ids, now, height, DEFAULT_ROBOT, 0.03)
    want_drive, want_posture = _loop(act, ids, now, height, 0.03)
    assert drive.tobytes() == want_drive.tobytes()
    assert posture.tobytes() == want_posture.tobytes()
