"""Trace the built-in reasoner's route-setting inputs through one closed-loop episode.

    python scripts/reasoner_trace.py --episodes calib200.jsonl --id calib-0092 [--method wavego]

Runs the episode in-process (as `wavego evaluate` does, route setting) and records, at every
task-state update, what `BuiltinReasoner` decided from: the tracker's next node, whether it is
the goal, the route left, whether the goal node is registered to a scan and the registered
goal distance, the learned goal cue, the evidence, the subgoal and the measured speed. Prints
every ``--every``-th record of the last ``--last`` ones and the episode's true final goal
distance, so a registered distance can be held against the truth where the robot stopped.
Then every accepted node registration in order: its inlier share, node points, how far it
moved the node from the tracker's estimate, and the node's distance. Diagnostics only: it
wraps the reasoner's update method and the tracker's `register` for this process and changes
nothing on disk.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path
from typing import Any

import wavego.reasoner.builtin as builtin
import wavego.route.tracker as tracker
from wavego.assembly.methods import method_config
from wavego.eval.closed_loop import run_episode
from wavego.sim.episodes import read_episodes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=Path, required=True, help="episode JSONL file")
    p.add_argument("--id", required=True, help="episode id in that file")
    p.add_argument("--method", default="wavego")
    p.add_argument("--last", type=int, default=25, help="records printed from the end (25)")
    p.add_argument("--every", type=int, default=6, help="print every n-th record (6)")
    args = p.parse_args()
    episodes = {e.id: e for e in read_episodes(args.episodes)}
    if args.id not in episodes:
        raise SystemExit(f"--id {args.id!r}: not in {args.episodes}")
    log: list[tuple[Any, ...]] = []
    original = builtin.BuiltinReasoner._update_on_route

    def traced(self: builtin.BuiltinReasoner, context: Any, fix: Any) -> Any:
        state = original(self, context, fix)
        cue = context.goal_cue
        log.append((round(context.observation.t, 2), fix.index, fix.last,
                    round(fix.remaining, 2), fix.registered, round(fix.goal_distance, 2),
                    None if cue is None else round(cue, 2), round(state.evidence, 2),
                    state.subgoal.value, round(context.observation.proprio.planar_speed, 3)))
        return state

    matches: list[tuple[float, int, float, float]] = []
    register = tracker.register

    def traced_register(node_pts: Any, scan_pts: Any, estimate: Any, *rest: Any) -> Any:
        match = register(node_pts, scan_pts, estimate, *rest)
        if match is not None:
            matches.append((round(match.inlier_share, 3), match.n_points,
                            round(math.hypot(match.dx - estimate[0], match.dy - estimate[1]), 3),
                            round(math.hypot(match.dx, match.dy), 2)))
        return match

    builtin.BuiltinReasoner._update_on_route = traced  # type: ignore[method-assign]
    tracker.register = traced_register
    with tempfile.TemporaryDirectory() as tmp:
        result = run_episode(episodes[args.id], method_config(args.method), tmp)
    m = result.metrics
    print(f"{args.id} ({args.method}): success {m['success']}, true final goal distance "
          f"{m['final_goal_distance']:.2f} m, {len(log)} task-state updates")
    print("t, next node, is goal, route left m, registered, registered goal distance m, "
          "goal cue, evidence, subgoal, speed m/s")
    for row in log[::args.every][-args.last:] + ([log[-1]] if log else []):
        print("  ", row)
    print(f"{len(matches)} accepted registrations: inlier share, node points, shift from the "
          "estimate m, node distance m")
    for i, row in enumerate(matches):
        print(f"   {i}: {row}")


if __name__ == "__main__":
    main()
