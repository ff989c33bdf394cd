"""Claims are judged from the tables, and the report writes every file it promises."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wavego.eval.report import Results, write_report


def _rows(suite: str, method: str, n_success: int, coll: int, replans: int,
          lat: float, n: int = 6) -> list[dict[str, Any]]:
    return [{"episode_id": f"{suite}-{i:04d}", "suite": suite, "method": method,
             "success": i < n_success, "spl": 0.9 if i < n_success else 0.0,
             "path_length": 5.0, "collisions": coll if i == 0 else 0, "replans": replans,
             "latencies": [lat], "cmd_variation": 0.1, "cmd_samples": 10,
             "reaction_events": 1, "reaction_unanswered": 0, "reaction_preempted": 0,
             "reaction_contact": 0, "transitions_dispatched": 1,
             "transitions_failed": 0, "transitions_rejected": 1, "completion_time": 20.0,
             "deadlock": False, "timed_out": False, "sim_s": 30.0, "selection_rounds": 9,
             "k_selected": {"8": 9}, "wall_s": 1.0} for i in range(n)]


def test_report_marks_claims_and_writes_files(tmp_path: Path) -> None:
    rows = {}
    for s in ("id", "scene_ood", "dynamic_ood"):
        rows[(s, "wavego")] = _rows(s, "wavego", 5, 1, 20, 0.1)
        rows[(s, "navwam")] = _rows(s, "navwam", 4 if s == "dynamic_ood" else 5, 2, 30, 0.3)
    res = Results(rows=rows, not_run={"nwm_cem": "checkpoint missing"}, settling=[
        {"commanded": 0.5, "settling_s": 0.6, "speed_at_zero": 0.5, "trace": [[0.0, 0.5]]}],
        cancellation=[], cancellation_summary=[], long_episode=None, calibration=None,
        sizes={"episodes": 6, "probes": 0, "goals": 1}, n_boot=20)
    report = write_report(res, tmp_path, "# test")
    text = report.read_text()
    for name in ("episodes.csv", "main_results.tex", "ablations.tex", "stopping.png",
                 "reaction_cdf.png", "success_vs_replans.png"):
        assert (tmp_path / name).is_file(), name
    # claim 1 fails (equal SR in ID), claim 3 holds (fewer collisions, SR not lower),
    # claim 8 has no probes, claim 4 lacks its runs
    assert "1. **does not hold**" in text
    assert "3. **holds**" in text
    assert "8. **cannot be judged**" in text and "4. **cannot be judged**" in text
    assert "not run" in text and "Missing: no calibration report" in text
    assert (tmp_path / "episodes.csv").read_text().count("\n") == 1 + 36


def test_each_claim_states_its_tests_and_their_holm_adjusted_p(tmp_path: Path) -> None:
    from wavego.eval.report import ALPHA, Claim, _Table, judge_claims

    rows = {}
    for s in ("id", "scene_ood", "dynamic_ood"):
        rows[(s, "wavego")] = _rows(s, "wavego", 5, 1, 20, 0.1)
        rows[(s, "navwam")] = _rows(s, "navwam", 2, 2, 30, 0.3)
    res = Results(rows=rows, not_run={}, settling=[], cancellation=[],
                  cancellation_summary=[], long_episode=None, calibration=None,
                  sizes={"episodes": 6, "probes": 0, "goals": 1}, n_boot=20)
    claims = judge_claims(_Table(res))
    # claim 1: SR on three suites (McNemar each) and ID SPL (paired bootstrap) → 4 tests;
    # 6 paired episodes cannot make 3 discordant pairs significant after Holm
    c1 = claims[0]
    assert c1.verdict == "holds" and c1.comparisons == 4
    assert c1.holm_max_p is not None and c1.holm_max_p > ALPHA and c1.significant is False
    assert claims[2].comparisons == 0 and claims[2].significant is None  # pooled estimates
    text = write_report(res, tmp_path).read_text()
    assert "4 paired test(s), a conjunction: largest Holm-adjusted p = " in text
    assert "no paired test" in text
    assert Claim(9, "x", "holds", "", 2, 0.01).significant is True


def test_the_ceiling_row_and_replans_per_minute(tmp_path: Path) -> None:
    from wavego.eval.metrics import aggregate
    from wavego.eval.reproduce import plan

    rows = {(s, "wavego"): _rows(s, "wavego", 5, 1, 20, 0.1) for s in ("id", "scene_ood")}
    rows[("id", "oracle")] = _rows("id", "oracle", 6, 0, 10, 0.1)
    res = Results(rows=rows, not_run={}, settling=[], cancellation=[],
                  cancellation_summary=[], long_episode=None, calibration=None,
                  sizes={"episodes": 6, "probes": 0, "goals": 1}, n_boot=20)
    text = write_report(res, tmp_path).read_text()
    ceiling = [ln for ln in text.splitlines() if ln.startswith("| *ceiling:")]
    assert len(ceiling) == 1 and "100.0" in ceiling[0]  # id SR of the reference predictor
    # the claims never compare against it: claim 1 still names only the compared methods
    assert "oracle" not in text.split("## The claims of BENCHMARK.md")[1].split("## Figures")[0]
    # 20 replans in 30 simulated seconds per episode: 40 per minute; 20 per 5 m: 400 / 100 m
    agg = aggregate(rows[("id", "wavego")])
    assert agg["replans_min"] == 40.0 and agg["replans_100m"] == 400.0
    assert "Replans/min" in text
    assert [r for r in plan() if r[1] == "oracle"] == [
        ("id", "oracle"), ("scene_ood", "oracle"), ("dynamic_ood", "oracle")]


def test_the_image_goal_setting_has_its_own_table_and_no_claim(tmp_path: Path) -> None:
    from wavego.eval.reproduce import FULL, QUICK, image_plan

    rows = {(s, "wavego"): _rows(s, "wavego", 5, 1, 20, 0.1) for s in ("id", "scene_ood")}
    image = {(s, "wavego"): _rows(s, "wavego", 0, 0, 20, 0.1, n=3) for s in ("id", "scene_ood")}
    def results(**extra: Any) -> Results:
        return Results(rows=rows, not_run={}, settling=[], cancellation=[],
                       cancellation_summary=[], long_episode=None, calibration=None,
                       sizes={"episodes": 6, "probes": 0, "goals": 1}, n_boot=20, **extra)

    assert "image-goal setting" not in write_report(results(), tmp_path / "a").read_text()
    text = write_report(results(image_rows=image), tmp_path / "b").read_text()
    section = text.split("## Table main-results, image-goal setting (no route memory)")[1]
    section = section.split("## The claims")[0]
    assert "the first 3 episodes of each suite" in section
    wavego = [ln for ln in section.splitlines() if ln.startswith("| WAVE-Go")]
    assert len(wavego) == 1 and wavego[0].split("|")[2].strip().startswith("0.0")
    main = text.split("## Table main-results\n")[1].split("##")[0]
    assert next(ln for ln in main.splitlines() if ln.startswith("| WAVE-Go")).split(
        "|")[2].strip().startswith("83.3")  # the route rows stay the route rows
    assert (tmp_path / "b" / "main_results_image.tex").is_file()
    assert image_plan() and all(m != "oracle" for _, m in image_plan())
    assert FULL.image_episodes >= 1 and QUICK.image_episodes >= 1
