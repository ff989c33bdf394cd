"""The multi-rate runtime (§Multi-Rate Execution) in simulated time.

`Runtime.tick(obs)` is one controller tick (20 ms): it takes the latest delivered
observation and returns the command to publish in the same tick. Within it:

- the reasoner is asked for a new task state when task evidence changes (a new RGB-D frame,
  a mode change, the robot coming to rest); its answer arrives after a simulated latency;
- a rollout is requested on prefix end or cancel and becomes available after a simulated
  latency (the drive is zero meanwhile); a buffered rollout is reused only after checks of
  freshness, current mode and task state; K_t comes from the selector (eq:adaptive-k);
- each predicted action is held for one command step (5 ticks) and re-checked and
  re-published every tick; any violated check cancels the rest of the prefix, publishes a
  stop in this tick and asks for renewed sensing;
- posture and mode events go through the transition gate; after one, driving resumes only
  once proprioception confirms the new configuration and a new rollout has been made.

Failures of plug-ins (raising, NaN, wrong shapes) fail closed: zero drive, a record, and the
loop keeps running.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass

from wavego.errors import InvalidValue
from wavego.executor.audit import AuditSink, MemoryAudit
from wavego.executor.backoff import ClearingMove, plan_clearing, plan_retry_move
from wavego.executor.checks import CheckInput, RuntimeChecks
from wavego.executor.clearance import ClearanceChecker
from wavego.executor.config import RuntimeConfig
from wavego.executor.confirm import Confirmation
from wavego.executor.counters import Counters
from wavego.executor.gate import GateOutcome, TransitionGate
from wavego.executor.ids import IdCounter
from wavego.executor.prefix import (
    PrefixStep,
    build_steps,
    fresh,
    prefix_validity,
    queued_drives,
    reuse_veto,
)
from wavego.executor.protocols import (
    Action4,
    PredictionContext,
    Predictor,
    Reasoner,
    RiskEstimator,
    call_latency,
)
from wavego.executor.records import RecordSpec as _RecordSpec
from wavego.executor.records import build_record
from wavego.executor.risk import call_step_risk
from wavego.executor.selectors import PrefixSelector, Selection
from wavego.executor.task import NOT_DUE, TaskTracker
from wavego.executor.validation import PredictorFailure, validate_prediction
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.types import (
    U8,
    ZERO_DRIVE,
    Command,
    CommandKind,
    Drive,
    Observation,
    Prediction,
    TaskState,
    VetoCode,
)

_EPS = 1e-9


@dataclass(frozen=True)
class _Raised:
    """A plug-in raised instead of returning; kept until its simulated latency has passed."""

    text: str


@dataclass
class _Pending:
    ctx: PredictionContext
    pid: int
    raw: object
    ready_at: float


@dataclass
class _Prefix:
    prediction: Prediction
    selection: Selection
    steps: list[PrefixStep]
    index: int = 0
    ticks: int = 0  # ticks the current step has been held
    command: Command | None = None
    previous: Drive = ZERO_DRIVE
    settle_deadline: float | None = None
    start_twist: Drive = ZERO_DRIVE  # measured when it started (residual: the robot's lag)
    started_at: float = 0.0


class Runtime:
    """The executor: prefix selection, per-tick checks, gate, records, scheduling."""

    def __init__(
        self,
        *,
        predictor: Predictor,
        risk: RiskEstimator,
        selector: PrefixSelector,
        goal_image: U8,
        task_state: TaskState,
        reasoner: Reasoner | None = None,
        language: str | None = None,
        robot: RobotSpec = DEFAULT_ROBOT,
        config: RuntimeConfig | None = None,
        audit: AuditSink | None = None,
    ) -> None:
        self.config = config or RuntimeConfig()
        self.robot = robot
        self.counters = Counters()
        self.audit: AuditSink = audit if audit is not None else MemoryAudit()
        self._predictor = predictor
        self._risk = risk
        self._selector = selector
        self._goal = goal_image
        self._language = language
        self._tasks = TaskTracker(reasoner, task_state, goal_image, language, self.config,
                                  self.counters)
        self._clearance = ClearanceChecker(robot, self.config.clearance)
        self._checks = RuntimeChecks(self._clearance, self.config.freshness, self.config.residual)
        self._gate = TransitionGate(robot, self.config.gate, self._clearance)
        self._ids = IdCounter()
        self._height: float | None = None
        self._prefix: _Prefix | None = None
        self._pending: _Pending | None = None
        self._buffered: Prediction | None = None
        self._confirm: Confirmation | None = None
        self._clearing: ClearingMove | None = None
        self._boxed = 0  # clearance/e-stop cancels in a row with no command step completed
        self._refusals = 0  # risk-budget K = 0 selections in a row with the robot still
        self._stale_noted = False  # a stale_sensing hold was recorded since the last request
        self._renew: tuple[float, float] | None = None
        self._configured_at = -math.inf
        self._published: Command | None = None
        # (observation, command published then) once per command step: the predictor's history
        self._history: deque[tuple[Observation, Action4]] = deque(
            maxlen=max(self.config.history - 1, 1))

    # ------------------------------------------------------------ public state

    @property
    def task_state(self) -> TaskState:
        """The last valid task state (a malformed one is never adopted)."""
        return self._tasks.state

    @property
    def suspended(self) -> bool:
        """True while task progression is suspended after a malformed task state."""
        return self._tasks.suspended

    @property
    def published(self) -> Command | None:
        return self._published

    def pending(self) -> tuple[tuple[Drive, float], ...]:
        """The drive commands still to run, as (drive, seconds): the current one with its
        remaining hold, then the rest of the prefix up to its end or its event. Empty when
        no prefix runs. What an evaluator checks against ground truth for reaction latency."""
        p = self._prefix
        if p is None or p.index >= len(p.steps):
            return ()
        timing = self.config.timing
        step_s = timing.ticks_per_step * timing.tick
        cur = p.steps[p.index]
        if cur.kind is not CommandKind.DRIVE:
            return ()
        left = (timing.ticks_per_step - p.ticks) * timing.tick
        return ((cur.drive, left), *((d, step_s) for d in queued_drives(p.steps, p.index)))

    # ------------------------------------------------------------ the tick

    def tick(self, obs: Observation) -> Command:
        """One controller tick on the latest observation; returns the command to publish."""
        if self._height is None:
            self._height = obs.proprio.body_height
        self._checks.observe(obs)
        self._gate.observe(obs)
        refused = self._tasks.update(obs)
        if refused is not None:
            self._write(obs, _RecordSpec(CommandKind.STOP, True, VetoCode.TASKSTATE_MALFORMED,
                                         note=str(refused)[:300]))
        self._poll_prediction(obs)
        cmd = self._decide(obs)
        self._published = cmd
        if self.counters.ticks % self.config.timing.ticks_per_step == 0:
            height = self._height if self._height is not None else obs.proprio.body_height
            self._history.append((obs, (*cmd.drive, height)))
        self.counters.ticks += 1
        return cmd

    def _decide(self, obs: Observation) -> Command:
        if self._confirm is not None and not self._step_confirm(obs):
            return self._hold_stop(obs, VetoCode.OK, "await confirmation")
        if self._clearing is not None:
            return self._clearing_tick(obs, self._clearing)
        if self._prefix is None:
            self._try_start(obs)
        if self._prefix is None:
            self._maybe_request(obs)
            return self._hold_stop(obs, VetoCode.OK, "await prediction")
        return self._step_prefix(obs)

    # ------------------------------------------------------------ prefix execution

    def _step_prefix(self, obs: Observation) -> Command:
        p = self._prefix
        if p is None:  # pragma: no cover - guarded by the caller
            return self._hold_stop(obs, VetoCode.OK, "no prefix")
        if p.ticks >= self.config.timing.ticks_per_step:
            self._boxed = 0  # a whole command step ran: not boxed in
            p.index += 1
            p.ticks = 0
            p.previous = p.command.drive if p.command is not None else ZERO_DRIVE
            p.command = None
        if p.index >= len(p.steps):
            self._prefix = None
            self._try_start(obs)
            if self._prefix is not None:
                return self._step_prefix(obs)
            self._maybe_request(obs)
            return self._hold_stop(obs, VetoCode.PREFIX_END, "prefix end")
        step = p.steps[p.index]
        if step.kind is CommandKind.DRIVE:
            return self._drive_tick(obs, p, step)
        return self._event_tick(obs, p, step)

    def _drive_tick(self, obs: Observation, p: _Prefix, step: PrefixStep) -> Command:
        timing = self.config.timing
        drive = step.drive
        if self._clearance.emergency(obs, drive):
            return self._cancel(obs, VetoCode.ESTOP, GateOutcome(clear=False))
        gamma = GateOutcome()
        if self.config.interruption:
            lookahead = self.config.clearance.prefix_lookahead
            queue = queued_drives(p.steps, p.index) if lookahead else ()
            inp = CheckInput(drive=drive, previous=p.previous,
                             hold_left=(timing.ticks_per_step - p.ticks) * timing.tick,
                             held_for=p.ticks * timing.tick, offset=step.offset,
                             prediction=p.prediction, queue=queue,
                             step_s=timing.ticks_per_step * timing.tick,
                             start_twist=p.start_twist, since_start=obs.t - p.started_at)
            veto, gamma = self._checks.run(obs, inp, self._tasks.state)
            if veto is not VetoCode.OK:
                return self._cancel(obs, veto, gamma)
        if p.command is None:
            limits = self.robot.limits[obs.mode]
            if (obs.mode != p.prediction.assumed_mode or obs.proprio.transition_active
                    or not limits.admits(drive)):
                bad = GateOutcome(gamma.fresh, gamma.stable, gamma.clear, gamma.goal, False)
                self._write(obs, _RecordSpec(CommandKind.DRIVE, True, VetoCode.INVALID_COMMAND,
                                             prediction=p.prediction, selection=p.selection,
                                             offset=step.offset, gate=bad, note="drive refused"))
                return self._cancel(obs, VetoCode.INVALID_COMMAND, bad)
            cmd = Command(kind=CommandKind.DRIVE, drive=drive, stamp=obs.t,
                          ttl=self.robot.command_ttl, offset=step.offset,
                          prediction_id=p.prediction.prediction_id,
                          command_id=self._ids.next_command())
            self._write(obs, _RecordSpec(CommandKind.DRIVE, False, VetoCode.OK, command=cmd,
                                         prediction=p.prediction, selection=p.selection,
                                         offset=step.offset, gate=gamma))
            p.command = cmd
        else:
            cmd = p.command.refreshed(obs.t)
        p.ticks += 1
        self._maybe_prefetch(obs, p)
        return cmd

    def _maybe_prefetch(self, obs: Observation, p: _Prefix) -> None:
        """Speculative request one latency before a drive-only prefix ends (config)."""
        timing = self.config.timing
        if not timing.prefetch or self._pending is not None or self._buffered is not None:
            return
        if any(s.kind is not CommandKind.DRIVE for s in p.steps):
            return
        ticks_left = (len(p.steps) - p.index) * timing.ticks_per_step - p.ticks
        if ticks_left * timing.tick <= timing.predictor_latency + _EPS:
            self._request(obs)

    def _event_tick(self, obs: Observation, p: _Prefix, step: PrefixStep) -> Command:
        """Settle, gate, then dispatch or refuse a posture/mode event (never substitute)."""
        gcfg = self.config.gate
        if p.settle_deadline is None:
            p.settle_deadline = obs.t + self.config.timing.settle_timeout
        still = obs.proprio.planar_speed <= gcfg.max_speed and abs(obs.proprio.wz) <= (
            gcfg.max_yaw_rate)
        if not still and obs.t < p.settle_deadline - _EPS:
            return self._hold_stop(obs, VetoCode.OK, "settle before event")
        height = self._height if self._height is not None else obs.proprio.body_height
        task = self._tasks.state
        gamma = self._gate.evaluate(obs, step.kind, step.mode, step.posture, height, task,
                                    self.config.terminal_mode, self._tasks.suspended)
        self._prefix = None
        is_mode = step.kind is CommandKind.MODE
        if not gamma.passed:
            if is_mode:
                self.counters.transitions_rejected += 1
            else:
                self.counters.postures_rejected += 1
            self._write(obs, _RecordSpec(step.kind, True, gamma.veto, prediction=p.prediction,
                                         selection=p.selection, offset=step.offset, gate=gamma,
                                         posture=step.posture, mode=step.mode,
                                         note="event refused by the gate"))
            if gamma.veto is VetoCode.GATE_CLEAR:  # too close to something: move away first
                self._start_clearing(obs, gamma.veto, self.config.gate.clearance
                                     + self.config.backoff.gate_extra)
            elif is_mode and (left := self._gate.retry_blocked(obs.mode, step.mode)):
                self._start_clearing(obs, gamma.veto, retry=left)  # failed here: drive on
            return self._hold_stop(obs, gamma.veto, "event refused")
        cmd = Command(kind=step.kind, posture=step.posture, mode=step.mode, stamp=obs.t,
                      ttl=self.robot.command_ttl, offset=step.offset,
                      prediction_id=p.prediction.prediction_id,
                      command_id=self._ids.next_command())
        self._write(obs, _RecordSpec(step.kind, False, VetoCode.OK, command=cmd,
                                     prediction=p.prediction, selection=p.selection,
                                     offset=step.offset, gate=gamma))
        if is_mode and step.mode is not None:
            edge = self.robot.transition(obs.mode, step.mode)
            duration = edge.duration if edge is not None else 0.0
            self.counters.transitions_dispatched += 1
        else:
            duration = self.config.timing.posture_duration
            self.counters.postures_dispatched += 1
            self._height = step.posture
        self._confirm = Confirmation(step.kind, step.mode, step.posture, obs.mode,
                                 obs.t + duration + self.config.timing.confirm_margin)
        self._drop_predictions(VetoCode.PREDICTION_MODE)
        return cmd

    def _step_confirm(self, obs: Observation) -> bool:
        """True once the event is confirmed (or has failed) from proprioception."""
        c = self._confirm
        if c is None:
            return True
        prop = obs.proprio
        done, failed = c.observe(prop, self.config.gate.height_tolerance)
        if not done and not failed and obs.t <= c.deadline + _EPS:
            return False
        self._confirm = None
        self._configured_at = obs.t
        self._height = prop.body_height
        self._drop_predictions(VetoCode.PREDICTION_MODE)
        if not done:
            veto = VetoCode.TRANSITION_FAILED if c.kind is CommandKind.MODE else (
                VetoCode.POSTURE_FAILED)
            if c.kind is CommandKind.MODE:
                self.counters.transitions_failed += 1
                if c.mode is not None:
                    self._gate.note_failed(c.start_mode, c.mode)
            self._new_stop(obs, veto, "event not confirmed")
        return True

    def _cancel(self, obs: Observation, veto: VetoCode, gamma: GateOutcome) -> Command:
        """Cancel the rest of the prefix, stop in this tick, ask for renewed sensing."""
        p = self._prefix
        self._prefix = None
        self.counters.cancels[veto] += 1
        self._drop_predictions(veto)
        self._renew = (obs.rgbd_stamp, obs.lidar_stamp)
        offset = p.steps[min(p.index, len(p.steps) - 1)].offset if p else 0
        stop = self._new_stop(obs, veto, "cancel", p, offset, gamma)
        if veto in (VetoCode.CLEARANCE, VetoCode.ESTOP):
            self._boxed += 1
            if self._boxed >= self.config.backoff.boxed_cancels:
                self._boxed = 0
                cfg = self.config.backoff
                gap = float(self._clearance.scan(obs).gap.min())
                node = self._tasks.state.next_node if cfg.boxed_toward_node else None
                self._start_clearing(obs, veto, gap + cfg.boxed_gain,
                                     toward=None if node is None else (node.dx, node.dy))
        return stop

    # ------------------------------------------------------------ clearing moves

    def _note_refusal(self, obs: Observation, veto: VetoCode) -> None:
        """Count K = 0 risk refusals of a still robot; after `BackoffConfig.risk_refusals` in
        a row, move it away from a return nearer than ``risk_gap`` (none: it keeps waiting)."""
        cfg = self.config.backoff
        still = obs.proprio.planar_speed <= self.config.gate.max_speed
        self._refusals = self._refusals + 1 if veto is VetoCode.RISK_BUDGET and still else 0
        if self._refusals >= cfg.risk_refusals:
            self._refusals = 0
            self._start_clearing(obs, veto, cfg.risk_gap)

    def _start_clearing(self, obs: Observation, reason: VetoCode, need: float = 0.0,
                        retry: float | None = None,
                        toward: tuple[float, float] | None = None) -> None:
        """Plan a clearing move towards a free gap of ``need`` m (ending as near ``toward``,
        a body-frame point, as it can) or, with ``retry``, straight on that far so a failed
        mode change may be retried (none when impossible)."""
        cfg = self.config.backoff
        if not cfg.enabled or obs.proprio.transition_active:
            return
        limits = self.robot.limits[obs.mode]
        if retry is not None:
            plan = plan_retry_move(retry + cfg.resolution,
                                   lambda drive, s: self._clearance.swept_clear(obs, drive, s),
                                   limits, cfg)
        else:
            geom = self._clearance.scan(obs)
            plan = plan_clearing(geom.px, geom.py, self.robot.length / 2.0,
                                 self.robot.width / 2.0, limits, need, cfg, toward,
                                 functools.partial(self._clearance.move_clear, obs))
        if plan is not None:
            self._clearing = ClearingMove(plan, reason)

    def _clearing_tick(self, obs: Observation, c: ClearingMove) -> Command:
        """Run the clearing move under the emergency stop and the swept check; then stop
        and ask for a new prediction."""
        drive = c.plan.drive
        left = c.plan.duration if c.ends_at is None else c.ends_at - obs.t
        if left <= _EPS:
            self._clearing = None
            self._drop_predictions(c.reason)
            return self._new_stop(obs, VetoCode.OK, "clearing move done")
        stale = not fresh(obs, self.config.freshness)
        blocked = stale or not (self._clearance.move_clear(obs, drive, left)
                                and self.robot.limits[obs.mode].admits(drive))
        if blocked:
            veto = VetoCode.STALE_SENSING if stale else VetoCode.CLEARANCE
            self._clearing = None
            self._drop_predictions(veto)
            return self._new_stop(obs, veto, "clearing move stopped",
                                  gamma=GateOutcome(fresh=not stale, clear=stale))
        if c.command is None:
            c.ends_at = obs.t + c.plan.duration
            c.command = Command(kind=CommandKind.DRIVE, drive=drive, stamp=obs.t,
                                ttl=self.robot.command_ttl, command_id=self._ids.next_command())
            self.counters.clearing_moves += 1
            self._drop_predictions(c.reason)
            self._write(obs, _RecordSpec(CommandKind.DRIVE, False, VetoCode.OK,
                                         command=c.command,
                                         note=f"clearing move ({c.reason.value})"))
            return c.command
        return c.command.refreshed(obs.t)

    # ------------------------------------------------------------ stops and records

    def _hold_stop(self, obs: Observation, veto: VetoCode, note: str) -> Command:
        cur = self._published
        if cur is not None and cur.kind is CommandKind.STOP:
            return cur.refreshed(obs.t)
        return self._new_stop(obs, veto, note)

    def _new_stop(self, obs: Observation, veto: VetoCode, note: str, p: _Prefix | None = None,
                  offset: int = 0, gamma: GateOutcome | None = None) -> Command:
        pid = p.prediction.prediction_id if p else -1
        cmd = Command(kind=CommandKind.STOP, stamp=obs.t, ttl=self.robot.command_ttl,
                      offset=offset, prediction_id=pid, command_id=self._ids.next_command())
        self._write(obs, _RecordSpec(CommandKind.STOP, False, veto, command=cmd,
                                     prediction=p.prediction if p else None,
                                     selection=p.selection if p else None, offset=offset,
                                     gate=gamma or GateOutcome(), note=note))
        self._published = cmd
        return cmd

    def _write(self, obs: Observation, spec: _RecordSpec) -> None:
        record = build_record(spec, obs, self._ids.next_record(), self._selector.name,
                              self._tasks.state.subgoal)
        if spec.rejected:
            self.counters.rejections += 1
        else:
            self.counters.dispatches += 1
        self.audit.write(record)

    # ------------------------------------------------------------ predictions

    def _drop_predictions(self, veto: VetoCode) -> None:
        """Discard in-flight and buffered rollouts: their context no longer holds."""
        if self._pending is not None:
            self.counters.predictions_discarded[veto] += 1
            self._pending = None
        if self._buffered is not None:
            self.counters.predictions_discarded[veto] += 1
            self._buffered = None

    def _maybe_request(self, obs: Observation) -> None:
        if self._pending is not None or self._buffered is not None or self._confirm is not None:
            return
        if obs.proprio.transition_active:
            return
        if self._renew is not None:
            rgbd, lidar = self._renew
            if obs.rgbd_stamp <= rgbd or obs.lidar_stamp <= lidar:
                self._note_stale(obs)
                return
            self._renew = None
        self._stale_noted = False
        self._request(obs)

    def _note_stale(self, obs: Observation) -> None:
        """Holding for renewed sensing that has gone stale: say so once in the audit log (a
        robot that stands still must leave a record of why, not only one that is stopped)."""
        if self._stale_noted or fresh(obs, self.config.freshness):
            return
        self._stale_noted = True
        self._write(obs, _RecordSpec(CommandKind.STOP, True, VetoCode.STALE_SENSING,
                                     note="holding: sensing stale, awaiting renewal"))

    def _request(self, obs: Observation) -> None:
        past = list(self._history)
        past = past[max(len(past) - (self.config.history - 1), 0):]
        ctx = PredictionContext(obs, self._goal, self._language, self._tasks.state, obs.mode,
                                (*(o for o, _ in past), obs), tuple(a for _, a in past))
        pid = self._ids.next_prediction()
        self.counters.predictor_calls += 1
        self._pending = self._start_prediction(ctx, pid, obs)

    def _start_prediction(self, ctx: PredictionContext, pid: int, obs: Observation) -> _Pending:
        """Simulated time: call now, due a latency later (`executor.realtime`: a worker)."""
        raw: object
        try:
            raw = self._predictor.predict(ctx)
        except Exception as err:  # any predictor bug must fail closed, never crash the loop
            raw = _Raised(repr(err)[:200])
        ready = obs.t + call_latency(self._predictor, self.config.timing.predictor_latency)
        return _Pending(ctx, pid, raw, ready)

    def _take_prediction(self, pend: _Pending, obs: Observation) -> object:
        """The pending call's answer if it is due at ``obs``, else `NOT_DUE`."""
        return NOT_DUE if obs.t + _EPS < pend.ready_at else pend.raw

    def _poll_prediction(self, obs: Observation) -> None:
        pend = self._pending
        if pend is None:
            return
        raw = self._take_prediction(pend, obs)
        if raw is NOT_DUE:
            return
        self._pending = None
        if isinstance(raw, _Raised):
            result: Prediction | PredictorFailure = PredictorFailure(
                VetoCode.PREDICTOR_FAILED, "predict", raw.text)
        else:
            result = validate_prediction(raw, pend.ctx, pend.pid)
        if isinstance(result, PredictorFailure):
            self.counters.predictor_failures[result.veto] += 1
            self._renew = (obs.rgbd_stamp, obs.lidar_stamp)
            self._write(obs, _RecordSpec(CommandKind.DRIVE, True, result.veto,
                                         note=f"{result.field}: {result.reason}"[:300]))
            return
        self._buffered = result
        goal = result.extra.get("goal")
        self._tasks.goal_cue = float(goal[0]) if goal is not None else None

    def _try_start(self, obs: Observation) -> None:
        """Start a prefix from the buffered rollout if it passes reuse checks and K_t > 0."""
        pred = self._buffered
        if pred is None or self._confirm is not None:
            return
        self._buffered = None
        veto = reuse_veto(obs, pred, self._tasks.state, self._configured_at,
                          self.config.timing.max_prediction_age)
        if veto is not VetoCode.OK:
            self.counters.predictions_discarded[veto] += 1
            self._write(obs, _RecordSpec(CommandKind.DRIVE, True, veto, prediction=pred,
                                         note="buffered rollout discarded"))
            return
        try:
            risk = call_step_risk(self._risk, obs, pred, self._tasks.state)
        except Exception as err:  # a broken risk model fails closed like a broken predictor
            risk = InvalidValue("step_risk", repr(err)[:120], "risk estimator raised")
        if isinstance(risk, InvalidValue):
            self._refuse_rollout(obs, pred, None, VetoCode.RISK_INVALID, str(risk))
            return
        height = self._height if self._height is not None else obs.proprio.body_height
        tol = self.config.gate.height_tolerance
        validity = prefix_validity(pred, obs, self.robot, height, self.config.candidates,
                                   self.config.freshness, tol)
        sel = self._selector.select(pred, risk, validity)
        self.counters.k_selected[sel.k] += 1
        if sel.k == 0:
            self._refuse_rollout(obs, pred, sel, sel.veto, "K=0: stop and re-sense")
            self._note_refusal(obs, sel.veto)
            return
        self._refusals = 0
        self.counters.predictions_used += 1
        prop = obs.proprio
        self._prefix = _Prefix(pred, sel, build_steps(pred, sel.k, obs.mode, height, tol),
                               start_twist=(prop.vx, prop.vy, prop.wz), started_at=obs.t)

    def _refuse_rollout(self, obs: Observation, pred: Prediction, sel: Selection | None,
                        veto: VetoCode, note: str) -> None:
        self._renew = (obs.rgbd_stamp, obs.lidar_stamp)
        self._write(obs, _RecordSpec(CommandKind.DRIVE, True, veto, prediction=pred,
                                     selection=sel, note=note[:300]))

