"""One episode's physical world: MuJoCo physics, the low-level controller, stamped sensors and
the ground-truth tally, advanced one controller tick at a time.

`World.tick` is the lower-level entry point the executor uses to check and cancel between
ticks; `wavego.sim.env.ImageNavEnv` wraps it as a Gymnasium environment whose step is one
0.1 s command step. Time is simulated and every random draw comes from the generator passed
in, so a world is repeatable bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from wavego.robot_spec import Mode
from wavego.sim.config import SimConfig
from wavego.sim.controller import Applied, Event, LowLevelController
from wavego.sim.groundtruth import ContactEvent, ObstacleOracle, Tally
from wavego.sim.mjcf import (
    CAMERA_OFFSET,
    CAMERA_PITCH_DEG,
    FEET_AFFINITY_STEPS,
    FEET_AFFINITY_WALK,
    MoverLike,
    build_mjcf,
)
from wavego.sim.odometry import Odometry
from wavego.sim.scene import Kind, Scene, SceneGrid
from wavego.sim.schedule import MovingObstacle
from wavego.sim.sensors import (
    RGBD,
    Reading,
    SensorChannel,
    camera_channel,
    lidar_channel,
    proprio_channel,
)
from wavego.sim.yielding import YieldingMover
from wavego.types import Proprio

Pose = tuple[float, float, float]
SEPARATION_S = 0.1  # out of contact this long = separated
_OVERLAP = 0.005  # m the feet must reach into a slab to be standing on it, not beside it
ORACLE_RES = 0.02  # raster of the evaluator's true-obstacle query (exact to 1 cm)
_ODOMETRY_DEFAULT_SEED = 0x0D0  # odometry generator of a world built without one


class Mover(MoverLike, Protocol):
    """A moving obstacle as the world needs it: geometry plus a position schedule."""

    def position_at(self, t: float) -> tuple[float, float]: ...


@dataclass(frozen=True)
class Snapshot:
    """The latest delivered reading of each sensor at one instant (None: nothing yet)."""

    t: float
    rgbd: Reading[RGBD] | None  # rgb uint8 (H,W,3), depth float32 (H,W)
    lidar: Reading[np.ndarray] | None  # float32 (N,)
    proprio: Reading[Proprio] | None


def mode_collision_mask(grid: SceneGrid, mode: Mode) -> np.ndarray:
    """Cells a robot in ``mode`` physically cannot occupy (no inflation)."""
    mask: np.ndarray
    if mode is Mode.WHEEL:
        mask = grid.blocked | grid.barrier | grid.step
    elif mode is Mode.WALK:
        mask = grid.blocked | grid.barrier
    else:
        mask = grid.blocked | grid.step
    return np.asarray(mask, dtype=bool)


class World:
    """Physics + controller + sensors + ground truth for one episode."""

    def __init__(self, scene: Scene, start: Pose, movers: Sequence[Mover], config: SimConfig,
                 rng: np.random.Generator, start_mode: Mode = Mode.WHEEL, *,
                 odometry_rng: np.random.Generator | None = None) -> None:
        """``odometry_rng`` drives the odometry's drift draws and noise only, apart from
        ``rng``, so adding odometry changed no other random stream; without one the world
        uses a fixed generator (repeatable, the same drift for every such world)."""
        self.cfg = config
        self.scene = scene
        ycfg = config.movers
        self.movers: list[Mover] = [YieldingMover(mv, ycfg) if ycfg.enabled and isinstance(
            mv, MovingObstacle) else mv for mv in movers]
        self.rng = rng
        self.model = mujoco.MjModel.from_xml_string(
            build_mjcf(scene, self.movers, config.dynamics, config.physics_dt))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._geom_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or f"g{i}"
                            for i in range(m.ngeom)]
        self._feet = m.geom("feet").id
        self._torso = m.geom("torso").id
        self._robot_geoms = {self._feet, self._torso}
        self._geom_kind = self._classify_geoms()
        self._step_geoms = [g for g, k in self._geom_kind.items() if k == Kind.STEP]
        self._cam_site = m.site("camera").id
        self._lidar_site = m.site("lidar").id
        self._act = [m.actuator(n).id for n in ("drive_x", "drive_y", "drive_yaw", "posture")]
        self._q = {n: m.joint(n).qposadr[0] for n in
                   ("base_x", "base_y", "base_yaw", "tilt_pitch", "tilt_roll", "height")}
        self._v = {n: m.joint(n).dofadr[0] for n in ("base_x", "base_y", "base_yaw")}

        sc = config.sensors
        self.camera = sc.make_camera(m)
        self.lidar = sc.make_lidar(m)
        dt = config.physics_dt
        self.ch_rgbd = camera_channel(sc, dt, rng)
        self.ch_lidar = lidar_channel(sc, dt, rng)
        self.ch_proprio: SensorChannel[Proprio] = proprio_channel(sc, dt, rng)
        self.grid = scene.rasterize(ORACLE_RES, conservative=False)
        self.oracle = ObstacleOracle(
            self.grid, self._mode_mask,
            [(mv.radius, mv.position_at) for mv in self.movers],
            config.controller.robot.length, config.controller.robot.width)
        self._masks: dict[Mode, np.ndarray] = {}

        height0 = config.controller.robot.limits[start_mode].nominal_height
        self.controller = LowLevelController(config.controller, start_mode, height0)
        self.tally = Tally()
        self.step_index = 0
        self._last_contact: dict[int, float] = {}
        d = self.data
        d.qpos[self._q["base_x"]], d.qpos[self._q["base_y"]] = start[0], start[1]
        d.qpos[self._q["base_yaw"]] = start[2]
        d.qpos[self._q["height"]] = height0
        d.ctrl[self._act[3]] = height0
        self._apply_mode_collisions()
        self._place_movers(0.0)
        mujoco.mj_forward(m, d)
        self.odom = Odometry(start, config.odometry,
                             odometry_rng if odometry_rng is not None
                             else np.random.default_rng(_ODOMETRY_DEFAULT_SEED))
        self._last_xy = (start[0], start[1])
        self._progress_anchor = (0.0, start[0], start[1])
        self._capture(0)

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return self.step_index * self.cfg.physics_dt

    @property
    def mode(self) -> Mode:
        return self.controller.mode

    def pose(self) -> Pose:
        q = self.data.qpos
        return (float(q[self._q["base_x"]]), float(q[self._q["base_y"]]),
                float(q[self._q["base_yaw"]]))

    def speed(self) -> float:
        v = self.data.qvel
        return math.hypot(float(v[self._v["base_x"]]), float(v[self._v["base_y"]]))

    def tilt(self) -> float:
        q = self.data.qpos
        return max(abs(float(q[self._q["tilt_pitch"]])), abs(float(q[self._q["tilt_roll"]])))

    def proprio(self) -> Proprio:
        q, v = self.data.qpos, self.data.qvel
        yaw = float(q[self._q["base_yaw"]])
        c, s = math.cos(yaw), math.sin(yaw)
        wx, wy = float(v[self._v["base_x"]]), float(v[self._v["base_y"]])
        tr = self.controller.transition
        return Proprio(vx=c * wx + s * wy, vy=-s * wx + c * wy, wz=float(v[self._v["base_yaw"]]),
                       body_height=float(q[self._q["height"]]),
                       roll=float(q[self._q["tilt_roll"]]), pitch=float(q[self._q["tilt_pitch"]]),
                       mode=self.controller.mode, transition_active=tr is not None,
                       transition_target=tr.dst if tr is not None else None, stamp=self.time)

    def odometry(self) -> Pose:
        """The drifting dead-reckoning pose (x, y, yaw) in the odometry frame, whose origin
        is the start pose; updated every controller tick (what an agent may read)."""
        return self.odom.pose()

    def snapshot(self) -> Snapshot:
        """Latest delivered readings now (what an agent may see)."""
        now = self.time
        return Snapshot(now, self.ch_rgbd.deliver(now), self.ch_lidar.deliver(now),
                        self.ch_proprio.deliver(now))

    # ------------------------------------------------------------------ stepping
    def tick(self, drive: tuple[float, float, float] | None, posture: float | None = None,
             mode_event: Mode | None = None) -> Applied | None:
        """Advance one controller tick. ``drive=None`` sends nothing (the TTL keeps running)."""
        applied = None
        if drive is not None:
            applied = self.controller.command(self.time, drive, posture, mode_event,
                                              self.speed(), self.tilt())
            self._note(applied.events)
            if mode_event is not None and mode_event != self.mode:
                if Event.TRANSITION_REFUSED in applied.events:
                    self.tally.transitions_refused += 1
                elif applied.events:
                    self.tally.transitions_dispatched += 1
        setpoint, height, events = self.controller.update(self.time, self.cfg.tick_s)
        self._note(events)
        d = self.data
        d.ctrl[self._act[3]] = height
        n = self.cfg.substeps
        for _ in range(n):
            yaw = float(d.qpos[self._q["base_yaw"]])
            c, s = math.cos(yaw), math.sin(yaw)
            d.ctrl[self._act[0]] = setpoint[0] * c - setpoint[1] * s
            d.ctrl[self._act[1]] = setpoint[0] * s + setpoint[1] * c
            d.ctrl[self._act[2]] = setpoint[2]
            mujoco.mj_step(self.model, d)
            self.step_index += 1
            if d.ncon:
                self._scan_contacts()
            self._capture(self.step_index)
        self._advance_movers()
        self._place_movers(self.time)
        self._track_motion()
        self.odom.update(self.pose(), self.cfg.tick_s)
        return applied

    def _capture(self, k: int) -> None:
        due_rgbd, due_lidar = self.ch_rgbd.due(k), self.ch_lidar.due(k)
        due_prop = self.ch_proprio.due(k)
        if not (due_rgbd or due_lidar or due_prop):
            return
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)  # geom/site poses at this step's state, not the last one's
        t = k * self.cfg.physics_dt
        if due_rgbd:
            self.ch_rgbd.push(t, self.camera.render(d, d.site_xpos[self._cam_site],
                                                    d.site_xmat[self._cam_site]))
        if due_lidar:
            self.ch_lidar.push(t, self.lidar.scan(d, d.site_xpos[self._lidar_site],
                                                  float(d.qpos[self._q["base_yaw"]])))
        if due_prop:
            self.ch_proprio.push(t, self.proprio())

    def _note(self, events: list[Event]) -> None:
        t = self.tally
        for ev in events:
            if ev is Event.TRANSITION_DONE:
                t.transitions_completed += 1
                self._apply_mode_collisions()
            elif ev is Event.INSTABILITY:
                t.transitions_failed += 1
            elif ev is Event.TTL_EXPIRED:
                t.ttl_expiries += 1
            elif ev is Event.TRANSITION_STARTED:
                if self._wheels_down_on_a_slab():
                    t.transitions_failed += 1
                    self.controller.abort_transition(self.time)
                self._apply_mode_collisions()

    def _wheels_down_on_a_slab(self) -> bool:
        """Leaving walk while the feet overlap a slab: the wheels cannot be put down on its
        edge. The transition fails and is undone, as a head strike is (otherwise the slab's
        collisions come back with the feet inside it and wedge the robot for good)."""
        tr = self.controller.transition
        if self.controller.mode is not Mode.WALK or tr is None or tr.dst is Mode.WALK:
            return False
        m, d = self.model, self.data
        return any(mujoco.mj_geomDistance(m, d, self._feet, g, 0.0, None) < -_OVERLAP
                   for g in self._step_geoms)

    def _apply_mode_collisions(self) -> None:
        """Walking legs step over slabs; wheels and crouched legs do not."""
        tr = self.controller.transition
        walking = self.controller.mode is Mode.WALK and (tr is None or tr.dst is Mode.WALK)
        affinity = FEET_AFFINITY_WALK if walking else FEET_AFFINITY_STEPS
        self.model.geom_conaffinity[self._feet] = affinity

    def _scan_contacts(self) -> None:
        """Count each continuous contact once: a geom starts a new collision only after it
        has been out of contact with the robot for `SEPARATION_S` (contacts flicker for a
        physics step or two while the robot pushes against something)."""
        d = self.data
        g1, g2 = d.contact.geom1, d.contact.geom2
        t = self.time
        for i in range(d.ncon):
            a, b = int(g1[i]), int(g2[i])
            if a in self._robot_geoms:
                part, other = a, b
            elif b in self._robot_geoms:
                part, other = b, a
            else:
                continue
            last = self._last_contact.get(other)
            if last is None or t - last > SEPARATION_S:
                self._new_contact(part, other)
            elif part == self._torso:
                self._check_head_strike(other)
            self._last_contact[other] = t

    def _new_contact(self, part: int, other: int) -> None:
        kind = self._geom_kind.get(other, "unknown")
        name = "torso" if part == self._torso else "feet"
        self.tally.collisions += 1
        self.tally.contact_events.append(ContactEvent(self.time, name, self._geom_names[other],
                                                      kind))
        if part == self._torso:
            self._check_head_strike(other)

    def _check_head_strike(self, other: int) -> None:
        """Standing up into a barrier from below: the transition fails and is undone."""
        if self._geom_kind.get(other) == Kind.BARRIER and self.controller.standing_up():
            self.tally.head_strikes += 1
            self.tally.transitions_failed += 1
            self.controller.abort_transition(self.time)

    def _classify_geoms(self) -> dict[int, str]:
        kinds: dict[int, str] = {}
        for i, name in enumerate(self._geom_names):
            if name.startswith("el"):
                kinds[i] = str(self.scene.elements[int(name[2:])].kind)
            elif name.startswith("mover"):
                kinds[i] = "mover"
        return kinds

    def _advance_movers(self) -> None:
        """Yielding movers see where the robot stands now (`wavego.sim.yielding`)."""
        robot = self.cfg.controller.robot
        pose = self.pose()
        for mv in self.movers:
            if isinstance(mv, YieldingMover):
                mv.advance(self.time, pose, robot.length / 2.0, robot.width / 2.0)

    def _place_movers(self, t: float) -> None:
        d = self.data
        for k, mv in enumerate(self.movers):
            x, y = mv.position_at(t)
            d.mocap_pos[k, 0], d.mocap_pos[k, 1] = x, y

    def _track_motion(self) -> None:
        x, y, _ = self.pose()
        lx, ly = self._last_xy
        self.tally.path_length += math.hypot(x - lx, y - ly)
        self._last_xy = (x, y)
        t0, ax, ay = self._progress_anchor
        if math.hypot(x - ax, y - ay) >= self.cfg.deadlock_distance:
            self._progress_anchor = (self.time, x, y)
        elif self.time - t0 >= self.cfg.deadlock_window_s:
            self.tally.deadlock = True

    # ------------------------------------------------------------------ queries
    def _mode_mask(self, mode: Mode) -> np.ndarray:
        if mode not in self._masks:
            self._masks[mode] = mode_collision_mask(self.grid, mode)
        return self._masks[mode]

    def queued_commands_hit(self, drives: Sequence[Sequence[float]],
                            step_s: float | None = None) -> int | None:
        """Index of the first pending command whose swept footprint meets a true obstacle,
        from the robot's true pose now (movers at their scheduled future positions)."""
        return self.oracle.first_hit(self.pose(), self.mode, self.time, drives,
                                     step_s if step_s is not None else self.cfg.command_s)

    def render_view(self, pose: Pose, height: float = 0.34) -> RGBD:
        """RGB-D from the robot camera placed at ``pose`` (movers hidden): the goal image."""
        d = self.data
        saved = d.mocap_pos.copy()
        d.mocap_pos[:, 2] = -50.0
        mujoco.mj_kinematics(self.model, d)
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        ox, _, oz = CAMERA_OFFSET
        pos = np.array([x + ox * c, y + ox * s, height + oz])
        p = math.radians(CAMERA_PITCH_DEG)
        # columns: camera x (forward, pitched down), y (left), z (up) in world coordinates
        fwd = np.array([c * math.cos(p), s * math.cos(p), -math.sin(p)])
        left = np.array([-s, c, 0.0])
        up = np.cross(fwd, left)
        xmat = np.stack([fwd, left, up], axis=1).ravel()
        out = self.camera.render(d, pos, xmat)
        d.mocap_pos[:] = saved
        mujoco.mj_kinematics(self.model, d)
        return out
