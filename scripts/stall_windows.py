"""What ending episodes after a long stall would cut: successes lost, worker time saved.

    python scripts/stall_windows.py runs/reproduce/runs [--progress 0.25] [--windows 10,15,20,25]

For every episode under the folder (``**/episodes/*/result.json`` with its
``trajectory.json``, the driven x, y every few ticks) it evaluates the goal cost-to-go
(`wavego.risk.labels.GoalCost`, the planner's cost field the risk labels use) along the
trajectory and measures stalls: time since the best cost-to-go so far last fell by
``--progress`` metres. For each window W it prints how many successes had a stall of W or
longer (they would be cut by a rule "end as failed after W s without progress"), how many
failed episodes it would have ended early, and the simulated and worker seconds that would
have saved (each episode's worker time pro rata of its simulated time). The successes'
longest stalls are listed. Episode specs are read from ``episodes/*.jsonl`` and any
``--episodes`` file given. A projection from recorded trajectories, not a run: nothing is
changed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wavego.risk.labels import GoalCost
from wavego.sim.episodes import EpisodeSpec, read_episodes


def stalls(cost: list[float], dt: float, progress: float) -> list[float]:
    """Per sample, the time since the best cost-to-go so far last fell by ``progress``."""
    best, anchor, out = cost[0], 0.0, []
    for i, c in enumerate(cost):
        if c <= best - progress:
            best, anchor = c, i * dt
        out.append(i * dt - anchor)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", type=Path)
    p.add_argument("--episodes", type=Path, action="append", default=[],
                   help="an episode JSONL besides episodes/*.jsonl (repeatable)")
    p.add_argument("--progress", type=float, default=0.25, help="m of cost-to-go (0.25)")
    p.add_argument("--windows", default="10,15,20,25", help="W in s, comma-separated")
    args = p.parse_args()
    windows = [float(w) for w in args.windows.split(",")]
    specs: dict[str, EpisodeSpec] = {}
    for f in [*sorted(Path("episodes").glob("*.jsonl")), *args.episodes]:
        specs.update({e.id: e for e in read_episodes(f)})
    costs: dict[str, GoalCost] = {}
    longest: list[tuple[float, str]] = []
    cut = {w: 0 for w in windows}
    ended = {w: 0 for w in windows}
    saved_sim = {w: 0.0 for w in windows}
    saved_wall = {w: 0.0 for w in windows}
    total_wall = 0.0
    for res in sorted(args.folder.glob("**/episodes/*/result.json")):
        r = json.loads(res.read_text())
        eid = str(r["episode_id"])
        if eid not in specs:
            raise SystemExit(f"{eid}: no episode spec (pass its file with --episodes)")
        if eid not in costs:
            costs[eid] = GoalCost(specs[eid].scene(), specs[eid].goal)
        trace = json.loads((res.parent / "trajectory.json").read_text())
        dt = trace["every_ticks"] * 0.02
        s = stalls([costs[eid](x, y) for x, y in trace["trace"]], dt, args.progress)
        sim, wall = float(r["sim_s"]), float(r["wall_s"])
        total_wall += wall
        if r["metrics"]["success"]:
            longest.append((max(s), str(res.parent.relative_to(args.folder))))
        for w in windows:
            first = next((i * dt for i, v in enumerate(s) if v >= w), None)
            if first is None:
                continue
            if r["metrics"]["success"]:
                cut[w] += 1
            else:
                ended[w] += 1
                saved_sim[w] += max(0.0, sim - first)
                saved_wall[w] += wall * max(0.0, sim - first) / max(sim, 1e-9)
    longest.sort(reverse=True)
    print(f"{len(longest)} successes; longest stalls (s, progress {args.progress} m): "
          + ", ".join(f"{v:.1f} {name}" for v, name in longest[:5]))
    for w in windows:
        print(f"W = {w:g} s: successes cut {cut[w]}, failures ended early {ended[w]}, "
              f"simulated s saved {saved_sim[w]:.0f}, worker s saved {saved_wall[w]:.0f} of "
              f"{total_wall:.0f} ({saved_wall[w] / max(total_wall, 1e-9):.1%})")


if __name__ == "__main__":
    main()
