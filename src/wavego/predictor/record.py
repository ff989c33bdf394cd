"""One expert episode recorded as training transitions (eq:data-tuple), with noisy execution.

At each command step t the recorder

1. takes the executor-format observation (`SimPlant`), stores it through the one encoding
   (`wavego.predictor.encoding.FrameRecord`) and gets c_t as the runner would
   (`wavego.predictor.taskstate.RuntimeTask`: route memory, the executor's task tracker, the
   terminal-event head's goal cue); the `PredictionContext` the runtime would hand a
   predictor at that step is built too (the on-policy driver predicts from it);
2. asks the privileged expert for its clean action — the *label* (drive, posture = the label
   mode's nominal height, mode, done);
3. executes a perturbed command (`wavego.sim.noise`), sometimes with a deliberately
   premature mode event, and records the failure cause the step produced (tally deltas);
4. tags the step from the world's ground truth (`wavego.predictor.tags`) and records the
   true next-node and goal offsets (the displacement loss's labels); never model inputs.

The observation after the last step is kept too (frames = steps + 1), so every anchor has its
successor observations. Randomness: one generator per episode from (seed, episode index).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from wavego.errors import ConfigError, InfeasibleEpisode
from wavego.executor.protocols import PredictionContext
from wavego.predictor.batch import HISTORY, encode_node, encode_task_state
from wavego.predictor.dagger import Action4, PolicyConfig, PolicyDriver
from wavego.predictor.encoding import FrameRecord, stack_frames
from wavego.predictor.language import LanguageConfig, instruction_for, tokenize
from wavego.predictor.shards import (
    EVENT_HEAD_STRIKE,
    EVENT_INSTABILITY,
    EVENT_NONE,
    NO_MODE,
    PHASES,
)
from wavego.predictor.tags import Sight, SightProbe, Tag, onset_bits
from wavego.predictor.taskstate import RuntimeTask, TaskStateConfig
from wavego.robot_spec import Mode
from wavego.sim.env import MODE_EVENTS, ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.expert import Expert, ExpertAction, Phase
from wavego.sim.noise import (
    DEFAULT_NOISE,
    PERTURB_HOLD,
    PERTURB_POLICY,
    PERTURB_PREMATURE,
    CommandNoise,
    NoiseConfig,
    PrematureEvent,
)
from wavego.sim.plant import SimPlant
from wavego.sim.scene import Kind
from wavego.sim.world import World
from wavego.types import Observation

__all__ = ["PHASES", "EpisodeRecord", "RecordConfig", "pack_records", "record_episode"]
_HOLD_MAX_STEPS = 20  # give up a deliberate stand-up if the robot does not settle by then


@dataclass(frozen=True)
class RecordConfig:
    """How one episode is executed and annotated."""

    noise: NoiseConfig = DEFAULT_NOISE
    language: LanguageConfig = field(default_factory=LanguageConfig)
    max_steps: int | None = None  # truncate episodes (small test collections)
    # on-policy collection: the learned predictor executes, the expert labels (`dagger`)
    policy: PolicyConfig | None = None
    # how c_t is made: the runner's set-up in the route (default) or image-goal setting
    task: TaskStateConfig = field(default_factory=TaskStateConfig)

    def __post_init__(self) -> None:
        if self.max_steps is not None and (isinstance(self.max_steps, bool)
                                           or not isinstance(self.max_steps, int)
                                           or self.max_steps < 1):
            raise ConfigError("max_steps", self.max_steps, "must be None or an integer >= 1")
        if not isinstance(self.task, TaskStateConfig):
            raise ConfigError("task", type(self.task).__name__, "must be a TaskStateConfig")

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"noise": self.noise.to_dict(),
                                  "language_share": self.language.share,
                                  "max_steps": self.max_steps, "task": self.task.to_dict()}
        if self.policy is not None:  # absent otherwise: older collections keep their digest
            out["policy"] = self.policy.to_dict()
        return out


@dataclass(frozen=True)
class EpisodeRecord:
    """One recorded episode: arrays keyed like `wavego.predictor.shards.SCHEMA`
    (without the level prefix), frames (T + 1 rows) and steps (T rows)."""

    index: int
    spec: EpisodeSpec
    frames: dict[str, np.ndarray]
    steps: dict[str, np.ndarray]
    goal_rgb: np.ndarray
    language: np.ndarray
    has_language: bool
    text: str | None
    success: bool
    aborted: bool  # ended early: the expert could not replan from where noise left the robot

    @property
    def n_steps(self) -> int:
        return len(self.steps["exec_action"])


def _under_barrier(world: World, margin: float = 0.15) -> bool:
    x, y, _ = world.pose()
    return any(abs(x - e.x) <= e.hx + margin and abs(y - e.y) <= e.hy + margin
               for e in world.scene.of_kind(Kind.BARRIER))


def _label_mode(world: World, act: ExpertAction) -> Mode:
    if act.mode_event is not None:
        return act.mode_event
    tr = world.controller.transition
    return tr.dst if tr is not None else world.mode


class _Executor:
    """Turns the expert's action into the executed one: noise, premature events, holds."""

    def __init__(self, world: World, config: NoiseConfig, rng: np.random.Generator) -> None:
        self.world = world
        self.rng = rng
        self.noise = CommandNoise(config, rng)
        drawn = PrematureEvent.draw(config, rng)  # drawn always: same stream either way
        # a clean episode is executed exactly as the expert commands it
        self.premature = drawn if self.noise.active else PrematureEvent(None, False)
        self._hold = 0

    def execute(self, act: ExpertAction, t: int) -> tuple[tuple[float, float, float],
                                                          Mode | None, int]:
        w, p = self.world, self.premature
        robot = w.cfg.controller.robot
        limits = robot.limits[w.mode]
        driving = act.phase is Phase.DRIVE and not w.controller.busy
        drive, perturb = self.noise.perturb(act.drive, limits, driving)
        event = act.mode_event
        if driving and p.stand_under_barrier and not p.stood_up and w.mode is Mode.CROUCH \
                and _under_barrier(w):
            self._hold += 1
            settled = w.speed() < 0.03 and w.tilt() < 0.05 and w.time >= \
                w.controller.recover_until
            if settled or self._hold > _HOLD_MAX_STEPS:
                p.stood_up = True
                return (0.0, 0.0, 0.0), (Mode.WALK if settled else None), PERTURB_PREMATURE
            return (0.0, 0.0, 0.0), None, PERTURB_HOLD
        if driving and p.trigger_step is not None and not p.fired and t >= p.trigger_step \
                and w.speed() > 2 * robot.max_transition_speed:
            targets = [tr.dst for tr in robot.transitions if tr.src == w.mode]
            p.fired = True
            event = targets[int(self.rng.integers(len(targets)))]
            perturb = PERTURB_PREMATURE
        return drive, event, perturb


def _int8(value: int) -> np.ndarray:
    return np.asarray(value, np.int8)


def _uint8(value: int) -> np.ndarray:
    return np.asarray(value, np.uint8)


def _mode_id(mode: Mode | None) -> int:
    return NO_MODE if mode is None else mode.index


Observer = Callable[[int, PredictionContext], None]


def record_episode(env: ImageNavEnv, spec: EpisodeSpec, index: int, seed: int,
                   config: RecordConfig, observer: Observer | None = None) -> EpisodeRecord:
    """Run the expert on ``spec`` with noisy execution and record every command step.

    ``observer(t, ctx)`` (optional) sees the `PredictionContext` the runtime would hand a
    predictor at step t: the same observations, commands and c_t the record stores."""
    rng = np.random.default_rng([seed, 0xC011EC7, index])
    obs, _ = env.reset(seed=int(rng.integers(2**31)), options={"episode": spec})
    world = env.world
    if world is None:  # reset always builds one
        raise RuntimeError("env.reset() built no world")
    expert = Expert(world, spec)
    plant = SimPlant(world, warmup=False)
    probe = SightProbe(world, spec)
    text = instruction_for(spec, world.scene, config.language, rng)
    lang, has_lang = tokenize(text)
    executor = _Executor(world, config.noise, rng)
    robot = world.cfg.controller.robot
    driver = None if config.policy is None else PolicyDriver(
        config.policy, robot, np.random.default_rng([seed, 0xDA66E, index]))
    goal = obs["goal_rgb"]
    tasks = RuntimeTask(config.task, world, spec, goal, text)
    # (observation, command executed after it) once per command step, as the runtime keeps it
    history: deque[tuple[Observation, Action4]] = deque(maxlen=HISTORY)
    seen = plant.observe()
    frames = [FrameRecord.from_observation(seen)]
    steps: list[dict[str, np.ndarray]] = []
    prev_sight: Sight | None = None
    prev_zero = True
    aborted = False
    while True:
        t = len(steps)
        task = tasks.update(t, seen)
        ctx = PredictionContext(seen, goal, text, task, seen.mode,
                                (*(o for o, _ in history), seen), tuple(a for _, a in history))
        if observer is not None:
            observer(t, ctx)
        disp, disp_valid = tasks.displacement(task)
        sight = probe.sight()
        onsets = onset_bits(prev_sight, sight)
        prev_sight = sight
        try:
            act = expert.act()
        except InfeasibleEpisode:  # noise pushed the robot where its planner finds no path
            aborted = True
            break
        label_mode = _label_mode(world, act)
        label_post = act.posture if act.posture is not None else \
            robot.limits[label_mode].nominal_height
        drive, event, perturb = executor.execute(act, t)
        exec_post = robot.limits[world.mode].nominal_height
        if driver is not None:
            if act.phase is Phase.DRIVE and not world.controller.busy and perturb not in (
                    PERTURB_HOLD, PERTURB_PREMATURE):
                mine = driver.drive(ctx)
                if mine is not None:
                    drive, perturb = mine, PERTURB_POLICY
            else:  # switch points and the goal stay the expert's
                driver.reset_chunk()
        history.append((seen, (*drive, exec_post)))
        before = (world.tally.head_strikes, world.tally.transitions_failed, world.tally.collisions)
        _, _, terminated, truncated, _ = env.step({
            "drive": np.asarray(drive, np.float32),
            "posture": np.asarray([exec_post], np.float32),
            "mode_event": MODE_EVENTS.index(event), "done": int(act.done)})
        seen = plant.observe()
        tally = world.tally
        code = EVENT_HEAD_STRIKE if tally.head_strikes > before[0] else \
            EVENT_INSTABILITY if tally.transitions_failed > before[1] else EVENT_NONE
        collided = tally.collisions > before[2]
        zero = max(abs(v) for v in act.drive) < 1e-3
        if zero and not prev_zero:
            onsets |= Tag.STOPPING
        prev_zero = zero
        if act.mode_event is not None or event is not None or \
                seen.mode.index != int(frames[-1].mode):
            onsets |= Tag.MODE
        if code != EVENT_NONE or collided:
            onsets |= Tag.FAILURE
        steps.append({
            "exec_action": np.array([*drive, exec_post], np.float32),
            "label_action": np.array([*act.drive, label_post], np.float32),
            "label_mode": _int8(label_mode.index), "label_event": _int8(
                _mode_id(act.mode_event)), "exec_event": _int8(_mode_id(event)),
            "label_done": _uint8(act.done), "task_state": encode_task_state(task),
            "node": encode_node(task.next_node), "displacement": disp,
            "displacement_valid": disp_valid,
            "event": _int8(code), "collided": _uint8(collided), "onsets": _uint8(onsets),
            "perturb": _uint8(perturb), "phase": _uint8(PHASES.index(act.phase)),
            "yielding": _uint8(act.yielding)})
        frames.append(FrameRecord.from_observation(seen))
        if terminated or truncated or (config.max_steps is not None
                                       and len(steps) >= config.max_steps):
            break
    if not steps:
        raise RuntimeError(f"episode {spec.id}: the expert found no plan from the start")
    return EpisodeRecord(
        index=index, spec=spec, frames=stack_frames(frames),
        steps={k: np.stack([s[k] for s in steps]) for k in steps[0]},
        goal_rgb=goal, language=lang, has_language=has_lang, text=text,
        success=bool(env.metrics().success), aborted=aborted)


def pack_records(records: list[EpisodeRecord]) -> dict[str, np.ndarray]:
    """Concatenate whole episodes into one shard's flat tensors (`shards.SCHEMA`)."""
    out: dict[str, np.ndarray] = {}
    for level, attr in (("frame", "frames"), ("step", "steps")):
        for key in getattr(records[0], attr):
            out[f"{level}.{key}"] = np.concatenate([getattr(r, attr)[key] for r in records])
    n_steps = np.array([r.n_steps for r in records], np.int64)
    out.update({
        "episode.goal_rgb": np.stack([r.goal_rgb for r in records]),
        "episode.language": np.stack([r.language for r in records]).astype(np.int32),
        "episode.has_language": np.array([r.has_language for r in records], np.uint8),
        "episode.index": np.array([r.index for r in records], np.int64),
        "episode.scene_seed": np.array([r.spec.scene_seed for r in records], np.int64),
        "episode.terminal_mode": np.array([_mode_id(r.spec.terminal_mode) for r in records],
                                          np.int8),
        "episode.success": np.array([r.success for r in records], np.uint8),
        "episode.aborted": np.array([r.aborted for r in records], np.uint8),
        "episode.frame_offset": np.concatenate([[0], np.cumsum(n_steps + 1)]).astype(np.int64),
        "episode.step_offset": np.concatenate([[0], np.cumsum(n_steps)]).astype(np.int64),
    })
    return out
