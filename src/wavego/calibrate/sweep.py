"""Closed-loop threshold sweeps on ``calib`` episodes: δ for `RiskBudgetK` and θ for the
`EntropyK` / `UncertaintyK` ablation rows, each run the same way, and the rule that picks
each selector's default (never on a test suite):

    highest success rate; among those, only values that travelled at least half the longest
    distance (no collision-free standing still); then fewest collisions per 100 m, then
    fewest replans per minute.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from wavego._lifetime import parent_bound
from wavego.assembly import RunConfig
from wavego.eval.closed_loop import run_episode
from wavego.sim.episodes import EpisodeSpec

PARAM = {"risk": "delta", "entropy": "entropy_threshold", "uncertainty": "uncertainty_threshold"}


@dataclass(frozen=True)
class SweepRow:
    selector: str
    value: float
    episodes: int
    success_rate: float
    collisions_per_100m: float
    replans_per_100m: float | None  # None: no distance travelled
    replans_per_min: float
    path_m: float
    k_share: dict[str, float]  # share of selections per K

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _job(task: tuple[RunConfig, EpisodeSpec, Path]) -> dict[str, Any]:
    # torch threads: LearnedPredictor sets 1 when it loads (OMP_NUM_THREADS=1 in the script)
    config, episode, out = task
    r = run_episode(episode, config, out)
    (out / "audit.jsonl").unlink(missing_ok=True)  # the sweep needs the result only
    return {"selector": config.selector, "value": getattr(config, PARAM[config.selector]),
            "success": bool(r.metrics["success"]), "collisions": int(r.metrics["collisions"]),
            "path": float(r.metrics["path_length"]), "replans": r.replans, "sim_s": r.sim_s,
            "k": {str(k): int(v) for k, v in r.runtime.get("k_selected", {}).items()}}


def _with(base: RunConfig, selector: str, value: float) -> RunConfig:
    if selector == "risk":
        return replace(base, selector=selector, delta=value)
    if selector == "entropy":
        return replace(base, selector=selector, entropy_threshold=value)
    return replace(base, selector=selector, uncertainty_threshold=value)


def run_sweep(base: RunConfig, grid: dict[str, list[float]], episodes: list[EpisodeSpec],
              out: Path, workers: int = 1, progress: bool = True) -> list[SweepRow]:
    """Every (selector, value) of ``grid`` on every episode; one row per pair."""
    tasks = []
    for sel, values in grid.items():
        for v in values:
            cfg = _with(base, sel, float(v))
            tasks += [(cfg, ep, out / f"{sel}-{v:.6g}" / ep.id) for ep in episodes]
    results: list[dict[str, Any]] = []
    bar = tqdm(total=len(tasks), desc="sweep on calib", unit="ep", disable=not progress)
    try:
        if workers <= 1:
            for t in tasks:
                results.append(_job(t))
                bar.update()
        else:
            with mp.get_context("spawn").Pool(workers, **parent_bound()) as pool:
                for res in pool.imap_unordered(_job, tasks):
                    results.append(res)
                    bar.update()
    finally:
        bar.close()
    rows = []
    for sel, values in grid.items():
        for v in values:
            rs = [r for r in results if r["selector"] == sel and abs(r["value"] - v) < 1e-12]
            path = sum(r["path"] for r in rs)
            minutes = sum(r["sim_s"] for r in rs) / 60.0
            ks: dict[str, int] = {}
            for r in rs:
                for k, c in r["k"].items():
                    ks[k] = ks.get(k, 0) + c
            total = max(sum(ks.values()), 1)
            rows.append(SweepRow(
                sel, float(v), len(rs), sum(r["success"] for r in rs) / max(len(rs), 1),
                100.0 * sum(r["collisions"] for r in rs) / path if path > 0 else 0.0,
                100.0 * sum(r["replans"] for r in rs) / path if path > 0 else None,
                sum(r["replans"] for r in rs) / minutes if minutes > 0 else 0.0, path,
                {k: c / total for k, c in sorted(ks.items(), key=lambda kv: int(kv[0]))}))
    return rows


MOVING_SHARE = 0.5  # a candidate must travel at least this share of the longest distance


def choose(rows: list[SweepRow], selector: str) -> SweepRow:
    """The default of ``selector``: the highest success rate; among those, only values whose
    robot travelled at least `MOVING_SHARE` of the longest distance of the sweep (fewer
    collisions must not be bought by standing still); then the fewest collisions per 100 m,
    then the fewest replans per minute."""
    mine = [r for r in rows if r.selector == selector]
    if not mine:
        raise ValueError(f"no sweep rows for selector {selector!r}")
    best_sr = max(r.success_rate for r in mine)
    top = [r for r in mine if r.success_rate == best_sr]
    far = max(r.path_m for r in top)
    moving = [r for r in top if r.path_m >= MOVING_SHARE * far]
    return min(moving, key=lambda r: (r.collisions_per_100m, r.replans_per_min))
