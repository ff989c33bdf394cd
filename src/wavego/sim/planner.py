"""Mode-aware shortest feasible path on a scene raster: the reference path and its length l*.

SPL (eq:spl) divides by l*, the shortest path *the robot can actually drive*: wheel mode may not
cross a step zone, only crouch passes under a low barrier, and a mode change costs a stop. So
the search runs over states (cell, mode): in each mode the robot moves on that mode's
traversability mask (8-connected, no corner cutting), and it may change mode along an edge of
`RobotSpec.transitions` only where neither constraint applies (so a transition is never started
half inside a zone). Zones are inflated by about half the robot length, so the constraint holds
for the whole footprint, not just the body centre.

The grid search carries a mild clearance cost (prefer the middle of passages, so a tracking
controller does not clip corners) and a switch penalty (no gratuitous transitions). The
geometric length reported as l* comes from the string-pulled path (line-of-sight shortcuts of
each constant-mode run), which approximates the true shortest path, not the biased grid path.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from wavego.errors import ConfigError, InfeasibleEpisode, InvalidValue
from wavego.robot_spec import DEFAULT_ROBOT, MODES, Mode, RobotSpec
from wavego.sim.scene import SceneGrid

Point = tuple[float, float]

_DIRECTIONS: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1),
)


@dataclass(frozen=True)
class PlannerConfig:
    """How the reference planner reads the raster. Distances in metres."""

    res: float = 0.1  # raster resolution the callers should rasterise at
    robot_radius: float = 0.30  # the body centre keeps this far from anything blocked
    zone_margin: float = 0.55  # half the robot length (0.35) + stopping tolerance and heading slack
    switch_cost: float = 0.5  # metre-equivalent penalty of one mode change
    clearance_weight: float = 0.6  # extra cost factor right at the inflated boundary
    clearance_range: float = 0.4  # beyond robot_radius + this, no clearance cost
    relax_min_run: float = 1.5  # zone-free stretches at least this long go back to start mode

    def __post_init__(self) -> None:
        for name in ("res", "robot_radius", "clearance_range", "relax_min_run"):
            if not getattr(self, name) > 0:
                raise ConfigError(name, getattr(self, name), "must be positive")
        for name in ("zone_margin", "switch_cost", "clearance_weight"):
            if not getattr(self, name) >= 0:
                raise ConfigError(name, getattr(self, name), "must be >= 0")


DEFAULT_PLANNER = PlannerConfig()


@dataclass(frozen=True)
class ModeSwitch:
    """A mode change at waypoint ``index`` (the robot stops there and transitions)."""

    index: int
    src: Mode
    dst: Mode


@dataclass(frozen=True)
class ReferencePath:
    """The planner's answer. ``modes[i]`` is the mode the robot is in after waypoint i, i.e.
    while driving waypoint i → i+1 (for the last waypoint: the final mode, after any switch at
    the goal). ``length`` is the geometric length of ``waypoints``: the episode's l*.
    ``dense`` is the clearance-biased grid path, better suited to tracking than the taut one."""

    waypoints: np.ndarray  # (N, 2) float, string-pulled
    modes: tuple[Mode, ...]  # (N,)
    start_mode: Mode
    switches: tuple[ModeSwitch, ...]
    length: float
    dense: np.ndarray  # (M, 2) float, one point per grid cell
    dense_modes: tuple[Mode, ...]  # (M,)
    cost: float  # the search cost (length + clearance + switch penalties)

    def __post_init__(self) -> None:
        wp = self.waypoints
        if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 1:
            raise InvalidValue("waypoints", wp.shape, "must have shape (N, 2) with N >= 1")
        if len(self.modes) != wp.shape[0]:
            raise InvalidValue("modes", len(self.modes), f"need one per waypoint ({len(wp)})")
        if self.dense.ndim != 2 or len(self.dense_modes) != self.dense.shape[0]:
            raise InvalidValue("dense_modes", len(self.dense_modes), "need one per dense point")
        if not (math.isfinite(self.length) and self.length >= 0):
            raise InvalidValue("length", self.length, "must be finite and >= 0")
        wp.setflags(write=False)
        self.dense.setflags(write=False)

    @property
    def required_modes(self) -> tuple[Mode, ...]:
        """Every mode the path uses, in `MODES` order."""
        used = {self.start_mode, *self.modes}
        return tuple(m for m in MODES if m in used)

    @property
    def final_mode(self) -> Mode:
        return self.modes[-1]

    @property
    def switch_points(self) -> np.ndarray:
        """(S, 2) positions of the mode switches, in order."""
        idx = [s.index for s in self.switches]
        return self.waypoints[idx].reshape(-1, 2)

    def arc_lengths(self) -> np.ndarray:
        """(N,) cumulative length at each waypoint (0 at the start, ``length`` at the goal)."""
        seg = np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])


# --------------------------------------------------------------------------- masks


def clearance(grid: SceneGrid) -> np.ndarray:
    """(ny, nx) distance in metres from each cell centre to the nearest blocked cell centre."""
    dist = np.asarray(ndimage.distance_transform_edt(~grid.blocked), dtype=float)
    return np.asarray(dist * grid.res, dtype=float)


def _zone(layer: np.ndarray, res: float, margin: float) -> np.ndarray:
    """``layer`` grown by ``margin`` metres (cells whose centre lies within it)."""
    if not layer.any():
        return np.zeros_like(layer)
    dist = np.asarray(ndimage.distance_transform_edt(~layer), dtype=float) * res
    return np.asarray(dist <= margin + 1e-9)


@dataclass(frozen=True)
class Masks:
    """The derived layers every mode rule is written in (computed once per grid)."""

    free: np.ndarray  # the body centre may be here (inflated blocked layer)
    step_zone: np.ndarray
    barrier_zone: np.ndarray
    clearance: np.ndarray  # metres to the nearest blocked cell

    @staticmethod
    def of(grid: SceneGrid, config: PlannerConfig = DEFAULT_PLANNER) -> Masks:
        clear = clearance(grid)
        return Masks(
            free=np.asarray(clear >= config.robot_radius - 1e-9),
            step_zone=_zone(grid.step, grid.res, config.zone_margin),
            barrier_zone=_zone(grid.barrier, grid.res, config.zone_margin),
            clearance=clear,
        )

    def traversable(self, mode: Mode) -> np.ndarray:
        if mode is Mode.WHEEL:
            return np.asarray(self.free & ~self.step_zone & ~self.barrier_zone)
        if mode is Mode.WALK:
            return np.asarray(self.free & ~self.barrier_zone)
        return np.asarray(self.free & ~self.step_zone)

    @property
    def neutral(self) -> np.ndarray:
        """Cells where every mode may stand, so a transition may happen here."""
        return np.asarray(self.free & ~self.step_zone & ~self.barrier_zone)


def traversable(grid: SceneGrid, mode: Mode, config: PlannerConfig = DEFAULT_PLANNER
                ) -> np.ndarray:
    """(ny, nx) bool: cells the body centre may occupy in ``mode`` (inflated, zone-aware)."""
    return Masks.of(grid, config).traversable(mode)


# --------------------------------------------------------------------------- geometry


def line_of_sight(grid: SceneGrid, mask: np.ndarray, a: Point, b: Point) -> bool:
    """True when every sample of segment a→b (spacing res/3) falls on a True cell of ``mask``."""
    ax, ay = a
    bx, by = b
    n = max(2, math.ceil(math.hypot(bx - ax, by - ay) / (grid.res / 3)) + 1)
    u = np.linspace(0.0, 1.0, n)
    xs = ax + u * (bx - ax)
    ys = ay + u * (by - ay)
    ny, nx = mask.shape
    ix = np.floor((xs - grid.origin[0]) / grid.res).astype(int)
    iy = np.floor((ys - grid.origin[1]) / grid.res).astype(int)
    if ix.min() < 0 or iy.min() < 0 or ix.max() >= nx or iy.max() >= ny:
        return False
    return bool(mask[iy, ix].all())


def polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0


def string_pull(grid: SceneGrid, mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Greedy line-of-sight shortcut of a grid path: keep a point only where the straight line
    from the last kept point to the next one would leave ``mask``. Endpoints are kept."""
    if len(points) <= 2:
        return points.copy()
    kept = [0]
    anchor = 0
    j = 1
    while j < len(points) - 1:
        if line_of_sight(grid, mask, tuple(points[anchor]), tuple(points[j + 1])):
            j += 1
        else:
            kept.append(j)
            anchor = j
            j += 1
    kept.append(len(points) - 1)
    return points[kept]


# --------------------------------------------------------------------------- search


def _shift(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """b[y, x] = a[y + dy, x + dx], False outside the grid."""
    out = np.zeros_like(a)
    ny, nx = a.shape
    ys, yd = (slice(dy, ny), slice(0, ny - dy)) if dy >= 0 else (slice(0, ny + dy), slice(-dy, ny))
    xs, xd = (slice(dx, nx), slice(0, nx - dx)) if dx >= 0 else (slice(0, nx + dx), slice(-dx, nx))
    out[yd, xd] = a[ys, xs]
    return out


@dataclass
class _Search:
    """One Dijkstra run from a source node (cached: the sampler asks several goals per start)."""

    source: int
    dist: np.ndarray
    pred: np.ndarray


@dataclass
class ModeAwarePlanner:
    """The (cell, mode) graph of one scene raster, built once and queried many times."""

    grid: SceneGrid
    robot: RobotSpec = DEFAULT_ROBOT
    config: PlannerConfig = DEFAULT_PLANNER
    masks: Masks = field(init=False)
    _graph: csr_matrix = field(init=False, repr=False)
    _last: _Search | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        self.masks = Masks.of(self.grid, self.config)
        self._graph = self._build_graph()

    @property
    def _n(self) -> int:
        ny, nx = self.grid.shape
        return ny * nx

    def _cell_cost(self) -> np.ndarray:
        c = self.config
        slack = np.clip(
            (c.robot_radius + c.clearance_range - self.masks.clearance) / c.clearance_range,
            0.0, 1.0)
        return np.asarray(1.0 + c.clearance_weight * slack)

    def _build_graph(self) -> csr_matrix:
        ny, nx = self.grid.shape
        n = self._n
        flat = np.arange(n).reshape(ny, nx)
        cost = self._cell_cost()
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        weights: list[np.ndarray] = []
        for m, mode in enumerate(MODES):
            ok = self.masks.traversable(mode)
            for dy, dx in _DIRECTIONS:
                edge = ok & _shift(ok, dy, dx)
                if dy and dx:  # no corner cutting: both orthogonal neighbours must be free too
                    edge &= _shift(ok, dy, 0) & _shift(ok, 0, dx)
                src = flat[edge]
                dst = src + dy * nx + dx
                step = self.grid.res * math.hypot(dy, dx)
                rows.append(src + m * n)
                cols.append(dst + m * n)
                weights.append(step * 0.5 * (cost.ravel()[src] + cost.ravel()[dst]))
        neutral = self.masks.neutral
        for tr in self.robot.transitions:
            cells = flat[neutral]
            rows.append(cells + tr.src.index * n)
            cols.append(cells + tr.dst.index * n)
            weights.append(np.full(cells.shape, max(self.config.switch_cost, 1e-6)))
        r = np.concatenate(rows)
        return csr_matrix((np.concatenate(weights), (r, np.concatenate(cols))),
                          shape=(3 * n, 3 * n))

    def _node(self, point: Point, mode: Mode) -> int:
        iy, ix = self.grid.cell(*point)
        return mode.index * self._n + iy * self.grid.shape[1] + ix

    def _search(self, start: Point, start_mode: Mode) -> _Search:
        iy, ix = self.grid.cell(*start)
        if not self.masks.traversable(start_mode)[iy, ix]:
            raise InfeasibleEpisode(
                f"start {start} is not traversable in {start_mode.value} mode "
                f"(inside an obstacle, its inflation or a zone that mode cannot enter)")
        source = self._node(start, start_mode)
        if self._last is None or self._last.source != source:
            dist, pred = dijkstra(self._graph, directed=True, indices=source,
                                  return_predecessors=True)
            self._last = _Search(source, np.asarray(dist), np.asarray(pred))
        return self._last

    def cost_field(self, start: Point, start_mode: Mode = Mode.WHEEL) -> np.ndarray:
        """(ny, nx) search cost from ``start`` to each cell, any mode (inf: unreachable)."""
        s = self._search(start, start_mode)
        ny, nx = self.grid.shape
        return np.asarray(s.dist.reshape(3, ny, nx).min(axis=0))

    def plan(self, start: Point, goal: Point, start_mode: Mode = Mode.WHEEL,
             goal_mode: Mode | None = None) -> ReferencePath:
        """Shortest feasible path from ``start`` (in ``start_mode``) to ``goal``, ending in
        ``goal_mode`` when given. Raises InfeasibleEpisode when there is none."""
        s = self._search(start, start_mode)
        modes = MODES if goal_mode is None else (goal_mode,)
        targets = [self._node(goal, m) for m in modes]
        target = min(targets, key=lambda t: s.dist[t])
        if not math.isfinite(s.dist[target]):
            wanted = "" if goal_mode is None else f" ending in {goal_mode.value} mode"
            raise InfeasibleEpisode(
                f"no mode-aware path from start {start} ({start_mode.value}) to goal {goal}"
                f"{wanted}")
        nodes = [target]
        while nodes[-1] != s.source:
            nodes.append(int(s.pred[nodes[-1]]))
        nodes.reverse()
        return self._assemble(nodes, start, goal, start_mode, goal_mode,
                              float(s.dist[target]))

    def _assemble(self, nodes: list[int], start: Point, goal: Point, start_mode: Mode,
                  goal_mode: Mode | None, cost: float) -> ReferencePath:
        n, nx = self._n, self.grid.shape[1]
        cells: list[tuple[int, int]] = []
        cell_modes: list[Mode] = []  # the mode after any switch in that cell
        for node in nodes:
            m, c = divmod(node, n)
            iy, ix = divmod(c, nx)
            if cells and cells[-1] == (iy, ix):
                cell_modes[-1] = MODES[m]  # a switch in place
                continue
            cells.append((iy, ix))
            cell_modes.append(MODES[m])
        if len(cells) == 1:  # start and goal share a cell
            cells.append(cells[0])
            cell_modes.insert(0, start_mode)
        cell_modes = self._relax(cells, cell_modes, start_mode, goal_mode)
        dense = np.array([self.grid.centre(iy, ix) for iy, ix in cells], dtype=float)
        dense[0], dense[-1] = start, goal
        switch_at = [i for i, m in enumerate(cell_modes)
                     if m != (cell_modes[i - 1] if i else start_mode)]
        # String-pull each constant-mode run between switch points (which stay fixed).
        cuts = sorted({0, len(dense) - 1, *switch_at})
        pieces: list[np.ndarray] = []
        piece_modes: list[Mode] = []
        index_of_cut: dict[int, int] = {}
        for a, b in itertools.pairwise(cuts):
            mode = cell_modes[a]
            pulled = string_pull(self.grid, self.masks.traversable(mode), dense[a:b + 1])
            index_of_cut[a] = sum(len(p) for p in pieces)
            pieces.append(pulled[:-1])
            piece_modes += [mode] * (len(pulled) - 1)
        index_of_cut[cuts[-1]] = sum(len(p) for p in pieces)
        pieces.append(dense[-1:])
        piece_modes.append(cell_modes[-1])
        waypoints = np.concatenate(pieces, axis=0)
        switches = tuple(ModeSwitch(index_of_cut[i], cell_modes[i - 1] if i else start_mode,
                                    cell_modes[i]) for i in switch_at)
        return ReferencePath(
            waypoints=waypoints, modes=tuple(piece_modes), start_mode=start_mode,
            switches=switches, length=polyline_length(waypoints), dense=dense,
            dense_modes=tuple(cell_modes), cost=cost)

    def _relax(self, cells: list[tuple[int, int]], modes: list[Mode], start_mode: Mode,
               goal_mode: Mode | None) -> list[Mode]:
        """Drive in ``start_mode`` wherever the path is out of every zone for at least
        ``relax_min_run``: the search charges length, not time, so after a step zone it has no
        reason to switch back to the (fast) start mode; this puts the switch at the zone exit."""
        neutral = [bool(self.masks.neutral[c]) for c in cells]
        out = list(modes)
        min_cells = math.ceil(self.config.relax_min_run / self.grid.res)
        i = 0
        while i < len(cells):
            if not neutral[i]:
                i += 1
                continue
            j = i
            while j + 1 < len(cells) and neutral[j + 1]:
                j += 1
            last = j == len(cells) - 1
            before = out[i - 1] if i else start_mode
            long = j - i + 1 >= min_cells
            if last:  # drive on in the start mode (or, if short, as arrived); switch at goal
                end_mode = goal_mode or start_mode
                cruise = start_mode if long else before
                if self._can_switch(before, cruise) and self._can_switch(cruise, end_mode):
                    out[i:j] = [cruise] * (j - i)
                    out[j] = end_mode
            elif (long or i == 0) and self._can_switch(before, start_mode) \
                    and self._can_switch(start_mode, modes[j]):
                out[i:j] = [start_mode] * (j - i)
            i = j + 1
        return out

    def _can_switch(self, src: Mode, dst: Mode) -> bool:
        return src == dst or self.robot.transition(src, dst) is not None


def plan_path(grid: SceneGrid, start: Point, goal: Point, start_mode: Mode = Mode.WHEEL,
              goal_mode: Mode | None = None, robot: RobotSpec = DEFAULT_ROBOT,
              config: PlannerConfig = DEFAULT_PLANNER) -> ReferencePath:
    """One-shot `ModeAwarePlanner(grid, robot, config).plan(...)`."""
    return ModeAwarePlanner(grid, robot, config).plan(start, goal, start_mode, goal_mode)


# A controller tracking the path needs more room than l* assumes: turning on the spot sweeps
# the footprint's corners out to its half-diagonal (≈ 0.38 m) plus the executor's margin.
TRACKING_PLANNER = PlannerConfig(robot_radius=0.40)


def plan_tracking_path(grid: SceneGrid, start: Point, goal: Point,
                       start_mode: Mode = Mode.WHEEL) -> ReferencePath:
    """The path a controller should follow: planned with corner room to spare
    (`TRACKING_PLANNER`), falling back to the reference planner where that is infeasible
    (a narrow door, a start pressed against a wall). l* stays `plan_path`'s."""
    try:
        return plan_path(grid, start, goal, start_mode, config=TRACKING_PLANNER)
    except InfeasibleEpisode:
        return plan_path(grid, start, goal, start_mode)
