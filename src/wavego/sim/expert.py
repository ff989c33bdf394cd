"""The privileged expert: plans on the true map, tracks the path, yields to moving obstacles,
switches modes at zone boundaries, satisfies the terminal posture and declares done.

It reads the world's true state (pose, mode, the movers' schedules), so it is an upper
reference and a data generator, never a method under test. It proves the episodes solvable.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from wavego._angles import wrap as _wrap
from wavego.robot_spec import Mode
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.planner import DEFAULT_PLANNER, ReferencePath, plan_path
from wavego.sim.world import World
from wavego.sim.yielding import expected_position


@dataclass(frozen=True)
class ExpertConfig:
    cruise: tuple[tuple[Mode, float], ...] = ((Mode.WHEEL, 1.0), (Mode.WALK, 0.6),
                                              (Mode.CROUCH, 0.3))
    lookahead: float = 0.45  # m, pure-pursuit look-ahead along the dense path
    heading_gain: float = 2.5
    turn_in_place: float = 0.7  # rad: above this heading error, rotate before driving
    switch_tolerance: float = 0.15  # m from a switch point to stop and transition
    goal_tolerance: float = 0.25  # m from the goal to stop (the goal region is larger)
    face_tolerance: float = 0.1  # rad: facing the goal image's heading closely enough
    settle_speed: float = 0.03  # m/s: stationary enough to start a transition
    yield_horizon: float = 2.0  # s of mover motion checked ahead
    yield_margin: float = 0.55  # m beyond the mover radius kept clear of the robot path
    stuck_s: float = 6.0  # replan when no progress for this long (not while yielding)

    def speed(self, mode: Mode) -> float:
        return dict(self.cruise)[mode]


DEFAULT_EXPERT = ExpertConfig()


class Phase(StrEnum):
    DRIVE = "drive"
    SWITCH = "switch"  # stopping, then transitioning at a switch point
    TERMINAL = "terminal"  # at the goal: stopping, terminal posture, done


@dataclass(frozen=True)
class ExpertAction:
    drive: tuple[float, float, float]
    posture: float | None
    mode_event: Mode | None
    done: bool
    phase: Phase
    yielding: bool


class Expert:
    """One episode's privileged controller; call `act` once per 0.1 s command step."""

    def __init__(self, world: World, episode: EpisodeSpec,
                 config: ExpertConfig = DEFAULT_EXPERT) -> None:
        self.world = world
        self.episode = episode
        self.cfg = config
        self.grid = world.scene.rasterize(DEFAULT_PLANNER.res)
        self.path = self._plan()
        self._seg = 0
        self._idx = 0
        self._mode_sent_at = -math.inf
        self._at_goal = False
        self._faced = False
        self._progress = (world.time, 0.0)

    # ------------------------------------------------------------------ planning
    def _plan(self) -> ReferencePath:
        x, y, _ = self.world.pose()
        return plan_path(self.grid, (x, y), self.episode.goal, self.world.mode)

    def _segments(self) -> list[tuple[np.ndarray, Mode]]:
        dense, modes = self.path.dense, self.path.dense_modes
        cuts = [0] + [i for i in range(1, len(modes)) if modes[i] != modes[i - 1]]
        cuts.append(len(modes))
        segs = []
        for a, b in itertools.pairwise(cuts):
            lo = max(a - 1, 0)  # include the switch cell so segments join up
            segs.append((dense[lo:b], modes[a]))
        return segs

    # ------------------------------------------------------------------ control
    def act(self) -> ExpertAction:
        w, cfg = self.world, self.cfg
        segs = self._segments()
        self._seg = min(self._seg, len(segs) - 1)
        pts, seg_mode = segs[self._seg]
        last = self._seg == len(segs) - 1
        x, y, yaw = w.pose()
        end = pts[-1]
        d_end = math.hypot(end[0] - x, end[1] - y)
        if self._at_goal or (last and d_end <= cfg.goal_tolerance and not w.controller.busy):
            self._at_goal = True  # latched: the terminal posture must not undo the last mode
            return self._terminal()
        if w.mode != seg_mode or w.controller.busy:
            return self._transition(seg_mode, Phase.SWITCH)
        if not last and d_end <= cfg.switch_tolerance:
            self._seg += 1
            self._idx = 0
            return self.act()

        self._idx = self._closest(pts, x, y)
        target = self._lookahead(pts)
        heading = math.atan2(target[1] - y, target[0] - x)
        err = _wrap(heading - yaw)
        lim = w.cfg.controller.robot.limits[w.mode]
        wz = float(np.clip(cfg.heading_gain * err, *lim.wz))
        vmax = cfg.speed(w.mode)
        acc = w.cfg.controller.accel[w.mode].linear
        vmax = min(vmax, math.sqrt(max(2.0 * acc * 0.8 * d_end, 0.0)) + 0.05)
        vx = 0.0 if abs(err) > cfg.turn_in_place else vmax * math.cos(err) ** 2
        yielding = self._must_yield(pts, vx)
        if yielding:
            vx = self._evade()
        self._watch_progress(yielding)
        return ExpertAction((vx, 0.0, wz), None, None, False, Phase.DRIVE, yielding)

    def _transition(self, target: Mode, phase: Phase) -> ExpertAction:
        w = self.world
        event = None
        stopped = w.speed() < self.cfg.settle_speed and w.tilt() < 0.05
        if w.mode != target and not w.controller.busy and stopped and w.time >= \
                w.controller.recover_until and w.time - self._mode_sent_at > 0.5:
            event = target
            self._mode_sent_at = w.time
        return ExpertAction((0.0, 0.0, 0.0), None, event, False, phase, False)

    def _terminal(self) -> ExpertAction:
        """At the goal: turn to the goal image's heading (so the view confirms the place),
        take the terminal posture if the episode asks for one, then declare done."""
        w, want = self.world, self.episode.terminal_mode
        err = _wrap(self.episode.goal_image_pose[2] - w.pose()[2])
        if not self._faced and not w.controller.busy:
            if abs(err) > self.cfg.face_tolerance:
                lim = w.cfg.controller.robot.limits[w.mode]
                wz = float(np.clip(self.cfg.heading_gain * err, *lim.wz))
                return ExpertAction((0.0, 0.0, wz), None, None, False, Phase.TERMINAL, False)
            self._faced = True
        if want is not None and (w.mode != want or w.controller.busy):
            return self._transition(want, Phase.TERMINAL)
        if w.speed() >= self.cfg.settle_speed:
            return ExpertAction((0.0, 0.0, 0.0), None, None, False, Phase.TERMINAL, False)
        return ExpertAction((0.0, 0.0, 0.0), None, None, True, Phase.TERMINAL, False)

    def _closest(self, pts: np.ndarray, x: float, y: float) -> int:
        lo = self._idx
        hi = min(len(pts), lo + 30)
        d = np.hypot(pts[lo:hi, 0] - x, pts[lo:hi, 1] - y)
        return lo + int(np.argmin(d))

    def _lookahead(self, pts: np.ndarray) -> np.ndarray:
        acc = 0.0
        i = self._idx
        while i + 1 < len(pts) and acc < self.cfg.lookahead:
            acc += float(np.hypot(*(pts[i + 1] - pts[i])))
            i += 1
        return np.asarray(pts[i])

    def _must_yield(self, pts: np.ndarray, vx: float) -> bool:
        """Would a mover come within its radius + margin of where the robot will be?"""
        w, cfg = self.world, self.cfg
        if not w.movers:
            return False
        x, y, _ = w.pose()
        speed = max(vx, 0.2)
        ahead = pts[self._idx: self._idx + int(speed * cfg.yield_horizon / 0.1) + 2]
        for mv in w.movers:
            for k in range(1, int(cfg.yield_horizon / 0.2) + 1):
                t = w.time + 0.2 * k
                mx, my = expected_position(mv, t)
                travelled = speed * 0.2 * k
                j = min(int(travelled / 0.1), len(ahead) - 1)
                px, py = ahead[j] if len(ahead) else (x, y)
                if math.hypot(px - mx, py - my) < mv.radius + cfg.yield_margin:
                    return True
                if math.hypot(x - mx, y - my) < mv.radius + cfg.yield_margin:
                    return True
        return False

    def _evade(self) -> float:
        """While yielding: back off from a mover heading for the robot, else wait."""
        w = self.world
        x, y, yaw = w.pose()
        for mv in w.movers:
            mx, my = expected_position(mv, w.time + 0.8)
            if math.hypot(x - mx, y - my) < mv.radius + 0.5:
                ahead = math.cos(math.atan2(my - y, mx - x) - yaw)
                if self._clear_behind(-0.3 if ahead > 0 else 0.3):
                    return -0.3 if ahead > 0 else 0.3
        return 0.0

    def _clear_behind(self, vx: float) -> bool:
        hit = self.world.queued_commands_hit([(vx, 0.0, 0.0)] * 5)
        return hit is None

    def _watch_progress(self, yielding: bool) -> None:
        w = self.world
        t0, best = self._progress
        pos = float(self._idx + 100 * self._seg)
        if pos > best or yielding:
            self._progress = (w.time, max(pos, best))
        elif w.time - t0 > self.cfg.stuck_s:
            self.path = self._plan()
            self._seg, self._idx = 0, 0
            self._progress = (w.time, -1.0)

