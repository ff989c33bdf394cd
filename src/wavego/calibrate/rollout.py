"""One on-policy episode for risk labels: the learned predictor executes whole 16-step
prefixes (`FixedK(16)`) with interruption off and the emergency stop on; at every replanning
time the cues are recorded (by the risk estimator slot of the runtime, which sees exactly
what a deployed estimator sees) and, per controller tick, the world's ground truth, from
which `wavego.risk.labels` derives the outcome of every offset j afterwards."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wavego import paths
from wavego.assembly import RunConfig, Setting, make_predictor, make_reasoner, make_route
from wavego.eval.closed_loop import done_action
from wavego.executor import FixedK, Runtime, RuntimeConfig
from wavego.executor.audit import ExecutionRecord
from wavego.reasoner import initial_task_state
from wavego.risk.cues import SCALAR_CUES, STEP_CUES, CueConfig, Cues, CueTracker
from wavego.risk.labels import FailureConfig, GoalCost, Timeline, prefix_outcome
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.plant import SimPlant
from wavego.types import F64, HORIZON, CommandKind, Observation, Prediction, Subgoal, TaskState


class _NullAudit:
    def write(self, record: ExecutionRecord) -> None:
        del record


class RecordingRisk:
    """A `RiskEstimator` that records the cues at each call and returns zero risk (the
    collection policy is FixedK(16): the risk does not steer it)."""

    def __init__(self, cfg: CueConfig) -> None:
        self.tracker = CueTracker(cfg)
        self.tick = 0
        self.calls: list[tuple[int, float, Cues]] = []

    def step_risk(self, observation: Observation, prediction: Prediction) -> F64:
        return self.step_risk_for(observation, prediction, None)

    def step_risk_for(self, observation: Observation, prediction: Prediction,
                      task_state: TaskState | None) -> F64:
        """`TaskAwareRisk`: the cues with c_t's next node, as the deployed estimator gets."""
        node = task_state.next_node if task_state is not None else None
        self.calls.append((self.tick, observation.t,
                           self.tracker(observation, prediction, node)))
        return np.zeros(prediction.horizon)


@dataclass(frozen=True)
class RolloutConfig:
    """What the collection runs: the predictor checkpoint, its goal head, the env seed, and
    the benchmark setting (route memory by default, as every run: a route-trained predictor
    given no next node never leaves `explore`, and its labels would all be stalls)."""

    checkpoint: str = paths.PREDICTOR
    goal_head: str | None = paths.GOAL_HEAD
    env_seed: int = 0
    setting: Setting = Setting.ROUTE
    failure: FailureConfig = field(default_factory=FailureConfig)
    cues: CueConfig = field(default_factory=CueConfig)


@dataclass(frozen=True, eq=False)
class EpisodeRecords:
    """One episode's replanning records (R rows) and its summary."""

    tick: np.ndarray  # (R,) int64 loop iteration of the call
    t: np.ndarray  # (R,) float64
    step: np.ndarray  # (R, H, len(STEP_CUES)) float32
    scalar: np.ndarray  # (R, len(SCALAR_CUES)) float32
    started: np.ndarray  # (R,) uint8: a prefix started from this rollout
    causes: np.ndarray  # (R, H) uint8 cause bits of F_{t+j}
    observed: np.ndarray  # (R, H) uint8
    success: bool
    collisions: int
    ticks: int
    replans: int


def rollout(episode: EpisodeSpec, cfg: RolloutConfig) -> EpisodeRecords:
    """Run ``episode`` closed loop under the collection policy and label every call."""
    env = ImageNavEnv()
    first, _ = env.reset(seed=cfg.env_seed, options={"episode": episode})
    world = env.world
    if world is None:
        raise RuntimeError("env.reset() built no world")
    plant = SimPlant(world, warmup=False)
    run = RunConfig(predictor="learned", selector="fixed16", interruption=False,
                    checkpoint=cfg.checkpoint, goal_head=cfg.goal_head, setting=cfg.setting)
    recorder = RecordingRisk(cfg.cues)
    route = make_route(run, episode, world)  # the runner's own set-up (closed_loop)
    start = initial_task_state(episode.terminal_mode,
                               route.start_node() if route is not None else None)
    runtime = Runtime(predictor=make_predictor(run, world, episode), risk=recorder,
                      selector=FixedK(HORIZON), goal_image=first["goal_rgb"],
                      task_state=start, reasoner=make_reasoner(run, route),
                      config=RuntimeConfig(interruption=False,
                                           terminal_mode=episode.terminal_mode),
                      audit=_NullAudit())
    cost = GoalCost(world.scene, episode.goal)
    coll: list[int] = []
    faults: list[int] = []
    goal: list[float] = []
    started: set[int] = set()
    cmd = None
    n = 0
    while world.time < episode.timeout_s - 1e-9:
        obs = plant.tick(cmd)
        tally = world.tally
        coll.append(tally.collisions)
        faults.append(tally.transitions_failed + tally.transitions_refused)
        x, y, _ = world.pose()
        goal.append(cost(x, y))
        recorder.tick = n
        used = runtime.counters.predictions_used
        cmd = runtime.tick(obs)
        if runtime.counters.predictions_used > used and recorder.calls:
            started.add(len(recorder.calls) - 1)
        n += 1
        if runtime.task_state.subgoal is Subgoal.DONE and cmd.kind is CommandKind.STOP:
            env.step(done_action(world))
            break
    timeline = Timeline(np.array(coll, np.int64), np.array(faults, np.int64),
                        np.array(goal, np.float64))
    return _pack(recorder, started, timeline, cfg.failure, env, runtime.counters.predictor_calls)


def _pack(recorder: RecordingRisk, started: set[int], timeline: Timeline, failure: FailureConfig,
          env: ImageNavEnv, replans: int) -> EpisodeRecords:
    r = len(recorder.calls)
    causes = np.zeros((r, HORIZON), np.uint8)
    observed = np.zeros((r, HORIZON), np.uint8)
    for i, (tick, _, _) in enumerate(recorder.calls):
        c, o = prefix_outcome(timeline, tick, failure)
        causes[i], observed[i] = c, o
    step = np.zeros((r, HORIZON, len(STEP_CUES)), np.float32)
    scalar = np.zeros((r, len(SCALAR_CUES)), np.float32)
    for i, (_, _, cues) in enumerate(recorder.calls):
        step[i], scalar[i] = cues.step, cues.scalar
    m = env.metrics()
    return EpisodeRecords(
        tick=np.array([c[0] for c in recorder.calls], np.int64),
        t=np.array([c[1] for c in recorder.calls], np.float64), step=step, scalar=scalar,
        started=np.array([i in started for i in range(r)], np.uint8), causes=causes,
        observed=observed, success=bool(m.success), collisions=int(m.collisions),
        ticks=len(timeline.goal_cost), replans=replans)
