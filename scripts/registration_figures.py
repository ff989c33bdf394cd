"""The registration figures of docs/route.md ("Registration"), rerunnable.

    python scripts/registration_figures.py --static 20      # poses near the goal, no driving
    python scripts/registration_figures.py --closed-loop 20 # the reference predictor drives
    python scripts/registration_figures.py --starts 20      # WAVE-Go's own problems, replayed

``--static N``: for each of the first N id episodes, six robot poses drawn 0-1.5 m from the
goal at any heading (skipping poses with an obstacle within 0.25 m), the goal node's view
registered against the LiDAR scan there from an estimate 0.3-0.8 m and ~0.1 rad off; prints
matched / refused / wrong (> 0.15 m) and the error quantiles.

``--closed-loop N``: the first N id episodes run with the reference predictor through the
executor (risk selector, route setting); at every reasoner update the tracker's goal estimate
is compared with the true goal (privileged, for this measurement only); prints in how many
episodes the goal was registered by the time the robot first came within 0.45 m, and the
registered estimate's error from then on.

``--starts N``: the first N calib episodes run with WAVE-Go (learned predictor, route
setting); every registration problem the tracker meets (node view, scan, estimate, its
alternatives) is kept with the node's true pose in the robot's frame (privileged), then
solved again with the alternatives searched from a grid of starts and from their own pose
alone (`RegisterConfig.alternative_grid`); prints for each: accepted, wrong (> 0.15 m), the
error quantiles and the time.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from typing import Any

import numpy as np


def static(n: int, seed: int) -> None:
    from wavego._angles import wrap
    from wavego.route.register import register, scan_points, view_points
    from wavego.sim.env import ImageNavEnv
    from wavego.sim.episodes import make_suite

    rng = np.random.default_rng(seed)
    rows: list[tuple[bool, float]] = []
    for ep in make_suite("id", n, 0):
        env = ImageNavEnv(episodes=[ep])
        env.reset(seed=0)
        w = env.world
        assert w is not None
        gx, gy, gyaw = ep.goal_image_pose
        node = view_points(w.render_view(ep.goal_image_pose)[1])
        for _ in range(6):
            r, th = rng.uniform(0.0, 1.5), rng.uniform(-math.pi, math.pi)
            x, y, yaw = gx + r * math.cos(th), gy + r * math.sin(th), rng.uniform(-math.pi,
                                                                                  math.pi)
            scan = w.lidar.scan(w.data, (x, y, 0.405), yaw)
            if scan.min() < 0.25:
                continue
            c, s = math.cos(yaw), math.sin(yaw)
            tx, ty = c * (gx - x) + s * (gy - y), -s * (gx - x) + c * (gy - y)
            e, a = rng.uniform(0.3, 0.8), rng.uniform(-math.pi, math.pi)
            est = (tx + e * math.cos(a), ty + e * math.sin(a),
                   wrap(gyaw - yaw) + rng.normal(0.0, 0.1))
            m = register(node, scan_points(scan, w.lidar.max_range), est)
            rows.append((m is not None, math.nan if m is None else math.hypot(m.dx - tx,
                                                                              m.dy - ty)))
        env.close()
    err = np.array([e for ok, e in rows if ok])
    print(f"static, first {n} id episodes: {len(rows)} poses, {len(err)} matched, "
          f"{len(rows) - len(err)} refused, {int((err > 0.15).sum())} wrong (> 0.15 m); "
          f"error median {np.median(err):.3f} m, p90 {np.quantile(err, 0.9):.3f} m")


def closed_loop(n: int) -> None:
    import wavego.eval.closed_loop as cl
    from wavego.assembly import make_route
    from wavego.assembly.config import RunConfig
    from wavego.route.tracker import compose, relative
    from wavego.sim.episodes import make_suite

    log: list[dict[str, Any]] = []

    def logged(config: Any, episode: Any, world: Any) -> Any:
        live = make_route(config, episode, world)
        if live is None:
            return live
        inner = live.locate

        def locate(obs: Any = None) -> Any:
            fix = inner(obs)
            g = tuple(float(v) for v in live.tracker.poses[-1])
            est = compose(world.pose(), relative(world.odometry(), g))  # type: ignore[arg-type]
            log.append({"ep": episode.id, "reg": fix.registered,
                        "err": math.dist(est[:2], episode.goal),
                        "d": math.dist(world.pose()[:2], episode.goal)})
            return fix

        live.locate = locate  # type: ignore[method-assign,assignment]
        return live

    setattr(cl, "make_route", logged)  # noqa: B010 (the runner looks it up at call time)
    config = RunConfig(predictor="reference", selector="risk")
    reached = registered = 0
    errs: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for ep in make_suite("id", n, 0):
            log.clear()
            cl.run_episode(ep, config, f"{tmp}/{ep.id}")
            near = [x for x in log if x["d"] < 0.45]
            if near:
                reached += 1
                registered += bool(near[0]["reg"])
                errs += [x["err"] for x in near if x["reg"]]
    e = np.array(errs) if errs else np.array([math.nan])
    print(f"closed loop, first {n} id episodes (reference): within 0.45 m of the goal in "
          f"{reached}, the goal registered by then in {registered}; registered estimate "
          f"error there median {np.median(e):.3f} m, max {np.max(e):.3f} m")


def starts(n: int) -> None:
    import dataclasses
    import time

    import wavego.route.tracker as tracker_mod
    import wavego.sim.world as world_mod
    from wavego.assembly.methods import method_config
    from wavego.eval.closed_loop import run_episode
    from wavego.route.register import DEFAULT_REGISTER, register
    from wavego.sim.episodes import make_suite

    problems: list[tuple[Any, ...]] = []
    now: dict[str, Any] = {}
    tick, match = world_mod.World.tick, tracker_mod.RouteTracker._match

    def ticked(self: Any, *a: Any, **k: Any) -> Any:
        now["world"] = self
        return tick(self, *a, **k)

    def matched(self: Any, j: int, pose: Any, points: Any, config: Any) -> Any:
        node = tuple(float(v) for v in self.route.true_poses[j])
        now["truth"] = tracker_mod.relative(now["world"].pose(), node)
        return match(self, j, pose, points, config)

    def kept(node: Any, scan: Any, estimate: Any, config: Any = DEFAULT_REGISTER,
             alternatives: Any = ()) -> Any:
        problems.append((node, scan, estimate, alternatives, now["truth"]))
        return register(node, scan, estimate, config, alternatives)

    world_mod.World.tick = ticked  # type: ignore[method-assign]
    tracker_mod.RouteTracker._match = matched  # type: ignore[method-assign]
    setattr(tracker_mod, "register", kept)  # noqa: B010 (looked up at call time)
    config = method_config("wavego")
    with tempfile.TemporaryDirectory() as tmp:
        for ep in make_suite("calib", n, 0):
            run_episode(ep, config, f"{tmp}/{ep.id}")
    print(f"{len(problems)} registration problems from the first {n} calib episodes "
          f"(WAVE-Go, route setting)")
    for grid in (True, False):
        cfg = dataclasses.replace(DEFAULT_REGISTER, alternative_grid=grid)
        t0 = time.perf_counter()
        out = [register(a, b, e, cfg, alt) for a, b, e, alt, _ in problems]
        dt = time.perf_counter() - t0
        err = np.array([math.hypot(m.dx - p[4][0], m.dy - p[4][1])
                        for m, p in zip(out, problems, strict=True) if m is not None])
        q = np.quantile(err, [0.5, 0.9, 0.99]) if err.size else np.full(3, math.nan)
        print(f"alternative_grid={grid}: accepted {err.size}, wrong (> 0.15 m) "
              f"{int((err > 0.15).sum())}, error p50 / p90 / p99 {q[0] * 1e3:.1f} / "
              f"{q[1] * 1e3:.1f} / {q[2] * 1e3:.1f} mm; {dt:.1f} s "
              f"({1e3 * dt / max(len(problems), 1):.1f} ms a problem)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--static", type=int, default=0, metavar="N")
    ap.add_argument("--closed-loop", type=int, default=0, metavar="N")
    ap.add_argument("--starts", type=int, default=0, metavar="N")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    if not (args.static or args.closed_loop or args.starts):
        ap.error("give --static N, --closed-loop N and/or --starts N")
    if args.static:
        static(args.static, args.seed)
    if args.closed_loop:
        closed_loop(args.closed_loop)
    if args.starts:
        starts(args.starts)


if __name__ == "__main__":
    main()
