"""Every metric of the paper (§Navigation metrics, §Execution metrics), per episode and over a
set of episodes.

Per episode, `episode_row` flattens a `run_episode` result (ground truth from the env) and its
audit log into one JSON-ready row. Over episodes, `aggregate` computes:

- SR and SPL (eq:spl) in percent; failed episodes count 0 in both;
- collisions per 100 m = 100 · ΣC_i / Σl_i over all episodes, failed ones included;
- replans per 100 m = 100 · Σ(predictor calls, discarded ones too) / Σl_i, and per minute
  of simulated time = 60 · Σ(predictor calls) / Σ(simulated seconds): a robot that barely
  moves has a huge rate per 100 m, not per minute, so the pair tells "replans often" from
  "does not travel";
- command variation (eq:command-variation): the mean over episodes of the per-episode mean
  second difference of the drive command, sampled every Δt = one command step (0.1 s) from
  the published commands (zero-order hold; a stop or non-drive command is a zero drive),
  each channel divided by its common command limit (the largest |bound| over the modes);
- reaction latency p95 over the pooled latencies of every episode (invalidation judged by the
  evaluator from ground truth, `wavego.eval.reaction`): a cancellation that dropped commands
  ground truth calls invalid before any reading showed it is pre-empted, latency 0
  (``reaction_preempted`` of them); events never answered are counted apart
  (``reaction_unanswered``), not given a latency; events opened with the robot already in
  contact are collisions, counted apart (``reaction_contact``) and in no other reaction figure;
- mode transitions: rejected by the gate before dispatch, dispatched, failed after dispatch,
  and the failure rate over dispatched transitions;
- completion time: mean over successful episodes;
- action-selection rounds (rollouts that started a prefix) and their rate per simulated second.

A ratio with a zero denominator (no distance travelled, no dispatched transition, no event)
is None, shown as "n/a", never 0.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wavego.errors import InvalidValue
from wavego.eval.reaction import p95, reaction_latencies
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec

COMMAND_DT = 0.1  # s: the common interval of eq:command-variation (one command step)
ROW_VERSION = 2  # 2: reaction_preempted, reaction_contact; contacts out of latencies


def drive_limits(robot: RobotSpec = DEFAULT_ROBOT) -> tuple[float, float, float]:
    """The common command limit of each drive channel: the largest |bound| over the modes."""
    out = [0.0, 0.0, 0.0]
    for lim in robot.limits.values():
        for i, (lo, hi) in enumerate(lim.bounds()):
            out[i] = max(out[i], abs(lo), abs(hi))
    return (out[0], out[1], out[2])


def command_variation(times: Sequence[float], drives: Sequence[Sequence[float]],
                      limits: Sequence[float], end: float, dt: float = COMMAND_DT
                      ) -> tuple[float | None, int]:
    """eq:command-variation of one episode: (V_u, M). ``times[i]`` is the publication time of
    ``drives[i]`` (sorted); the held command is sampled at first + j·dt while < ``end``.
    V_u is None when M < 3. Channels with a zero limit are left out."""
    if len(times) != len(drives):
        raise InvalidValue("drives", len(drives), f"need one per time ({len(times)})")
    if dt <= 0:
        raise InvalidValue("dt", dt, "must be positive")
    if not times:
        return None, 0
    t = np.asarray(times, dtype=float)
    if np.any(np.diff(t) < 0):
        raise InvalidValue("times", "unsorted", "publication times must be non-decreasing")
    lim = np.asarray(limits, dtype=float)
    keep = lim > 0
    u = np.asarray(drives, dtype=float).reshape(len(times), 3)[:, keep] / lim[keep]
    n = int(np.ceil((end - t[0]) / dt - 1e-9))  # samples strictly before end
    grid = t[0] + dt * np.arange(max(n, 0))
    if len(grid) < 3:
        return None, len(grid)
    idx = np.searchsorted(t, grid + 1e-9, side="right") - 1  # latest publication at or before
    ub = u[idx]  # (M, channels)
    second = ub[2:] - 2.0 * ub[1:-1] + ub[:-2]
    return float(np.linalg.norm(second, axis=1).mean()), len(grid)


def _audit_commands(path: Path) -> tuple[list[float], list[list[float]]]:
    """(publication times, published drives) of the dispatched records of an audit log."""
    times: list[float] = []
    drives: list[list[float]] = []
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            row = json.loads(line)
            if row.get("rejected"):
                continue
            drive = row["a_exec"] if row.get("kind") == "drive" else [0.0, 0.0, 0.0]
            times.append(float(row["t"]))
            drives.append([float(v) for v in drive])
    return times, drives


def episode_row(result: Mapping[str, Any], audit_path: str | Path | None, method: str,
                limits: Sequence[float] | None = None) -> dict[str, Any]:
    """One finished episode as one flat row (the run folder's line, the CSV's row)."""
    m = result["metrics"]
    rt = result["runtime"]
    events = [e for e in result["reactions"] if not e.get("at_contact", False)]
    lat = reaction_latencies(result["reactions"])  # the same events' answered latencies
    unanswered = sum(1 for e in events if e.get("latency") is None)
    cv, samples = (None, 0)
    if audit_path is not None and Path(audit_path).is_file():
        times, drives = _audit_commands(Path(audit_path))
        cv, samples = command_variation(times, drives, limits or drive_limits(),
                                        float(result["sim_s"]))
    return {
        "version": ROW_VERSION, "episode_id": result["episode_id"], "suite": result["suite"],
        "method": method, "predictor": result["predictor"], "selector": result["selector"],
        "interruption": bool(result["interruption"]),
        "success": bool(m["success"]), "spl": float(m["spl"]),
        "path_length": float(m["path_length"]), "l_star": float(m["l_star"]),
        "collisions": int(m["collisions"]), "completion_time": float(m["completion_time"]),
        "timed_out": bool(m["timed_out"]), "deadlock": bool(m["deadlock"]),
        "head_strikes": int(m["head_strikes"]),
        "final_goal_distance": float(m["final_goal_distance"]),
        "transitions_dispatched": int(m["transitions_dispatched"]),
        "transitions_failed": int(m["transitions_failed"]),
        "transitions_rejected": int(m["transitions_rejected"]),
        "replans": int(result["replans"]), "selection_rounds": int(rt["predictions_used"]),
        "k_selected": {str(k): int(v) for k, v in rt["k_selected"].items()},
        "cmd_variation": cv, "cmd_samples": samples,
        "latencies": lat, "reaction_events": len(events),
        "reaction_unanswered": unanswered,
        "reaction_preempted": sum(1 for e in events if e.get("preempted", False)),
        "reaction_contact": len(result["reactions"]) - len(events), "sim_s": float(result["sim_s"]),
        "wall_s": float(result["wall_s"]),
    }


def _ratio(num: float, den: float, scale: float = 1.0) -> float | None:
    return None if den <= 0 else scale * num / den


def aggregate(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """All table metrics over ``rows`` (see the module docstring for each definition)."""
    n = len(rows)
    if n == 0:
        return {"n": 0}
    dist = sum(float(r["path_length"]) for r in rows)
    succ = [r for r in rows if r["success"]]
    cvs = [float(r["cmd_variation"]) for r in rows if r["cmd_variation"] is not None]
    lat = [float(x) for r in rows for x in r["latencies"]]
    disp = sum(int(r["transitions_dispatched"]) for r in rows)
    failed = sum(int(r["transitions_failed"]) for r in rows)
    sim = sum(float(r["sim_s"]) for r in rows)
    rounds = sum(int(r["selection_rounds"]) for r in rows)
    return {
        "n": n, "sr": 100.0 * len(succ) / n,
        "spl": 100.0 * sum(float(r["spl"]) for r in rows) / n,
        "coll_100m": _ratio(sum(int(r["collisions"]) for r in rows), dist, 100.0),
        "replans_100m": _ratio(sum(int(r["replans"]) for r in rows), dist, 100.0),
        "replans_min": _ratio(sum(int(r["replans"]) for r in rows), sim, 60.0),
        "cmd_variation": float(np.mean(cvs)) if cvs else None,
        "reaction_p95": p95(lat), "reaction_events": sum(int(r["reaction_events"]) for r in rows),
        "reaction_unanswered": sum(int(r["reaction_unanswered"]) for r in rows),
        "reaction_preempted": sum(int(r["reaction_preempted"]) for r in rows),
        "reaction_contact": sum(int(r["reaction_contact"]) for r in rows),
        "transitions_rejected": sum(int(r["transitions_rejected"]) for r in rows),
        "transitions_dispatched": disp, "transitions_failed": failed,
        "transition_failure_rate": _ratio(failed, disp),
        "completion_time": float(np.mean([r["completion_time"] for r in succ])) if succ else None,
        "distance_m": dist, "deadlocks": sum(bool(r["deadlock"]) for r in rows),
        "timeouts": sum(bool(r["timed_out"]) for r in rows),
        "selection_rounds": rounds, "selection_rate_hz": _ratio(rounds, sim),
    }


METRIC_KEYS: tuple[str, ...] = ("sr", "spl", "coll_100m", "replans_100m", "replans_min",
                                "cmd_variation", "reaction_p95", "completion_time")


def metric_of(rows: Sequence[Mapping[str, Any]], key: str) -> float | None:
    """One aggregate metric (a key of `aggregate`) of ``rows``."""
    value = aggregate(rows).get(key)
    return None if value is None else float(value)
