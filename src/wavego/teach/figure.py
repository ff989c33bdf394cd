"""A picture of one route: the top-down map with the nodes where they were really taken (by
required mode), the same nodes as the traversal's odometry placed them (the drift), and a
strip of node images ending with the goal image."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from wavego.route.memory import Route
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.figure import MODE_COLOURS, draw_map
from wavego.teach.record import compose


def strip_indices(n: int, k: int) -> list[int]:
    """Up to ``k`` node indices spread evenly over ``n`` nodes, first and last included."""
    if n <= k:
        return list(range(n))
    return sorted({round(i * (n - 1) / (k - 1)) for i in range(k)})


def route_figure(path: Path, episode: EpisodeSpec, route: Route, strip: int = 10) -> Path:
    """Write the map and the node strip of ``route`` to ``path`` (PNG)."""
    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, strip, height_ratios=[4.2, 1])
    ax = fig.add_subplot(grid[0, :])
    draw_map(ax, episode.scene(), dataclasses.replace(episode, obstacles=()))  # as recorded
    true = route.true_poses
    odo = np.array([compose(episode.start, (float(p[0]), float(p[1]), float(p[2])))
                    for p in route.poses])
    ax.plot(true[:, 0], true[:, 1], "-", color="0.3", lw=0.8, zorder=3)
    ax.plot(odo[:, 0], odo[:, 1], ":", color="k", lw=0.9, zorder=3, label="odometry")
    for i in range(route.n):
        colour = MODE_COLOURS[route.modes[i]]
        ax.plot(true[i, 0], true[i, 1], "o", ms=4.5, color=colour, zorder=4)
        ax.plot(odo[i, 0], odo[i, 1], "x", ms=3.5, color=colour, zorder=4)
    for i in strip_indices(route.n, strip):
        ax.annotate(str(i), (true[i, 0], true[i, 1]), fontsize=7, xytext=(3, 3),
                    textcoords="offset points", zorder=5)
    s = route.stats
    ax.set_title(f"{episode.id}: route of {route.n} nodes, {route.length:.1f} m by odometry "
                 f"({s.true_length:.1f} m driven); drift at the goal {s.goal_drift_m:.2f} m "
                 f"(o: true node, x: odometry)", fontsize=9)
    for col, i in enumerate(strip_indices(route.n, strip)):
        cell = fig.add_subplot(grid[1, col])
        cell.imshow(route.rgb[i])
        cell.set_title(f"{i} {route.modes[i].value}" + (" goal" if i == route.n - 1 else ""),
                       fontsize=7)
        cell.axis("off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
