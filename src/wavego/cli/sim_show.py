"""Draw one episode: top-down map with the reference and expert paths, plus first-person
RGB, depth and goal-image panels.

    wavego sim show --suite id --episode 0 --out docs/episode.png

Folders of ``--out`` that do not exist are created, and it says so.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from wavego.cli._common import add_episode_args, load_episodes
from wavego.sim.env import ImageNavEnv
from wavego.sim.figure import episode_figure
from wavego.sim.planner import DEFAULT_PLANNER, plan_path
from wavego.sim.rollout import run_expert


def missing_folder(path: Path) -> Path | None:
    """The topmost folder above ``path`` that does not exist yet (None: its folder exists)."""
    top = None
    for parent in path.parents:
        if parent.exists():
            break
        top = parent
    return top


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego sim show", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_episode_args(p, n_default=0)
    p.add_argument("--episode", type=int, default=0, help="index in the suite")
    p.add_argument("--out", type=Path, required=True, help="PNG file to write")
    p.add_argument("--no-expert", action="store_true", help="draw the start only")
    args = p.parse_args(list(argv))
    if args.n == 0:
        args.n = args.episode + 1
    episodes = load_episodes(args)
    if not 0 <= args.episode < len(episodes):
        raise SystemExit(f"--episode {args.episode} outside [0, {len(episodes)})")
    ep = episodes[args.episode]
    env = ImageNavEnv()
    obs, _ = env.reset(seed=0, options={"episode": ep})
    world = env.world
    if world is None:
        raise SystemExit("env.reset() built no world")
    scene = world.scene
    x, y, _ = ep.start
    ref = plan_path(scene.rasterize(DEFAULT_PLANNER.res), (x, y), ep.goal)
    rgb, depth = obs["rgb"], obs["depth"]
    driven = modes = None
    caption = f"suite {ep.suite}\nscene {ep.family}/{ep.scene_seed}\nmovers {len(ep.obstacles)}"
    if not args.no_expert:
        r = run_expert(env, ep)
        driven, modes = r.poses[:, :2], r.modes
        m = r.metrics
        caption += (f"\n\nexpert:\nsuccess {m.success}\nSPL {m.spl:.2f}\n"
                    f"path {m.path_length:.1f} m\ncollisions {m.collisions}\n"
                    f"time {m.completion_time:.1f} s")
    created = missing_folder(args.out)
    out = episode_figure(args.out, scene, ep, rgb, depth, obs["goal_rgb"], ref, driven, modes,
                         caption)
    if created is not None:
        below = "" if created == args.out.parent else f" (and {args.out.parent} in it)"
        print(f"created the folder {created}{below}")
    print(f"wrote {out}")
    return 0
