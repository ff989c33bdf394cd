"""Every accepted node registration of closed-loop episodes, held against the truth.

    python scripts/registration_truth.py --episodes calib200.jsonl --first 40 --out reg.jsonl
    python scripts/registration_truth.py --episodes calib200.jsonl --id calib-0092 --out reg.jsonl

Runs each episode in-process (as `wavego evaluate` does, route setting, ``--method``) and, for
each registration the tracker accepts, writes one JSON line: the episode, the time, the node
and whether it is the goal node, whether the tracker was near the goal, the match's inlier
share, its node points, the spread of the node's points (`register.spread`), its shift and
heading change from the tracker's estimate, whether the view was weak (`Registration.weak`)
and — privileged, never seen by the agent — the match's **error**: the
distance between the node's position in the body frame as the match says and as the truth
says (the route's ``true_poses`` against the world's pose). Besides it, what a rule might
use: ``support_spread`` (`register.support_spread`, the small-object test's figure, default
thresholds) and, measured here only:

* ``axis_ratio``: of the aligned view points' scan normals (each from its nearest scan
  points), the smaller eigenvalue of Σ n nᵀ over the larger: ~0 when every surface seen faces
  one way, so a slide along them costs nothing (a corridor, one wall and a short return);
* ``scan_points``: the live scan's points within range.

``--updates FILE`` also writes one JSON line per route-setting task-state update once the
reasoner has left ``explore``: the subgoal, whether the goal is registered, the tracker's goal
distance and route left, the learned goal cue, the speed, and the true distance to the goal
(privileged), to judge a stopping rule offline.

Diagnostics only: it wraps the tracker's `register` and the evaluator's `make_route` in this
process and changes nothing on disk. Prints the error quantiles at the end. ``--old-support``
registers as before the small-object test (docs/route.md), to count what it refuses.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

import wavego.eval.closed_loop as closed_loop
import wavego.reasoner.builtin as builtin
import wavego.route.tracker as tracker
from wavego.assembly.methods import method_config
from wavego.route._icp import transform_many
from wavego.route.register import spread, support_spread
from wavego.sim.episodes import read_episodes


def _axis_ratio(aligned: np.ndarray, scan: np.ndarray, inlier_m: float) -> float:
    """Smaller over larger eigenvalue of Σ n nᵀ: n the scan normal (local PCA over the 5
    nearest scan points) at each inlying aligned view point."""
    tree = cKDTree(scan)
    d, i = tree.query(aligned)
    keep = d <= inlier_m
    if keep.sum() < 5:
        return 0.0
    _, nb = tree.query(scan[i[keep]], k=min(5, len(scan)))
    info = np.zeros((2, 2))
    for idx in nb:
        pts = scan[idx]
        v = np.linalg.eigh(np.cov(pts.T))[1]
        n = v[:, 0]  # the direction of least spread: the surface normal
        info += np.outer(n, n)
    ev = np.linalg.eigvalsh(info)
    return float(ev[0] / max(ev[1], 1e-12))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=Path, required=True, help="episode JSONL file")
    p.add_argument("--id", action="append", default=[], help="episode id (repeatable)")
    p.add_argument("--first", type=int, default=0, help="the first n episodes of the file")
    p.add_argument("--method", default="wavego")
    p.add_argument("--out", type=Path, required=True, help="JSONL, one line per match")
    p.add_argument("--dump", type=Path, default=None,
                   help="folder: each match off by more than --dump-over, as .npz (view, scan, "
                        "matched and true pose) for plotting")
    p.add_argument("--old-support", action="store_true",
                   help="register without the small-object test (movable_extent None), to "
                        "see the matches it refuses")
    p.add_argument("--dump-over", type=float, default=0.15, help="m (0.15)")
    p.add_argument("--updates", type=Path, default=None,
                   help="JSONL: every task-state update past explore, with the true goal "
                        "distance")
    args = p.parse_args()
    eps = read_episodes(args.episodes)
    chosen = [e for e in eps if e.id in set(args.id)] + eps[:args.first]
    if not chosen:
        raise SystemExit("no episode chosen: give --id or --first")
    state: dict[str, Any] = {}
    make_route = closed_loop.make_route

    def traced_make_route(config: Any, episode: Any, world: Any) -> Any:
        live = make_route(config, episode, world)
        state["world"], state["route"] = world, None if live is None else live.tracker.route
        state["tracker"] = None if live is None else live.tracker
        return live

    support_cache: dict[int, float] = {}

    def support(pts: np.ndarray) -> float:  # default thresholds, whatever --old-support says
        if id(pts) not in support_cache:
            support_cache[id(pts)] = support_spread(pts)
        return support_cache[id(pts)]

    register = tracker.register
    rows: list[dict[str, Any]] = []

    def traced_register(node_pts: Any, scan_pts: Any, estimate: Any, config: Any,
                        others: Any = (), weak: Any = None) -> Any:
        if args.old_support:
            config, weak = dataclasses.replace(config, movable_extent=None), False
        match = register(node_pts, scan_pts, estimate, config, others, weak)
        if match is None:
            return match
        world, route, tr = state["world"], state["route"], state["tracker"]
        j = _node_of(route, node_pts, tr)
        tx, ty, tyaw = tracker.relative(world.pose(), tuple(float(v) for v in
                                                            route.true_poses[j]))
        aligned = transform_many(node_pts, [(match.dx, match.dy, match.dyaw)])[0]
        fix = tr.fix
        error = math.hypot(match.dx - tx, match.dy - ty)
        if args.dump is not None and error > args.dump_over:
            args.dump.mkdir(parents=True, exist_ok=True)
            np.savez(args.dump / f"{state['episode']}-t{world.time:07.2f}-n{j}.npz",
                     view=node_pts, scan=scan_pts, estimate=np.array(estimate),
                     match=np.array([match.dx, match.dy, match.dyaw]),
                     truth=np.array([tx, ty, tyaw]))
        rows.append({
            "episode": state["episode"], "t": round(world.time, 2), "node": j,
            "goal_node": j == route.n - 1,
            "near_goal": fix is not None and min(fix.remaining, fix.goal_distance) <= 2.0,
            "registered_before": bool(tr.registered), "share": round(match.inlier_share, 4),
            "node_points": match.n_points, "scan_points": len(scan_pts),
            "spread": round(spread(node_pts), 4),
            "support_spread": round(support(node_pts), 4),
            "shift": round(math.hypot(match.dx - estimate[0], match.dy - estimate[1]), 4),
            "yaw_shift": round(abs(math.remainder(match.dyaw - estimate[2], math.tau)), 4),
            "yaw_shift_nearest": round(_turn_from_nearest(match, (estimate, *others)), 4),
            "weak": bool(match.weak),
            "error": round(error, 4),
            "yaw_error": round(abs(math.remainder(match.dyaw - tyaw, math.tau)), 4),
            "axis_ratio": round(_axis_ratio(aligned, scan_pts, config.inlier_m), 4),
            "distance": round(math.hypot(tx, ty), 3)})
        return match

    updates: list[dict[str, Any]] = []
    update_on_route = builtin.BuiltinReasoner._update_on_route

    def traced_update(self: Any, context: Any, fix: Any) -> Any:
        task = update_on_route(self, context, fix)
        if args.updates is not None and task.subgoal is not builtin.Subgoal.EXPLORE:
            world, cue = state["world"], context.goal_cue
            x, y, _ = world.pose()
            gx, gy = state["goal"]
            updates.append({
                "episode": state["episode"], "t": round(context.observation.t, 2),
                "subgoal": task.subgoal.value, "registered": bool(fix.registered),
                "goal_distance": round(fix.goal_distance, 3), "last": bool(fix.last),
                "remaining": round(fix.remaining, 3),
                "cue": None if cue is None else round(float(cue), 3),
                "evidence": round(task.evidence, 3),
                "speed": round(context.observation.proprio.planar_speed, 3),
                "matches": state["tracker"].matches,
                "true_distance": round(math.hypot(gx - x, gy - y), 3)})
        return task

    closed_loop.make_route = traced_make_route
    tracker.register = traced_register
    builtin.BuiltinReasoner._update_on_route = traced_update  # type: ignore[method-assign]
    upd = None if args.updates is None else args.updates.open("w")
    with args.out.open("w") as out:
        for ep in chosen:
            state["episode"], state["goal"] = ep.id, ep.goal
            support_cache.clear()  # views are per episode (ids of freed arrays come back)
            start = len(rows)
            with tempfile.TemporaryDirectory() as tmp:
                r = closed_loop.run_episode(ep, method_config(args.method), tmp)
            for row in rows[start:]:
                row["success"] = bool(r.metrics["success"])
                row["final_goal_distance"] = round(float(r.metrics["final_goal_distance"]), 3)
                out.write(json.dumps(row) + "\n")
            out.flush()
            if upd is not None:
                for row in updates:
                    row["success"] = bool(r.metrics["success"])
                    upd.write(json.dumps(row) + "\n")
                upd.flush()
            updates.clear()
            worst = max((row["error"] for row in rows[start:]), default=float("nan"))
            print(f"{ep.id}: success {r.metrics['success']}, {len(rows) - start} matches, "
                  f"largest error {worst:.2f} m", flush=True)
    err = np.array([row["error"] for row in rows])
    if err.size:
        q = np.quantile(err, [0.5, 0.9, 0.99])
        bad = err > 0.15
        low = np.array([row["support_spread"] for row in rows]) < 0.1
        print(f"{err.size} matches in {len(chosen)} episodes: error median {q[0]:.3f}, p90 "
              f"{q[1]:.3f}, p99 {q[2]:.3f}, max {err.max():.3f} m; off by > 0.15 m: "
              f"{int(bad.sum())}; support spread < 0.1 m (the small-object test): "
              f"{int((low & bad).sum())} of those and {int((low & ~bad).sum())} of the rest")


def _turn_from_nearest(match: Any, seeds: Any) -> float:
    """|heading change| from the seed the match shifted least from (as `register` judges)."""
    near = min(seeds, key=lambda e: math.hypot(match.dx - e[0], match.dy - e[1]))
    return abs(math.remainder(match.dyaw - near[2], math.tau))


def _node_of(route: Any, node_pts: Any, tr: Any) -> int:
    """Which node's view ``node_pts`` is (the tracker caches one array per node)."""
    for j, pts in tr._views.items():
        if pts is node_pts:
            return int(j)
    raise RuntimeError("a registered view that is no node's")


if __name__ == "__main__":
    main()
