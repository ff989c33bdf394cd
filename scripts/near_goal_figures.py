"""The near-goal figures of docs/predictor.md ("The near-goal creep, measured"), rerunnable.

    python scripts/near_goal_figures.py offline --ckpt checkpoints/predictor --data data/route_calib
    python scripts/near_goal_figures.py probe --ckpt checkpoints/predictor --episodes 6 5 40

``offline``: every anchor of a collection folder whose next node is the goal (and, for the
comparison, a 3,000-anchor sample of the rest), binned by the expert's first-step label vx:
the model's predicted first-step vx, the label, and the previous executed command.

``probe``: the given id episodes run closed loop (learned predictor, fixed K = 8, route
setting). At every predictor call where the robot is at rest (|vx| < 0.08 m/s) and the next
node is the goal 0.45-1 m away, the model is asked again with one input changed: the
executed-command history set to a 0.5 m/s drive; the measured velocity in the
proprioception set likewise; both; the goal node placed twice as far. Prints the mean
predicted vx over the first 4 steps of each variant. Diagnostic only: the episodes' own
commands are the unchanged model's.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from collections.abc import Callable
from typing import Any

import numpy as np

BINS = ((-1.0, 0.05), (0.05, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 2.0))


def offline(ckpt: str, data: str, seed: int) -> None:
    import torch

    from wavego.predictor.batch import NODE_LAST
    from wavego.predictor.checkpoint import load_checkpoint
    from wavego.predictor.dataset import ShardDataset
    from wavego.predictor.tensors import batch_inputs

    model = load_checkpoint(ckpt).model
    ds = ShardDataset(data)
    rng = np.random.default_rng(seed)
    anchors = rng.permutation(len(ds))
    y, p, e, last = [], [], [], []
    with torch.no_grad():
        for lo in range(0, len(anchors), 128):
            b = ds.batch(anchors[lo: lo + 128])
            out = model(batch_inputs(b))
            p.append(model.denorm_action(out.act_mean).numpy()[:, 0, 0])
            y.append(b.target_action[:, 0, 0])
            e.append(b.past_actions[:, -1, 0])
            last.append(b.node[:, NODE_LAST] == 1)
    Y, P, E, L = (np.concatenate(v) for v in (y, p, e, last))
    rest = np.flatnonzero(~L)[:3000]
    print("next node | label vx bin | samples | model | label | previous command")
    for name, idx in (("goal", np.flatnonzero(L)), ("route", rest)):
        for lo, hi in BINS:
            m = idx[(Y[idx] >= lo) & (Y[idx] < hi)]
            if len(m):
                print(f"{name:5s} | [{lo:.2f}, {hi:.2f}) | {len(m):5d} | {P[m].mean():.3f} | "
                      f"{Y[m].mean():.3f} | {E[m].mean():.3f}")


def probe(ckpt: str, episodes: list[int]) -> None:
    import wavego.predictor.inference as inf
    from wavego.assembly.config import RunConfig
    from wavego.eval.closed_loop import run_episode
    from wavego.sim.episodes import make_suite

    rows: list[tuple[float, ...]] = []
    original = inf.LearnedPredictor.predict

    def predict(self: Any, ctx: Any) -> Any:
        pred = original(self, ctx)
        node, prop = ctx.task_state.next_node, ctx.observation.proprio
        if node is None or not node.last or abs(prop.vx) >= 0.08 or not (
                0.45 < math.hypot(node.dx, node.dy) < 1.0):
            return pred
        base = inf.context_arrays(ctx, self.cfg)

        def vx(change: Callable[[dict[str, np.ndarray]], None]) -> float:
            arrays = {k: v.copy() for k, v in base.items()}
            change(arrays)
            raw = inf.run_torch(self.model, arrays)
            out = inf.to_prediction(raw, ctx, self.cfg, self.robot, self.post)
            return float(out.action[:4, 0].mean())

        def drive(key: str) -> Callable[[dict[str, np.ndarray]], None]:
            def f(a: dict[str, np.ndarray]) -> None:
                a[key][..., 0] = 0.5
            return f

        def both(a: dict[str, np.ndarray]) -> None:
            drive("past_actions")(a)
            drive("proprio")(a)

        def farther(a: dict[str, np.ndarray]) -> None:
            a["node"][..., [0, 1, 6]] *= 2.0

        rows.append((vx(lambda a: None), vx(drive("past_actions")), vx(drive("proprio")),
                     vx(both), vx(farther)))
        return pred

    inf.LearnedPredictor.predict = predict  # type: ignore[method-assign]
    try:
        cfg = RunConfig(predictor="learned", selector="fixed8", checkpoint=ckpt)
        suite = make_suite("id", max(episodes) + 1, 0)
        with tempfile.TemporaryDirectory() as tmp:
            for i in episodes:
                r = run_episode(suite[i], cfg, f"{tmp}/{suite[i].id}")
                print(f"{suite[i].id}: success {r.metrics['success']}, probes so far {len(rows)}")
    finally:
        inf.LearnedPredictor.predict = original  # type: ignore[method-assign]
    if not rows:
        print("no predictor call at rest 0.45-1 m from the goal node")
        return
    m = np.array(rows).mean(axis=0)
    print(f"{len(rows)} calls; mean first-4-step vx: as run {m[0]:.3f} | executed history "
          f"0.5 m/s {m[1]:.3f} | measured velocity 0.5 m/s {m[2]:.3f} | both {m[3]:.3f} | "
          f"goal node twice as far {m[4]:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("offline")
    a.add_argument("--ckpt", default="checkpoints/predictor")
    a.add_argument("--data", default="data/route_calib")
    a.add_argument("--seed", type=int, default=0)
    b = sub.add_parser("probe")
    b.add_argument("--ckpt", default="checkpoints/predictor")
    b.add_argument("--episodes", type=int, nargs="+", default=[6, 5, 40])
    args = ap.parse_args()
    if args.cmd == "offline":
        offline(args.ckpt, args.data, args.seed)
    else:
        probe(args.ckpt, args.episodes)


if __name__ == "__main__":
    main()
