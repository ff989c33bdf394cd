"""The report's figures stay readable with degenerate data: all SR 0, identical curves, none."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.image import imread

from wavego.eval import figures


def _ink(path: Path) -> float:
    """Share of pixels that are not white (the PNG was drawn, not blank)."""
    img = imread(path)[..., :3]
    return float(np.mean(np.any(img < 0.95, axis=-1)))


def test_sr_axis_spans_0_to_100_when_every_sr_is_0(tmp_path: Path) -> None:
    pts = [("learned", 0.0, 0.0), ("nwm_cem", 0.0, 0.0), ("expert", 3.5, 0.0)]
    drawn = figures.sr_vs_replans(pts, tmp_path / "sr.png")
    lo, hi = drawn.ylims[0]
    assert lo <= 0 and hi >= 100 and hi - lo < 110
    # methods on the same point are named as such in the legend, not by piled-up labels
    assert drawn.labels[0] == ("learned", "nwm_cem (identical to learned)", "expert")
    assert _ink(drawn.path) > 0.01


def test_reaction_cdf_names_a_curve_hidden_under_another(tmp_path: Path) -> None:
    lat = [0.2, 0.3, 0.3, 0.5]
    drawn = figures.reaction_cdf([("fixed8", lat), ("adaptive", list(reversed(lat))),
                                  ("fixed1", [0.1, 0.4]), ("none", [])], tmp_path / "cdf.png")
    assert drawn.labels[0] == ("fixed8", "adaptive (identical to fixed8)", "fixed1")
    assert drawn.ylims[0] == (0.0, 1.05)


def test_figures_with_no_data_say_so(tmp_path: Path) -> None:
    for drawn in (figures.sr_vs_replans([], tmp_path / "a.png"),
                  figures.reaction_cdf([("x", [])], tmp_path / "b.png"),
                  figures.stopping([], [], tmp_path / "c.png")):
        assert drawn.path.is_file() and all(not ls for ls in drawn.labels)
        assert _ink(drawn.path) > 0.005


def test_stopping_marks_identical_cancellation_lines(tmp_path: Path) -> None:
    settling = [{"commanded": v, "trace": [[0.0, v], [0.5, 0.0]], "settling_s": 0.5}
                for v in (0.5, 1.0)]
    cancel = [{"interruption": i, "k": k, "mean_s": 0.3} for i in (True, False) for k in (1, 8)]
    drawn = figures.stopping(settling, cancel, tmp_path / "s.png")
    assert drawn.labels[0] == ("0.50 m/s", "1.00 m/s")
    assert drawn.labels[2] == ("interruption", "wait for prefix end (identical to interruption)")


def test_mark_identical_compares_values_not_names() -> None:
    a, b = np.array([1.0, np.nan]), np.array([1.0, np.nan])
    assert figures.mark_identical([("a", a), ("b", b), ("c", np.array([1.0]))]) == \
        ["a", "b (identical to a)", "c"]
