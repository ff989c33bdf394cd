"""The REFERENCE PREDICTOR — a TEST DEVICE. No reported WAVE-Go figure may come from it.

`ReferencePredictor` implements the executor's `Predictor` protocol with privileged access to
the simulator: it plans on the *true* map (mode-aware reference path), reads the robot's true
pose and the movers' schedules, and emits H = 16-step chunks:

- action: body-frame drive commands tracking the reference path with pure pursuit (the same
  law as `wavego.sim.expert`), slowing down to stop at mode-switch points and at the goal,
  rolled out with the controller's acceleration limits so the predicted poses are plausible;
  with ``yield_to_movers`` the chunk stops before a step that would meet a mover;
- mode: the current mode, except that a transition is proposed (from step 0) once the robot
  stands at a switch point, and the terminal mode once it is at the goal and the task state
  says to lower the posture;
- posture: the measured height while the mode is unchanged, the new mode's nominal height
  after a proposed transition;
- latent: a small deterministic feature vector per step — the predicted pose relative to the
  current one (dx, dy, dyaw), predicted speed and yaw rate, and the predicted mode one-hot;
- cues: synthetic ``action_entropy`` and ``disagreement`` that grow with the offset j, with
  proximity to the true static obstacles and movers and near mode switches, plus
  ``extra["dynamic"]`` (mover proximity) for `HeuristicRiskEstimator`.

It exists so that the executor, the runner and the evaluator can be exercised end to end
before a learned predictor exists. Its numbers are not a method's numbers.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from wavego._angles import wrap as _wrap
from wavego.executor.protocols import PredictionContext
from wavego.robot_spec import MODES, Mode
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.groundtruth import ObstacleOracle
from wavego.sim.planner import DEFAULT_PLANNER, ReferencePath, plan_tracking_path
from wavego.sim.scene import SceneGrid
from wavego.sim.world import World, mode_collision_mask
from wavego.sim.yielding import expected_position
from wavego.types import HORIZON, Prediction, Subgoal

LATENT_DIM = 8  # dx, dy, dyaw, v, wz, one-hot(mode) x 3


@dataclass(frozen=True)
class ReferenceConfig:
    """Tracking law (as the expert's) and the shape of the synthetic cues."""

    cruise: tuple[tuple[Mode, float], ...] = ((Mode.WHEEL, 1.0), (Mode.WALK, 0.6),
                                              (Mode.CROUCH, 0.3))
    step_s: float = 0.1  # one command step
    lookahead: float = 0.45  # m along the dense path
    heading_gain: float = 2.5
    turn_in_place: float = 0.7  # rad: above this heading error, rotate before driving
    reverse_angle: float = 2.0  # rad: a target this far behind ...
    reverse_range: float = 1.0  # m: ... and this close is reached driving backwards
    switch_tolerance: float = 0.15  # m from a switch point: stop there and transition
    goal_tolerance: float = 0.1  # m from the goal: stop and face the goal view
    goal_stop: float = 0.04  # m: the rollout aims this close to the goal (room to turn)
    face_tolerance: float = 0.04  # rad: facing the goal image's heading closely enough
    face_gain: float = 1.5
    limit_margin: float = 0.98  # stay this fraction inside the mode's command limits
    yield_to_movers: bool = True
    yield_margin: float = 0.5  # m beyond the mover radius and half the robot length
    replan_offpath: float = 0.8  # m from the path: plan again from the true pose
    strafe_range: float = 0.6  # m: a holonomic mode sidesteps to a target this close
    map_check: bool = False  # check each step's footprint against the true map (see _free)
    stuck_calls: int = 3  # rollouts in a row without motion before backing off
    back_off_steps: int = 4
    back_off_speed: float = 0.2  # m/s
    footprint_margin: float = 0.08  # m: keep the true footprint this far from the map
    # cues: c_j = base + slope*j + w_static*static_j + w_mover*mover_j + w_switch*switch_j
    entropy_base: float = 0.2
    entropy_slope: float = 0.02
    entropy_static: float = 0.6
    entropy_mover: float = 0.8
    entropy_switch: float = 0.6
    disagreement_slope: float = 0.004
    disagreement_static: float = 0.05
    disagreement_mover: float = 0.6
    disagreement_switch: float = 0.1
    static_scale: float = 0.4  # m of clearance beyond the half width at which static_j = 0
    # m of gap at which mover_j = 0: the cue reads the privileged schedule, so a step 0.6 m
    # clear of every mover's scheduled position cannot meet one (1.0 kept a robot beside a
    # pacing mover at K = 0 for 48 s: id-0011, id-0006)
    mover_scale: float = 0.6
    switch_scale: float = 1.0  # m from a switch point at which switch_j = 0

    def speed(self, mode: Mode) -> float:
        return dict(self.cruise)[mode]


DEFAULT_REFERENCE = ReferenceConfig()


@dataclass
class _Rollout:
    """The chunk being built, step by step."""

    x: np.ndarray  # (H + 1,) predicted poses, index 0 = now
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray  # (H,) predicted forward speed after each step
    action: np.ndarray  # (H, 3)
    mode: list[Mode]
    posture: np.ndarray  # (H,)


class ReferencePredictor:
    """TEST DEVICE: privileged, plans on the true map. Implements `Predictor`."""

    name = "reference"

    def __init__(self, world: World, episode: EpisodeSpec,
                 config: ReferenceConfig = DEFAULT_REFERENCE) -> None:
        self.world = world
        self.episode = episode
        self.cfg = config
        self.robot = world.cfg.controller.robot
        self.grid = world.scene.rasterize(DEFAULT_PLANNER.res)
        self._masks: dict[Mode, np.ndarray] = {}
        self._clearance = {m: np.asarray(ndimage.distance_transform_edt(
            ~mode_collision_mask(self.grid, m)), dtype=float) * self.grid.res for m in MODES}
        grow = 2.0 * config.footprint_margin
        self._oracle = ObstacleOracle(world.grid, self._mask, [], self.robot.length + grow,
                                      self.robot.width + grow)
        self._exact = ObstacleOracle(world.grid, self._mask, [], self.robot.length,
                                     self.robot.width)
        self.calls = 0
        self.replans = 0
        self._at_goal = False
        self._last_pose = world.pose()
        self._still = 0
        self._plan()

    def _mask(self, mode: Mode) -> np.ndarray:
        if mode not in self._masks:
            self._masks[mode] = mode_collision_mask(self.world.grid, mode)
        return self._masks[mode]

    # ------------------------------------------------------------------ planning
    def _plan(self) -> None:
        x, y, _ = self.world.pose()
        self.path: ReferencePath = plan_tracking_path(self.grid, (x, y), self.episode.goal,
                                             self.world.mode)
        self._segs = _segments(self.path)
        self._seg = 0
        self._idx = 0

    def _sync_segment(self) -> None:
        """Advance past switch points whose transition the robot has completed."""
        mode = self.world.mode
        while (self._seg + 1 < len(self._segs) and self._segs[self._seg][1] != mode
               and self._segs[self._seg + 1][1] == mode):
            self._seg += 1
            self._idx = 0

    # ------------------------------------------------------------------ protocol
    def predict(self, context: PredictionContext) -> Prediction:
        self.calls += 1
        mode = context.mode
        self._sync_segment()
        pts, seg_mode = self._segs[self._seg]
        x, y, yaw = self.world.pose()
        if not self._at_goal and _dist_to(pts, x, y) > self.cfg.replan_offpath:
            self.replans += 1
            self._plan()
            pts, seg_mode = self._segs[self._seg]
        last = self._seg == len(self._segs) - 1
        d_end = math.hypot(pts[-1][0] - x, pts[-1][1] - y)
        if last and d_end <= self.cfg.goal_tolerance:
            self._at_goal = True  # latched: the terminal posture must not undo the last mode
        roll = self._empty(context, x, y, yaw)
        subgoal = context.task_state.subgoal
        if self._at_goal or subgoal is Subgoal.LOWER_POSTURE:
            self._terminal(roll, context)
        elif subgoal in (Subgoal.STOP, Subgoal.DONE):
            pass  # hold still: the task says stop
        elif mode != seg_mode:
            self._propose(roll, seg_mode)
        elif not last and d_end <= self.cfg.switch_tolerance:
            self._propose(roll, self._segs[self._seg + 1][1])
        elif self._stuck(x, y, yaw):
            self._back_off(roll, mode)
        else:
            prop = context.observation.proprio
            self._track(roll, pts, last, prop.vx, prop.wz)
        return self._prediction(roll, context)

    def _stuck(self, x: float, y: float, yaw: float) -> bool:
        """True after `stuck_calls` rollouts in a row that left the robot where it was:
        the executor keeps vetoing them (typically a corner inside the swept footprint)."""
        px, py, pyaw = self._last_pose
        still = math.hypot(x - px, y - py) < 0.02 and abs(_wrap(yaw - pyaw)) < 0.05
        self._still = self._still + 1 if still else 0
        self._last_pose = (x, y, yaw)
        if self._still >= self.cfg.stuck_calls:
            self._still = 0
            return True
        return False

    def _back_off(self, roll: _Rollout, mode: Mode) -> None:
        """A short straight reverse, which the executor admits even when touching."""
        lim = self.robot.limits[mode]
        v = max(lim.vx[0] * self.cfg.limit_margin, -self.cfg.back_off_speed)
        n = self.cfg.back_off_steps
        x, y, yaw = roll.x[0], roll.y[0], roll.yaw[0]
        for j in range(n):
            x, y, yaw = _advance((x, y, yaw), (v, 0.0, 0.0), self.cfg.step_s)
            roll.action[j] = (v, 0.0, 0.0)
            roll.x[j + 1:], roll.y[j + 1:], roll.yaw[j + 1:] = x, y, yaw
            roll.v[j] = abs(v)

    # ------------------------------------------------------------------ behaviours
    def _empty(self, ctx: PredictionContext, x: float, y: float, yaw: float) -> _Rollout:
        h = HORIZON
        lim = self.robot.limits[ctx.mode]
        height = min(max(ctx.observation.proprio.body_height, lim.height[0]), lim.height[1])
        return _Rollout(np.full(h + 1, x), np.full(h + 1, y), np.full(h + 1, yaw), np.zeros(h),
                        np.zeros((h, 3)), [ctx.mode] * h, np.full(h, height))

    def _propose(self, roll: _Rollout, target: Mode) -> None:
        """A mode transition from step 0 on (the robot stands at the switch point)."""
        roll.mode = [target] * HORIZON
        roll.posture[:] = self.robot.limits[target].nominal_height

    def _terminal(self, roll: _Rollout, ctx: PredictionContext) -> None:
        """At the goal: face the goal view, then hold; lower the posture when the task asks."""
        want = self.episode.terminal_mode
        if (want is not None and ctx.mode != want
                and ctx.task_state.subgoal is Subgoal.LOWER_POSTURE):
            self._propose(roll, want)
            return
        if ctx.task_state.subgoal in (Subgoal.STOP, Subgoal.DONE, Subgoal.LOWER_POSTURE):
            return
        lim = self.robot.limits[ctx.mode]
        target = self.episode.goal_image_pose[2]
        yaw = roll.yaw[0]
        for j in range(HORIZON):
            err = _wrap(target - yaw)
            if abs(err) <= self.cfg.face_tolerance:
                break
            wz = float(np.clip(self.cfg.face_gain * err, *_inner(lim.wz, self.cfg.limit_margin)))
            nyaw = yaw + wz * self.cfg.step_s
            if not self._free((roll.x[0], roll.y[0], nyaw), ctx.mode):
                break  # no room to turn here: hold the view it has
            roll.action[j] = (0.0, 0.0, wz)
            yaw = nyaw
            roll.yaw[j + 1:] = yaw

    def _track(self, roll: _Rollout, pts: np.ndarray, last: bool, v0: float,
               w0: float) -> None:
        """Pure pursuit along ``pts`` with a stop at its end, rolled out kinematically.

        Each step commands what the controller can reach in one step (its ramp), not the
        target: a command the robot cannot follow is a prediction residual. A step whose
        footprint (inflated by ``footprint_margin``) would meet the true map is replaced by
        the first free alternative (turn only, straight only, back up), else the chunk stops.
        """
        cfg, mode = self.cfg, roll.mode[0]
        lim = self.robot.limits[mode]
        dt = cfg.step_s
        x, y, yaw = roll.x[0], roll.y[0], roll.yaw[0]
        vel = (min(max(v0, lim.vx[0]), lim.vx[1]), 0.0, min(max(w0, lim.wz[0]), lim.wz[1]))
        idx = _closest(pts, x, y, self._idx, 60)
        self._idx = idx
        end = pts[-1]
        t0 = self.world.time
        stop_at = cfg.goal_stop if last else 0.6 * cfg.switch_tolerance
        for j in range(HORIZON):
            d_end = math.hypot(end[0] - x, end[1] - y)
            if d_end <= stop_at:
                break
            idx = _closest(pts, x, y, idx, 30)
            tx, ty = _lookahead(pts, idx, cfg.lookahead)
            step = None
            exact = not self._free((x, y, yaw), mode)  # already inside the margin: get out
            t1 = t0 + (j + 1) * dt
            # in a mover's reach already (it holds for us, we for it): a step that widens
            # the gap to every mover in reach makes way instead of waiting (`_makes_way`)
            close = self._movers_in_reach(x, y, t1) if cfg.yield_to_movers else []
            for want in self._candidates(mode, x, y, yaw, tx, ty, d_end):
                nvel = self._ramp(mode, vel, want)
                pose = _advance((x, y, yaw), nvel, dt)
                if not self._free(pose, mode, exact):
                    continue
                met = self._movers_in_reach(pose[0], pose[1], t1) if cfg.yield_to_movers else []
                if met:
                    if close and self._makes_way((x, y, yaw), pose, close, len(met)):
                        step = (nvel, pose)
                        break
                    if not close:
                        break  # the chunk stops before a step that would meet a mover
                    continue
                step = (nvel, pose)
                break
            if step is None:
                break
            nvel, pose = step
            roll.action[j] = nvel
            (x, y, yaw), vel = pose, nvel
            roll.x[j + 1:], roll.y[j + 1:], roll.yaw[j + 1:] = x, y, yaw
            roll.v[j] = math.hypot(vel[0], vel[1])

    def _candidates(self, mode: Mode, x: float, y: float, yaw: float, tx: float, ty: float,
                    d_end: float) -> list[tuple[float, float, float]]:
        """Target twists for one step, preferred first."""
        cfg = self.cfg
        lim = self.robot.limits[mode]
        acc = self.world.cfg.controller.accel[mode]
        vlo, vhi = _inner(lim.vx, cfg.limit_margin)
        wlo, whi = _inner(lim.wz, cfg.limit_margin)
        err = _wrap(math.atan2(ty - y, tx - x) - yaw)
        brake = math.sqrt(max(2.0 * acc.linear * 0.8 * d_end, 0.0)) + 0.05
        out: list[tuple[float, float, float]] = []
        if lim.mask[1] and d_end <= cfg.strafe_range:  # holonomic and close: sidestep to it
            speed = min(cfg.speed(mode), brake, -vlo, vhi, lim.vy[1] * cfg.limit_margin)
            out.append((speed * math.cos(err), speed * math.sin(err), 0.0))
        reverse = abs(err) > cfg.reverse_angle and d_end <= cfg.reverse_range
        if reverse:  # a close target behind: back up to it instead of turning round
            err = _wrap(err - math.pi)
            vmax = min(cfg.speed(mode), -vlo, brake)
        else:
            vmax = min(cfg.speed(mode), vhi, brake)
        wz = float(np.clip(cfg.heading_gain * err, wlo, whi))
        vx = 0.0 if abs(err) > cfg.turn_in_place else vmax * math.cos(err) ** 2
        vx = min(max(-vx if reverse else vx, vlo), vhi)
        out += [(vx, 0.0, wz), (0.0, 0.0, wz), (vx, 0.0, 0.0), (max(vlo, -0.2), 0.0, 0.0)]
        return out

    def _ramp(self, mode: Mode, vel: tuple[float, float, float],
              want: tuple[float, float, float]) -> tuple[float, float, float]:
        acc = self.world.cfg.controller.accel[mode]
        dt = self.cfg.step_s
        lin, ang = acc.linear * dt, acc.angular * dt
        return (vel[0] + min(max(want[0] - vel[0], -lin), lin),
                vel[1] + min(max(want[1] - vel[1], -lin), lin),
                vel[2] + min(max(want[2] - vel[2], -ang), ang))

    def _free(self, pose: tuple[float, float, float], mode: Mode, exact: bool = False) -> bool:
        """The footprint at ``pose`` (inflated unless ``exact``) is clear of the true map.

        Off by default (``map_check``): on the first ten id episodes it lowered SR (0.5 →
        0.3), since the planner's 0.30 m body radius lets paths pass closer than the inflated
        0.70 m footprint admits, so chunks stop short where the executor would have passed.
        """
        if not self.cfg.map_check:
            return True
        oracle = self._exact if exact else self._oracle
        return not oracle.pose_hits(pose, mode, 0.0)

    def _movers_in_reach(self, x: float, y: float, t: float
                         ) -> list[tuple[float, float, float]]:
        """(x, y, radius) at ``t`` (expected) of the movers that (x, y) would meet."""
        reach = self.robot.length / 2.0 + self.cfg.yield_margin
        out = []
        for mv in self.world.movers:
            mx, my = expected_position(mv, t)
            if math.hypot(x - mx, y - my) < mv.radius + reach:
                out.append((mx, my, float(mv.radius)))
        return out

    def _makes_way(self, here: tuple[float, float, float], pose: tuple[float, float, float],
                   close: list[tuple[float, float, float]], met: int) -> bool:
        """Does the step ``here`` → ``pose`` (a move) keep or widen the gap to every mover in reach
        (``close``: x, y, radius), clear of their swing, and meet no other (``met``: how
        many movers ``pose`` is in reach of)? A robot standing
        where a mover holds for it (on its path, or at a corner it must pass both ways)
        otherwise waits for a mover that waits for it (scene_ood-0022, -0040, -0065 timed
        out so)."""
        if met > len(close):
            return False
        if math.hypot(pose[0] - here[0], pose[1] - here[1]) < 1e-6 and abs(
                _wrap(pose[2] - here[2])) < 1e-6:
            return False  # standing still makes no way (the next candidate might)
        # further from each of them; or as far, and then (a turn on the spot) clear of the
        # footprint's swing: its half diagonal plus the mover's radius and 5 cm
        swing = math.hypot(self.robot.length, self.robot.width) / 2.0 + 0.05
        for mx, my, r in close:
            d_new = math.hypot(pose[0] - mx, pose[1] - my)
            d_now = math.hypot(here[0] - mx, here[1] - my)
            if d_new < d_now - 1e-9 or (d_new < d_now + 1e-4 and d_new < swing + r):
                return False
        return True

    # ------------------------------------------------------------------ cues and output
    def _cues(self, roll: _Rollout) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(static, mover, switch) proximities in [0, 1] per step, and j."""
        cfg, h = self.cfg, HORIZON
        mode0 = roll.mode[0]
        xs, ys = roll.x[1:], roll.y[1:]
        iy, ix = _cells(self.grid, xs, ys)
        clear = self._clearance[mode0][iy, ix] - self.robot.width / 2.0
        static = np.clip(1.0 - clear / cfg.static_scale, 0.0, 1.0)
        mover = np.zeros(h)
        t0 = self.world.time
        times = t0 + cfg.step_s * np.arange(1, h + 1)
        half = self.robot.length / 2.0
        for mv in self.world.movers:
            pos = np.array([expected_position(mv, float(t)) for t in times])  # (H, 2)
            gap = np.hypot(xs - pos[:, 0], ys - pos[:, 1]) - mv.radius - half
            here = expected_position(mv, t0)
            gap0 = math.hypot(roll.x[0] - here[0], roll.y[0] - here[1]) - mv.radius - half
            # a step no nearer the mover than the robot stands now is making way, not a
            # hazard (`_makes_way`): refusing it keeps a standoff (scene_ood-0022)
            near = np.clip(1.0 - gap / cfg.mover_scale, 0.0, 1.0) * (gap < gap0 - 1e-9)
            mover = np.maximum(mover, near)
        # a step that holds still carries no mover hazard: it does what K = 0 (stop and
        # re-sense) would do, so refusing it for a mover nearby only keeps the robot
        # waiting for ever beside a pacing mover (measured: id-0011)
        mover *= (np.abs(roll.action) > 1e-6).any(axis=1)
        switch = np.array([1.0 if m != mode0 else 0.0 for m in roll.mode])
        sw = self.path.switch_points
        if len(sw):
            d = np.hypot(xs[:, None] - sw[None, :, 0], ys[:, None] - sw[None, :, 1]).min(axis=1)
            switch = np.maximum(switch, np.clip(1.0 - d / cfg.switch_scale, 0.0, 1.0))
        return static, mover, switch, np.arange(h, dtype=float)

    def _prediction(self, roll: _Rollout, ctx: PredictionContext) -> Prediction:
        cfg = self.cfg
        static, mover, switch, j = self._cues(roll)
        entropy = (cfg.entropy_base + cfg.entropy_slope * j + cfg.entropy_static * static
                   + cfg.entropy_mover * mover + cfg.entropy_switch * switch)
        disagreement = (cfg.disagreement_slope * j + cfg.disagreement_static * static
                        + cfg.disagreement_mover * mover + cfg.disagreement_switch * switch)
        c, s = math.cos(roll.yaw[0]), math.sin(roll.yaw[0])
        dx, dy = roll.x[1:] - roll.x[0], roll.y[1:] - roll.y[0]
        latent = np.zeros((HORIZON, LATENT_DIM), np.float32)  # (H, D)
        latent[:, 0] = c * dx + s * dy
        latent[:, 1] = -s * dx + c * dy
        latent[:, 2] = roll.yaw[1:] - roll.yaw[0]
        latent[:, 3] = roll.v
        latent[:, 4] = roll.action[:, 2]
        for k, m in enumerate(roll.mode):
            latent[k, 5 + m.index] = 1.0
        # goal cue (privileged, this device's stand-in for a learned terminal-event head):
        # 1 where the pose at step j lies inside the goal region (5 cm short of its edge),
        # step 0 being now. Not deeper inside: clutter beside a goal can keep the footprint
        # 0.4 m from it, and a clearing move before the terminal posture may move the robot
        # a few cm (measured: id-0053, id-0065 stood at 0.43 m, evidence decayed, gate_goal)
        gx, gy = self.episode.goal
        inside = np.hypot(roll.x[:HORIZON] - gx, roll.y[:HORIZON] - gy)
        goal = (inside < self.episode.goal_radius - 0.05).astype(np.float64)
        return Prediction(latent=latent, action=roll.action, posture=roll.posture,
                          mode=tuple(roll.mode), action_entropy=entropy,
                          disagreement=disagreement, extra={"dynamic": mover, "goal": goal},
                          stamp=ctx.observation.t, assumed_mode=ctx.mode,
                          assumed_task=ctx.task_state)


# ---------------------------------------------------------------------- geometry helpers


def _segments(path: ReferencePath) -> list[tuple[np.ndarray, Mode]]:
    """Constant-mode runs of the dense path, each including the switch cell before it."""
    dense, modes = path.dense, path.dense_modes
    cuts = [0] + [i for i in range(1, len(modes)) if modes[i] != modes[i - 1]] + [len(modes)]
    segs = []
    for a, b in itertools.pairwise(cuts):
        segs.append((np.asarray(dense[max(a - 1, 0):b], dtype=float), modes[a]))
    return segs


def _closest(pts: np.ndarray, x: float, y: float, lo: int, window: int) -> int:
    hi = min(len(pts), lo + window)
    d = np.hypot(pts[lo:hi, 0] - x, pts[lo:hi, 1] - y)
    return lo + int(np.argmin(d))


def _dist_to(pts: np.ndarray, x: float, y: float) -> float:
    return float(np.hypot(pts[:, 0] - x, pts[:, 1] - y).min())


def _lookahead(pts: np.ndarray, i: int, distance: float) -> tuple[float, float]:
    acc = 0.0
    while i + 1 < len(pts) and acc < distance:
        acc += float(np.hypot(*(pts[i + 1] - pts[i])))
        i += 1
    return float(pts[i][0]), float(pts[i][1])


def _cells(grid: SceneGrid, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    origin, res, shape = grid.origin, grid.res, grid.shape
    ix = np.clip(np.floor((xs - origin[0]) / res).astype(np.int64), 0, shape[1] - 1)
    iy = np.clip(np.floor((ys - origin[1]) / res).astype(np.int64), 0, shape[0] - 1)
    return iy, ix


def _advance(pose: tuple[float, float, float], vel: tuple[float, float, float],
             dt: float) -> tuple[float, float, float]:
    """Pose after holding the body-frame twist ``vel`` for ``dt`` (midpoint heading)."""
    x, y, yaw = pose
    mid = yaw + 0.5 * vel[2] * dt
    c, s = math.cos(mid), math.sin(mid)
    return (x + (c * vel[0] - s * vel[1]) * dt, y + (s * vel[0] + c * vel[1]) * dt,
            yaw + vel[2] * dt)


def _inner(bounds: tuple[float, float], margin: float) -> tuple[float, float]:
    return bounds[0] * margin, bounds[1] * margin

