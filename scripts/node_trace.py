"""Trace the task state's next route node against the truth through one closed-loop episode.

    python scripts/node_trace.py --episodes calib200.jsonl --id calib-0050 [--from 30 --to 49]

Runs the episode in-process (as `wavego evaluate` does, route setting) and records, at every
prediction, the subgoal and mode, the next node c_t carries (index, dx, dy, dyaw in the
robot's frame, from the tracker), the same node where it really is (the route's privileged
``true_poses`` in the robot's true frame), the robot's true pose, the learned predictor's
mean drive over the first 4 steps and its largest probability of the terminal mode (crouch)
over the chunk. So one can tell a tracker that places the node wrongly from a predictor that
does not drive to a node placed right, and see whether a terminal crouch is ever proposed.

``--probe T``: a controlled experiment on the first prediction at or after T s — the same
context given again with the next node's dyaw swept over -3 .. 3 rad and the subgoal set to
each of ``--subgoals`` (everything else unchanged); prints the mean yaw rate of steps 1-8,
the mean forward speed and the largest P(crouch) for each, i.e. whether the predictor's turn
and its terminal crouch follow the heading c_t gives.
Diagnostics only: it wraps the world's tick and the predictor's output conversion for this
process and changes nothing on disk. Learned-predictor methods only (``--method wavego`` and
the ablations).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import wavego.predictor.inference as inference
import wavego.sim.world as world
from wavego.assembly.methods import method_config
from wavego.eval.closed_loop import run_episode
from wavego.robot_spec import Mode
from wavego.sim.episodes import read_episodes
from wavego.teach.cache import RouteCache
from wavego.types import Subgoal


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=Path, required=True, help="episode JSONL file")
    p.add_argument("--id", required=True, help="episode id in that file")
    p.add_argument("--method", default="wavego")
    p.add_argument("--from", dest="t0", type=float, default=0.0, help="first time printed (s)")
    p.add_argument("--to", dest="t1", type=float, default=math.inf, help="last time printed (s)")
    p.add_argument("--every", type=int, default=1, help="print every n-th record (1)")
    p.add_argument("--probe", type=float, default=None, help="probe the prediction at T s")
    p.add_argument("--subgoals", default="approach,stop,lower_posture",
                   help="subgoals of the probe, comma-separated")
    args = p.parse_args()
    episodes = {e.id: e for e in read_episodes(args.episodes)}
    if args.id not in episodes:
        raise SystemExit(f"--id {args.id!r}: not in {args.episodes}")
    episode = episodes[args.id]
    config = method_config(args.method)
    truth = np.asarray(RouteCache(config.route_cache).get(episode).true_poses)
    current: dict[str, Any] = {}
    tick = world.World.tick

    def traced_tick(self: world.World, *a: Any, **k: Any) -> Any:
        current["world"] = self
        return tick(self, *a, **k)

    log: list[tuple[Any, ...]] = []
    probed: dict[str, Any] = {}
    predict = inference.LearnedPredictor.predict

    def kept(self: inference.LearnedPredictor, ctx: Any) -> Any:
        if args.probe is not None and "ctx" not in probed and ctx.observation.t >= args.probe:
            probed["ctx"], probed["predictor"] = ctx, self
        return predict(self, ctx)

    convert = inference.to_prediction
    crouch = Mode.CROUCH.index

    def traced(raw: Any, ctx: Any, *rest: Any) -> Any:
        pred = convert(raw, ctx, *rest)
        node = ctx.task_state.next_node
        if node is not None and "world" in current:
            x, y, yaw = current["world"].pose()
            tx, ty = truth[node.index, 0] - x, truth[node.index, 1] - y
            c, s = math.cos(yaw), math.sin(yaw)
            bx, by = float(c * tx + s * ty), float(c * ty - s * tx)  # the true body frame
            prob = inference._softmax(raw["mode_logits"][0].astype(np.float64))
            log.append((round(ctx.observation.t, 2), ctx.task_state.subgoal.value,
                        ctx.observation.mode.value, node.index,
                        (round(node.dx, 2), round(node.dy, 2), round(node.dyaw, 2)),
                        (round(bx, 2), round(by, 2)), (round(x, 2), round(y, 2), round(yaw, 2)),
                        tuple(round(float(v), 2) for v in pred.action[:4].mean(axis=0)),
                        round(float(prob[:, crouch].max()), 2)))
        return pred

    world.World.tick = traced_tick  # type: ignore[method-assign]
    inference.LearnedPredictor.predict = kept  # type: ignore[method-assign]
    inference.to_prediction = traced
    with tempfile.TemporaryDirectory() as tmp:
        result = run_episode(episode, config, tmp)
    m = result.metrics
    print(f"{args.id} ({args.method}): success {m['success']}, true final goal distance "
          f"{m['final_goal_distance']:.2f} m, {len(log)} predictions")
    print("t, subgoal, mode, next node, its (dx, dy, dyaw) in c_t, its true (dx, dy), true "
          "pose (x, y, yaw), mean drive of steps 1-4 (vx, vy, wz), max P(crouch)")
    rows = [r for r in log if args.t0 <= r[0] <= args.t1]
    for row in rows[::args.every]:
        print("  ", row)
    if args.probe is not None:
        _probe(probed, [Subgoal(s) for s in args.subgoals.split(",")], convert, crouch)


def _probe(probed: dict[str, Any], subgoals: list[Subgoal], convert: Any, crouch: int) -> None:
    if "ctx" not in probed:
        print("--probe: no prediction at or after that time")
        return
    ctx, predictor = probed["ctx"], probed["predictor"]
    task, node = ctx.task_state, ctx.task_state.next_node
    if node is None:
        print("--probe: that prediction's task state has no next node")
        return
    print(f"probe at t = {ctx.observation.t:.2f} s: subgoal {task.subgoal.value}, next node "
          f"{node.index}, dyaw {node.dyaw:+.2f} rad in c_t")
    print("subgoal, dyaw given: mean wz of steps 1-8 (rad/s), mean vx (m/s), max P(crouch)")
    for subgoal in subgoals:
        for dyaw in (-3.0, -2.3, -1.5, -0.75, 0.0, 0.75, 1.5, 2.3, 3.0):
            state = dataclasses.replace(task, subgoal=subgoal,
                                        next_node=dataclasses.replace(node, dyaw=dyaw))
            c = dataclasses.replace(ctx, task_state=state)
            raw = predictor.raw(c)
            pred = convert(raw, c, predictor.cfg, predictor.robot, predictor.post)
            prob = inference._softmax(raw["mode_logits"][0].astype(np.float64))
            print(f"   {subgoal.value:<13} {dyaw:+.2f}: {pred.action[:8, 2].mean():+.2f} "
                  f"{pred.action[:8, 0].mean():+.2f} {prob[:, crouch].max():.2f}")


if __name__ == "__main__":
    main()
