"""Episode specs, the five suites, and their JSONL files.

An episode is a frozen spec saved to disk, so every method in a comparison runs identical
episodes: the scene (family + seed rebuild it exactly), start pose, goal, goal-image pose,
terminal-mode requirement, moving-obstacle schedule, timeout and the mode-aware reference
length l* (eq:spl). Episodes without a feasible reference path are never emitted.

Suites: ``train`` and ``calib`` (risk calibration) and the test suites ``id``, ``scene_ood``
(held-out layout family B) and ``dynamic_ood`` (id layouts, new mover dynamics). Scene seeds
are disjoint per split. ``dynamic_ood`` draws its layouts, starts and goals from the *same*
stream as ``id`` — ``make_suite("dynamic_ood", n, s)`` is ``make_suite("id", n, s)`` with the
movers replaced — so the two suites differ in the dynamics only. Suite definitions are fixed
before any method is evaluated; change them only with a new SPEC_VERSION.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wavego import _json
from wavego._atomic import write_text
from wavego.errors import ConfigError, EpisodeFileError, InfeasibleEpisode, InvalidValue
from wavego.robot_spec import MODES, Mode
from wavego.sim.episode_limits import check_bounds
from wavego.sim.planner import DEFAULT_PLANNER, ModeAwarePlanner, ReferencePath, line_of_sight
from wavego.sim.scene import (
    FAMILIES,
    FAMILY_A,
    FAMILY_B,
    Kind,
    LayoutFamily,
    Scene,
    generate_scene,
)
from wavego.sim.schedule import MovingObstacle, dynamic_ood_schedule, id_schedule

SPEC_VERSION = 1
SUITES: tuple[str, ...] = ("train", "calib", "id", "scene_ood", "dynamic_ood")
# Episodes per test suite (the paper's 99; the shipped episodes/*.jsonl): the most a verb that
# generates one suite by index (`wavego run --episode`) hands out. `make_suite` itself draws
# any n (training and calibration collect hundreds).
SUITE_SIZE = 99

Schedule = Callable[..., tuple[MovingObstacle, ...]]


@dataclass(frozen=True)
class SuiteDef:
    """What a suite draws from: layout family, its scene-seed range, the mover pattern, and
    the stream key of its layouts (shared by ``id`` and ``dynamic_ood``)."""

    name: str
    family: LayoutFamily
    seed_range: tuple[int, int]  # [lo, hi)
    dynamics: str  # "id" or "dynamic_ood"
    layout_key: int


SUITE_DEFS: dict[str, SuiteDef] = {
    "train": SuiteDef("train", FAMILY_A, (0, 1_000_000), "id", 1),
    "calib": SuiteDef("calib", FAMILY_A, (1_000_000, 2_000_000), "id", 2),
    "id": SuiteDef("id", FAMILY_A, (2_000_000, 3_000_000), "id", 3),
    "scene_ood": SuiteDef("scene_ood", FAMILY_B, (3_000_000, 4_000_000), "id", 4),
    "dynamic_ood": SuiteDef("dynamic_ood", FAMILY_A, (2_000_000, 3_000_000), "dynamic_ood", 3),
}
_SCHEDULES: dict[str, Schedule] = {"id": id_schedule, "dynamic_ood": dynamic_ood_schedule}


@dataclass(frozen=True)
class TimeoutConfig:
    """timeout = min(cap_s, base_s + per_metre_s · l*): generous enough to wait for movers."""

    base_s: float = 25.0
    per_metre_s: float = 3.0
    cap_s: float = 80.0

    def __post_init__(self) -> None:
        if not (0 < self.base_s <= self.cap_s and self.per_metre_s >= 0):
            raise ConfigError("timeout", self, "need 0 < base_s <= cap_s and per_metre_s >= 0")

    def timeout(self, l_star: float) -> float:
        return round(min(self.cap_s, self.base_s + self.per_metre_s * l_star), 2)


@dataclass(frozen=True)
class SamplingConfig:
    """How starts and goals are drawn (metres unless said)."""

    l_star_range: tuple[float, float] = (3.0, 15.0)
    max_doors: int = 2  # doors crossed along the reference path
    other_room_prob: float = 0.85  # goal in another room than the start
    keep_visible_prob: float = 0.6  # a goal in sight from the start is kept with this chance
    terminal_prob: float = 0.3  # share of episodes that end in the crouched posture
    goal_radius: float = 0.5
    pose_clearance: float = 0.45  # start/goal keep this far from anything blocked (turn on spot)
    room_margin: float = 0.4
    tries_per_scene: int = 12
    max_scenes: int = 200
    timeout: TimeoutConfig = field(default_factory=TimeoutConfig)

    def __post_init__(self) -> None:
        lo, hi = self.l_star_range
        if not 0 < lo < hi:
            raise ConfigError("l_star_range", self.l_star_range, "need 0 < min < max")
        for name in ("other_room_prob", "keep_visible_prob", "terminal_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(name, getattr(self, name), "must be a probability")


DEFAULT_SAMPLING = SamplingConfig()


# An episode id names a folder of every run (OUT/episodes/<id>/): one safe file name, never a
# path. fullmatch, not ``$``: ``$`` would let a trailing newline through.
EPISODE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
EPISODE_ID_RULE = ("1-128 characters of A-Z a-z 0-9 . _ -, starting with a letter or digit, "
                   "without '..' (an id is a folder name, never a path)")


def check_episode_id(value: object) -> str:
    """``value`` if it is a safe episode id (`EPISODE_ID`), else InvalidValue naming ``id``."""
    if not isinstance(value, str) or EPISODE_ID.fullmatch(value) is None or ".." in value:
        raise InvalidValue("id", value, f"must be {EPISODE_ID_RULE}")
    return value


def _finite(name: str, values: Iterable[float]) -> None:
    for v in values:
        if isinstance(v, bool) or not isinstance(v, float | int) or not math.isfinite(v):
            raise InvalidValue(name, v, "must be a finite number")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode, exactly as every method runs it. Poses are (x, y, yaw) in m, m, rad."""

    id: str
    suite: str
    family: str
    scene_seed: int
    start: tuple[float, float, float]
    goal: tuple[float, float]
    goal_image_pose: tuple[float, float, float]
    obstacles: tuple[MovingObstacle, ...]
    timeout_s: float
    l_star: float
    ref_modes: tuple[Mode, ...]
    terminal_mode: Mode | None = None
    goal_radius: float = 0.5
    start_mode: Mode = Mode.WHEEL
    version: int = SPEC_VERSION

    def __post_init__(self) -> None:
        if self.version != SPEC_VERSION:
            raise InvalidValue("version", self.version, f"this code reads version {SPEC_VERSION}")
        check_episode_id(self.id)
        if self.suite not in SUITE_DEFS:
            raise InvalidValue("suite", self.suite, f"must be one of {SUITES}")
        sd = SUITE_DEFS[self.suite]
        if self.family != sd.family.name:
            raise InvalidValue("family", self.family,
                               f"suite {self.suite} uses family {sd.family.name}")
        lo, hi = sd.seed_range
        if isinstance(self.scene_seed, bool) or not lo <= self.scene_seed < hi:
            raise InvalidValue("scene_seed", self.scene_seed,
                               f"suite {self.suite} uses [{lo}, {hi})")
        for name, n in (("start", 3), ("goal", 2), ("goal_image_pose", 3)):
            value = getattr(self, name)
            if len(value) != n:
                raise InvalidValue(name, value, f"need {n} numbers")
            _finite(name, value)
        _finite("timeout_s", [self.timeout_s])
        _finite("l_star", [self.l_star])
        _finite("goal_radius", [self.goal_radius])
        for name in ("timeout_s", "l_star", "goal_radius"):
            if not getattr(self, name) > 0:
                raise InvalidValue(name, getattr(self, name), "must be positive")
        if self.terminal_mode not in (None, Mode.CROUCH):
            raise InvalidValue("terminal_mode", self.terminal_mode, "must be None or crouch")
        if not self.ref_modes or any(m not in MODES for m in self.ref_modes):
            raise InvalidValue("ref_modes", self.ref_modes, "a non-empty subset of the modes")
        if self.start_mode not in self.ref_modes:
            raise InvalidValue("ref_modes", self.ref_modes, "must include the start mode")
        if not all(isinstance(o, MovingObstacle) for o in self.obstacles):
            raise InvalidValue("obstacles", self.obstacles, "must be MovingObstacle values")
        check_bounds(self)

    def scene(self) -> Scene:
        """The episode's static world, rebuilt from (family, seed)."""
        return generate_scene(FAMILIES[self.family], self.scene_seed)

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": self.version, "id": self.id, "suite": self.suite, "family": self.family,
            "scene_seed": self.scene_seed, "start": list(self.start),
            "start_mode": self.start_mode.value, "goal": list(self.goal),
            "goal_radius": self.goal_radius, "goal_image_pose": list(self.goal_image_pose),
            "terminal_mode": None if self.terminal_mode is None else self.terminal_mode.value,
            "obstacles": [o.to_dict() for o in self.obstacles], "timeout_s": self.timeout_s,
            "l_star": self.l_star, "ref_modes": [m.value for m in self.ref_modes],
        }


# --------------------------------------------------------------------------- JSONL


class _FieldError(Exception):
    def __init__(self, field: str, reason: str, value: Any = None) -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason
        self.value = value


def _get(d: dict[str, Any], key: str, prefix: str = "") -> Any:
    if key not in d:
        raise _FieldError(prefix + key, "missing")
    return d[key]


def _num(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _FieldError(name, f"expected a number, got {type(value).__name__} "
                                f"{_shown(value)}")
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise _FieldError(name, "must be a finite number", value) from None


def _shown(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _vec(value: Any, name: str, n: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise _FieldError(name, f"expected a list of {n} numbers, got {value!r}")
    return tuple(_num(v, f"{name}[{i}]") for i, v in enumerate(value))


def _typed(value: Any, name: str, kind: type) -> Any:
    if (isinstance(value, bool) and kind is not bool) or not isinstance(value, kind):
        raise _FieldError(name, f"expected {kind.__name__}, got {type(value).__name__} {value!r}")
    return value


def _mode(value: Any, name: str) -> Mode:
    try:
        return Mode(_typed(value, name, str))
    except ValueError:
        raise _FieldError(name, f"unknown mode {value!r}") from None


def _obstacle(d: Any, name: str) -> MovingObstacle:
    _typed(d, name, dict)
    pre = name + "."
    known = {"radius", "height", "rgba", "waypoints", "speed", "start_time", "ping_pong"}
    extra = sorted(set(d) - known)
    if extra:
        raise _FieldError(pre + extra[0], "unknown field")
    pts = _typed(_get(d, "waypoints", pre), pre + "waypoints", list)
    rgba = _vec(_get(d, "rgba", pre), pre + "rgba", 4)
    try:
        return MovingObstacle(
            radius=_num(_get(d, "radius", pre), pre + "radius"),
            height=_num(_get(d, "height", pre), pre + "height"),
            rgba=(rgba[0], rgba[1], rgba[2], rgba[3]),
            waypoints=tuple((p[0], p[1]) for p in
                            (_vec(p, f"{pre}waypoints[{i}]", 2) for i, p in enumerate(pts))),
            speed=_num(_get(d, "speed", pre), pre + "speed"),
            start_time=_num(_get(d, "start_time", pre), pre + "start_time"),
            ping_pong=_typed(_get(d, "ping_pong", pre), pre + "ping_pong", bool))
    except InvalidValue as e:
        raise _FieldError(pre + e.field, e.reason, e.value) from None


_FIELDS = ("version", "id", "suite", "family", "scene_seed", "start", "start_mode", "goal",
           "goal_radius", "goal_image_pose", "terminal_mode", "obstacles", "timeout_s",
           "l_star", "ref_modes")


def spec_from_dict(d: Any) -> EpisodeSpec:
    """Decode one JSON object; raises InvalidValue naming the field (dotted for obstacles)."""
    try:
        return _decode(d)
    except _FieldError as e:
        raise InvalidValue(e.field, e.value, e.reason) from None


def _episode_id(value: Any) -> str:
    _typed(value, "id", str)
    try:
        return check_episode_id(value)
    except InvalidValue as e:
        raise _FieldError("id", e.reason, value) from None


def _decode(d: Any) -> EpisodeSpec:
    if not isinstance(d, dict):
        raise _FieldError("<line>", f"expected a JSON object, got {type(d).__name__}")
    version = _typed(_get(d, "version"), "version", int)
    if version != SPEC_VERSION:
        raise _FieldError("version", f"version {version} != {SPEC_VERSION} (this code)")
    extra = sorted(set(d) - set(_FIELDS))
    if extra:
        raise _FieldError(extra[0], "unknown field")
    for key in _FIELDS:
        _get(d, key)
    start, goal = _vec(d["start"], "start", 3), _vec(d["goal"], "goal", 2)
    image = _vec(d["goal_image_pose"], "goal_image_pose", 3)
    terminal = None if d["terminal_mode"] is None else _mode(d["terminal_mode"], "terminal_mode")
    obstacles = _typed(d["obstacles"], "obstacles", list)
    modes = _typed(d["ref_modes"], "ref_modes", list)
    try:
        return EpisodeSpec(
            id=_episode_id(d["id"]), suite=_typed(d["suite"], "suite", str),
            family=_typed(d["family"], "family", str),
            scene_seed=_typed(d["scene_seed"], "scene_seed", int),
            start=(start[0], start[1], start[2]), goal=(goal[0], goal[1]),
            goal_image_pose=(image[0], image[1], image[2]),
            obstacles=tuple(_obstacle(o, f"obstacles[{i}]") for i, o in enumerate(obstacles)),
            timeout_s=_num(d["timeout_s"], "timeout_s"), l_star=_num(d["l_star"], "l_star"),
            ref_modes=tuple(_mode(m, f"ref_modes[{i}]") for i, m in enumerate(modes)),
            terminal_mode=terminal, goal_radius=_num(d["goal_radius"], "goal_radius"),
            start_mode=_mode(d["start_mode"], "start_mode"), version=version)
    except InvalidValue as e:
        raise _FieldError(e.field, e.reason, e.value) from None


def write_episodes(path: str | os.PathLike[str], specs: Iterable[EpisodeSpec]) -> None:
    """Write one JSON object per line, atomically (temp file in the same folder, then rename)."""
    text = "".join(json.dumps(s.to_dict(), separators=(",", ":")) + "\n" for s in specs)
    write_text(path, text)


def read_episodes(path: str | os.PathLike[str]) -> list[EpisodeSpec]:
    """Read a JSONL episode file; any defect raises EpisodeFileError with line and field."""
    out = []
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed by the with below
    except OSError as e:  # missing, a folder, unreadable: a bad input, not a traceback
        raise EpisodeFileError(str(path), 0, "<file>", e.strerror or type(e).__name__) from None
    with f:
        for line_no, raw in enumerate(f, start=1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as e:
                raise EpisodeFileError(str(path), line_no, "<bytes>", f"not UTF-8: {e.reason}"
                                       ) from None
            if not line.strip():
                continue
            try:
                d = _json.loads(line)
            except _json.JsonError as e:  # malformed, nested too deeply, a huge integer
                raise EpisodeFileError(str(path), line_no, "<json>", str(e)) from None
            try:
                out.append(_decode(d))
            except _FieldError as e:
                shown = "" if e.value is None else f" (got {_shown(e.value)})"
                raise EpisodeFileError(str(path), line_no, e.field, e.reason + shown) from None
    return out


# --------------------------------------------------------------------------- sampling


@dataclass
class _World:
    """One sampled scene with the derived data the sampler needs."""

    scene: Scene
    planner: ModeAwarePlanner
    room_of: np.ndarray  # (ny, nx) room index of each cell, -1 outside rooms
    pose_ok: np.ndarray  # (ny, nx) cells a start or goal may sit in

    @staticmethod
    def build(scene: Scene, cfg: SamplingConfig) -> _World:
        grid = scene.rasterize(DEFAULT_PLANNER.res)
        planner = ModeAwarePlanner(grid)
        ny, nx = grid.shape
        xs = grid.origin[0] + (np.arange(nx) + 0.5) * grid.res
        ys = grid.origin[1] + (np.arange(ny) + 0.5) * grid.res
        gx, gy = np.meshgrid(xs, ys)
        room_of = np.full((ny, nx), -1)
        inner = np.zeros((ny, nx), dtype=bool)
        m = cfg.room_margin
        for k, r in enumerate(scene.rooms):
            room_of[(gx >= r.x0) & (gx <= r.x1) & (gy >= r.y0) & (gy <= r.y1)] = k
            inner |= (gx >= r.x0 + m) & (gx <= r.x1 - m) & (gy >= r.y0 + m) & (gy <= r.y1 - m)
        masks = planner.masks
        pose_ok = inner & masks.neutral & (masks.clearance >= cfg.pose_clearance)
        return _World(scene, planner, room_of, pose_ok)

    def doors_crossed(self, ref: ReferencePath) -> int:
        rooms = [int(self.room_of[self.planner.grid.cell(x, y)]) for x, y in ref.dense]
        seq = [r for r in rooms if r >= 0]
        return sum(1 for a, b in itertools.pairwise(seq) if a != b)

    def visible(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        g = self.planner.grid
        return line_of_sight(g, ~g.blocked, a, b)


def _pick_cell(rng: np.random.Generator, world: _World, mask: np.ndarray) -> tuple[float, float]:
    iy, ix = np.nonzero(mask)
    k = int(rng.integers(len(iy)))
    x, y = world.planner.grid.centre(int(iy[k]), int(ix[k]))
    jitter = world.planner.grid.res * 0.4
    return (x + float(rng.uniform(-jitter, jitter)), y + float(rng.uniform(-jitter, jitter)))


GOAL_VIEW_DISTANCE = 2.5  # m: a landmark about this far away fills part of the goal image


def _goal_image_yaw(world: _World, goal: tuple[float, float]) -> float:
    """Face a visible landmark of the goal room, preferring one about `GOAL_VIEW_DISTANCE`
    away: a panel right in front of the camera fills the image and shows no place around it."""
    room = int(world.room_of[world.planner.grid.cell(*goal)])
    marks = [e for e in world.scene.of_kind(Kind.LANDMARK)
             if room >= 0 and world.scene.rooms[room].contains(e.x, e.y)]
    marks.sort(key=lambda e: abs(math.hypot(e.x - goal[0], e.y - goal[1]) - GOAL_VIEW_DISTANCE))
    for e in marks:
        d = math.hypot(e.x - goal[0], e.y - goal[1])
        back = min(0.25, d / 2) / max(d, 1e-9)  # aim at the panel's face, not inside it
        face = (e.x + (goal[0] - e.x) * back, e.y + (goal[1] - e.y) * back)
        if world.visible(goal, face):
            return math.atan2(e.y - goal[1], e.x - goal[0])
    if marks:
        return math.atan2(marks[0].y - goal[1], marks[0].x - goal[0])
    centre = world.scene.rooms[room].centre if room >= 0 else goal
    return math.atan2(centre[1] - goal[1], centre[0] - goal[0])


@dataclass(frozen=True)
class _Draw:
    world: _World
    scene_seed: int
    start: tuple[float, float, float]
    goal: tuple[float, float]
    terminal: Mode | None
    ref: ReferencePath


def _try_scene(rng: np.random.Generator, world: _World, seed: int, cfg: SamplingConfig
               ) -> _Draw | None:
    if not world.pose_ok.any():
        return None
    lo, hi = cfg.l_star_range
    for _ in range(cfg.tries_per_scene):
        sx, sy = _pick_cell(rng, world, world.pose_ok)
        yaw = float(rng.uniform(-math.pi, math.pi))
        cost = world.planner.cost_field((sx, sy))
        start_room = int(world.room_of[world.planner.grid.cell(sx, sy)])
        near = world.pose_ok & (cost >= lo) & (cost <= hi * 1.3)
        other = near & (world.room_of != start_room)
        pool = other if (other.any() and rng.uniform() < cfg.other_room_prob) else near
        if not pool.any():
            continue
        # Aim at a uniformly drawn length, so long episodes are not crowded out by the many
        # cells near the start (the search cost runs ~10 % above the taut length).
        aimed = pool & (np.abs(cost - 1.1 * float(rng.uniform(lo, hi))) <= 1.5)
        goal = _pick_cell(rng, world, aimed if aimed.any() else pool)
        terminal = Mode.CROUCH if rng.uniform() < cfg.terminal_prob else None
        if world.visible((sx, sy), goal) and rng.uniform() >= cfg.keep_visible_prob:
            continue
        try:
            # l* and ref_modes describe the way there; a terminal posture is taken at the goal
            # (a neutral cell, so every transition is admissible there) and adds no length.
            ref = world.planner.plan((sx, sy), goal, Mode.WHEEL)
        except InfeasibleEpisode:
            continue
        if not lo <= ref.length <= hi or world.doors_crossed(ref) > cfg.max_doors:
            continue
        return _Draw(world, seed, (sx, sy, yaw), goal, terminal, ref)
    return None


def _r(x: float, nd: int = 4) -> float:
    return round(float(x), nd)


def _episode(index: int, sd: SuiteDef, draw: _Draw, obstacles: tuple[MovingObstacle, ...],
             cfg: SamplingConfig) -> EpisodeSpec:
    gx, gy = draw.goal
    return EpisodeSpec(
        id=f"{sd.name}-{index:04d}", suite=sd.name, family=sd.family.name,
        scene_seed=draw.scene_seed,
        start=(_r(draw.start[0]), _r(draw.start[1]), _r(draw.start[2])),
        goal=(_r(gx), _r(gy)),
        goal_image_pose=(_r(gx), _r(gy), _r(_goal_image_yaw(draw.world, draw.goal))),
        obstacles=obstacles, timeout_s=cfg.timeout.timeout(draw.ref.length),
        l_star=_r(draw.ref.length), ref_modes=draw.ref.required_modes,
        terminal_mode=draw.terminal, goal_radius=cfg.goal_radius)


def make_suite(suite: str, n: int, seed: int, config: SamplingConfig = DEFAULT_SAMPLING
               ) -> list[EpisodeSpec]:
    """``n`` episodes of ``suite``, a pure function of (suite, n, seed, config).

    Layouts, starts and goals come from a stream keyed by the suite's layout key, the movers
    from a second stream keyed by the suite itself, both derived from ``seed`` alone."""
    if suite not in SUITE_DEFS:
        raise ConfigError("suite", suite, f"must be one of {SUITES}")
    if n < 0:
        raise ConfigError("n", n, "must be >= 0")
    sd = SUITE_DEFS[suite]
    layout_rng = np.random.default_rng([seed, 0x1A, sd.layout_key])
    dyn_rng = np.random.default_rng([seed, 0xD1, SUITES.index(suite)])
    schedule = _SCHEDULES[sd.dynamics]
    out: list[EpisodeSpec] = []
    for index in range(n):
        draw = _draw(layout_rng, sd, config)
        horizon = config.timeout.timeout(draw.ref.length)
        movers = schedule(dyn_rng, draw.world.scene, draw.ref, grid=draw.world.planner.grid,
                          horizon_s=horizon)
        out.append(_episode(index, sd, draw, movers, config))
    return out


def _draw(rng: np.random.Generator, sd: SuiteDef, cfg: SamplingConfig) -> _Draw:
    lo, hi = sd.seed_range
    for _ in range(cfg.max_scenes):
        seed = int(rng.integers(lo, hi))
        world = _World.build(generate_scene(sd.family, seed), cfg)
        draw = _try_scene(rng, world, seed, cfg)
        if draw is not None:
            return draw
    raise ConfigError("suite", sd.name, f"no feasible episode in {cfg.max_scenes} scenes")
