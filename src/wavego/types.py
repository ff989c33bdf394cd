"""Frozen, validated types that cross the executor's boundaries.

Everything that enters the executor from outside (the simulator adapter, a predictor, a
reasoner) is checked once, here, at construction, and arrays are made read-only so no
later stage can mutate what an earlier stage validated. Errors name the field and quote the
value. The executor then trusts these objects and stays cheap at controller rate.

Array dtypes: images are ``uint8``, depth, LiDAR and latents ``float32``; actions, posture
targets and cues are stored as ``float64`` (they are small and feed arithmetic).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wavego.errors import DtypeError, InvalidValue, MalformedTaskState, NonFiniteError, ShapeError
from wavego.robot_spec import DEFAULT_ROBOT, MODES, Mode

HORIZON = 16  # H, the number of predicted steps (paper: "We specify H=16").
# the order of `Proprio`'s measured fields wherever they travel as a vector (the simulator's
# observation dict, the predictor's stored frames and its model input): defined once, here
PROPRIO_FIELDS: tuple[str, ...] = ("vx", "vy", "wz", "body_height", "roll", "pitch")

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]


class Subgoal(StrEnum):
    """The fixed vocabulary of next subgoals u in c_t (eq:semantic-state)."""

    EXPLORE = "explore"
    APPROACH = "approach"
    STOP = "stop"
    LOWER_POSTURE = "lower_posture"
    DONE = "done"


class VetoCode(StrEnum):
    """Why a command was cancelled, rejected or not produced. ``OK`` means no veto."""

    OK = "ok"
    CLEARANCE = "clearance"
    ESTOP = "estop"
    STALE_SENSING = "stale_sensing"
    TASK_CHANGED = "task_changed"
    RESIDUAL = "residual"
    RISK_BUDGET = "risk_budget"
    RISK_INVALID = "risk_invalid"
    INVALID_COMMAND = "invalid_command"
    TASK_STOP = "task_stop"  # a drive while the task state says stop (or done)
    GATE_FRESH = "gate_fresh"
    GATE_STABLE = "gate_stable"
    GATE_CLEAR = "gate_clear"
    GATE_GOAL = "gate_goal"
    GATE_VALID = "gate_valid"
    PREDICTOR_FAILED = "predictor_failed"
    PREDICTOR_NONFINITE = "predictor_nonfinite"
    PREDICTOR_SHAPE = "predictor_shape"
    PREDICTOR_DTYPE = "predictor_dtype"
    PREDICTION_STALE = "prediction_stale"
    PREDICTION_MODE = "prediction_mode"
    PREDICTION_TASK = "prediction_task"
    TTL_EXPIRED = "ttl_expired"
    TASKSTATE_MALFORMED = "taskstate_malformed"
    TRANSITION_FAILED = "transition_failed"
    POSTURE_FAILED = "posture_failed"
    PREFIX_END = "prefix_end"


class CommandKind(StrEnum):
    """The hybrid command interface: continuous drive and posture, discrete mode events."""

    DRIVE = "drive"
    POSTURE = "posture"
    MODE = "mode"
    STOP = "stop"


# ---------------------------------------------------------------- helpers


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise InvalidValue(name, value, "must be a real number")
    out = float(value)
    if not math.isfinite(out):
        raise NonFiniteError(name, value, "must be finite")
    return out


def _unit(name: str, value: Any) -> float:
    out = _number(name, value)
    if not 0.0 <= out <= 1.0:
        raise InvalidValue(name, value, "must lie in [0, 1]")
    return out


def frozen_array(name: str, value: Any, dtype: type[np.generic], ndim: int) -> NDArray[Any]:
    """``value`` as a read-only array of ``dtype`` and ``ndim``; copies only when it must.

    Only a same-kind conversion is accepted (float to float, uint8 to uint8): an int array
    given where floats are expected is a producer bug, and silently casting hides it.
    """
    if not isinstance(value, np.ndarray):
        raise DtypeError(name, type(value).__name__, "must be a numpy array")
    want = np.dtype(dtype)
    if want.kind == "f" and value.dtype.kind != "f":
        raise DtypeError(name, str(value.dtype), f"must be a floating dtype ({want})")
    if want.kind != "f" and value.dtype != want:
        raise DtypeError(name, str(value.dtype), f"must be {want}")
    if value.ndim != ndim:
        raise ShapeError(name, value.shape, f"must have {ndim} dimensions")
    if want.kind == "f" and not bool(np.isfinite(value).all()):
        raise NonFiniteError(name, "array with NaN/Inf", "must be finite")
    out = value if value.dtype == want else value.astype(want)
    if out.flags.writeable:
        out = out.copy() if out is value else out
        out.flags.writeable = False
    return out


def _mode(name: str, value: Any) -> Mode:
    if isinstance(value, Mode):
        return value
    try:
        return Mode(value)
    except ValueError:
        raise InvalidValue(name, value, f"must be one of {[m.value for m in MODES]}") from None


# ---------------------------------------------------------------- sensing


@dataclass(frozen=True, kw_only=True)
class Proprio:
    """Proprioceptive state: measured body-frame velocities, posture, locomotion mode."""

    vx: float
    vy: float
    wz: float
    body_height: float
    roll: float
    pitch: float
    mode: Mode
    transition_active: bool = False
    transition_target: Mode | None = None
    stamp: float

    def __post_init__(self) -> None:
        for name in ("vx", "vy", "wz", "body_height", "roll", "pitch", "stamp"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        if self.body_height <= 0.0:
            raise InvalidValue("body_height", self.body_height, "must be positive")
        object.__setattr__(self, "mode", _mode("mode", self.mode))
        if not isinstance(self.transition_active, bool):
            raise InvalidValue("transition_active", self.transition_active, "must be a bool")
        if self.transition_target is not None:
            target = _mode("transition_target", self.transition_target)
            object.__setattr__(self, "transition_target", target)

    @property
    def planar_speed(self) -> float:
        return math.hypot(self.vx, self.vy)

    def vector(self) -> F32:
        """The measured fields as float32, in `PROPRIO_FIELDS` order."""
        return np.array([getattr(self, f) for f in PROPRIO_FIELDS], np.float32)

    @property
    def tilt(self) -> float:
        return max(abs(self.roll), abs(self.pitch))


@dataclass(frozen=True, kw_only=True, eq=False)
class Observation:
    """The latest delivered sensor data at tick time ``t``, each sensor with its capture stamp.

    LiDAR beam i points at angle ``2*pi*i/N`` counter-clockwise from the body +x axis and is
    mounted at the body centre; a beam without a hit reads ``lidar_max_range``. ``embedding``
    is an optional observed latent (same space as ``Prediction.latent``) for residual checks.
    """

    t: float
    rgb: U8
    depth: F32
    rgbd_stamp: float
    lidar: F32
    lidar_stamp: float
    lidar_max_range: float
    proprio: Proprio
    embedding: F32 | None = None

    def __post_init__(self) -> None:
        t = _number("t", self.t)
        object.__setattr__(self, "t", t)
        rgb = frozen_array("rgb", self.rgb, np.uint8, 3)
        if rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
            raise ShapeError("rgb", rgb.shape, "must be (H, W, 3) with H, W >= 1")
        depth = frozen_array("depth", self.depth, np.float32, 2)
        if depth.shape != rgb.shape[:2]:
            raise ShapeError("depth", depth.shape, f"must match rgb (H, W) = {rgb.shape[:2]}")
        if bool((depth < 0).any()):
            raise InvalidValue("depth", "negative entries", "depth is a distance in metres")
        max_range = _number("lidar_max_range", self.lidar_max_range)
        if max_range <= 0:
            raise InvalidValue("lidar_max_range", max_range, "must be positive")
        lidar = frozen_array("lidar", self.lidar, np.float32, 1)
        if lidar.shape[0] < 4:
            raise ShapeError("lidar", lidar.shape, "needs at least 4 beams")
        if bool((lidar < 0).any()) or bool((lidar > max_range * (1 + 1e-6)).any()):
            raise InvalidValue("lidar", "ranges outside [0, max]", f"max is {max_range}")
        for name in ("rgbd_stamp", "lidar_stamp"):
            stamp = _number(name, getattr(self, name))
            if stamp > t + 1e-9:
                raise InvalidValue(name, stamp, f"capture stamp is later than t={t}")
            object.__setattr__(self, name, stamp)
        if not isinstance(self.proprio, Proprio):
            raise InvalidValue("proprio", type(self.proprio).__name__, "must be a Proprio")
        if self.proprio.stamp > t + 1e-9:
            raise InvalidValue("proprio.stamp", self.proprio.stamp, f"later than t={t}")
        if self.embedding is not None:
            emb = frozen_array("embedding", self.embedding, np.float32, 1)
            object.__setattr__(self, "embedding", emb)
        object.__setattr__(self, "rgb", rgb)
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "lidar", lidar)
        object.__setattr__(self, "lidar_max_range", max_range)

    @property
    def mode(self) -> Mode:
        return self.proprio.mode

    def ages(self) -> tuple[float, float, float]:
        """Sensor ages ``(rgbd, lidar, proprio)`` at tick time ``t``, in seconds."""
        return (self.t - self.rgbd_stamp, self.t - self.lidar_stamp, self.t - self.proprio.stamp)


# ---------------------------------------------------------------- task state


@dataclass(frozen=True)
class NodeRef:
    """The next node of the route memory (``wavego.route``) as c_t carries it beside the next
    subgoal u: its index on the route, its pose relative to the robot in the robot's body
    frame (dx forward, dy left, in metres; dyaw in radians, wrapped), the mode the route
    requires from that node on, and whether it is the route's last node (the goal)."""

    index: int
    dx: float
    dy: float
    dyaw: float
    mode: Mode
    last: bool

    def __post_init__(self) -> None:
        if isinstance(self.index, bool) or not isinstance(self.index, int | np.integer) or (
                self.index < 0):
            raise InvalidValue("next_node.index", self.index, "must be an integer >= 0")
        object.__setattr__(self, "index", int(self.index))
        for name in ("dx", "dy", "dyaw"):
            object.__setattr__(self, name, _number(f"next_node.{name}", getattr(self, name)))
        object.__setattr__(self, "mode", _mode("next_node.mode", self.mode))
        if not isinstance(self.last, bool):
            raise InvalidValue("next_node.last", self.last, "must be a bool")

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "dx": self.dx, "dy": self.dy, "dyaw": self.dyaw,
                "mode": self.mode.value, "last": self.last}


@dataclass(frozen=True)
class TaskState:
    """c_t = (p, s, u, κ, b) of eq:semantic-state.

    ``dependencies`` is the ordered chain of subgoals of this task (b); the next subgoal u
    must belong to it when it is not empty, and everything before u in b counts as done.
    ``next_node`` is the route-memory setting's next node (None in the image-goal setting):
    the subgoal field then names the place to reach next, not only the kind of subgoal.
    """

    progress: float
    evidence: float
    subgoal: Subgoal
    confidence: float
    dependencies: tuple[Subgoal, ...] = ()
    next_node: NodeRef | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "progress", _unit("progress", self.progress))
        evidence = _number("evidence", self.evidence)
        if evidence < 0:
            raise InvalidValue("evidence", evidence, "accumulated evidence is non-negative")
        object.__setattr__(self, "evidence", evidence)
        object.__setattr__(self, "confidence", _unit("confidence", self.confidence))
        if not isinstance(self.subgoal, Subgoal):
            raise InvalidValue("subgoal", self.subgoal, "must be a Subgoal")
        if not isinstance(self.dependencies, tuple) or not all(
            isinstance(d, Subgoal) for d in self.dependencies
        ):
            raise InvalidValue("dependencies", self.dependencies, "must be a tuple of Subgoal")
        if len(set(self.dependencies)) != len(self.dependencies):
            raise InvalidValue("dependencies", self.dependencies, "must not repeat a subgoal")
        if self.dependencies and self.subgoal not in self.dependencies:
            raise InvalidValue("subgoal", self.subgoal, f"not in dependencies {self.dependencies}")
        if self.next_node is not None and not isinstance(self.next_node, NodeRef):
            raise InvalidValue("next_node", self.next_node, "must be a NodeRef or None")

    def same_task(self, other: TaskState) -> bool:
        """True when u and b agree, and the next node asks for the same mode and is the goal
        or not alike: progress, evidence and the robot's motion relative to the node drift
        without changing the task, and so does moving on to the next node of the same stretch
        (the executor cancels pending commands on a task change: a task that changed with
        every node, every 0.5 m, would stop the robot there each time)."""
        return (self.subgoal == other.subgoal and self.dependencies == other.dependencies
                and _node_task(self.next_node) == _node_task(other.next_node))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "progress": self.progress,
            "evidence": self.evidence,
            "subgoal": self.subgoal.value,
            "confidence": self.confidence,
            "dependencies": [d.value for d in self.dependencies],
        }
        if self.next_node is not None:  # absent otherwise: image-goal records stay as they were
            out["next_node"] = self.next_node.to_dict()
        return out


def _node_task(node: NodeRef | None) -> tuple[Mode, bool] | None:
    """What of the next node defines the task: the mode it requires and whether it is the goal."""
    return None if node is None else (node.mode, node.last)


_TASK_KEYS = ("progress", "evidence", "subgoal", "confidence", "dependencies")
_OPTIONAL_TASK_KEYS = ("next_node",)
_NODE_KEYS = ("index", "dx", "dy", "dyaw", "mode", "last")


def _subgoal(name: str, value: Any) -> Subgoal:
    try:
        return Subgoal(value)
    except ValueError:
        vocab = [s.value for s in Subgoal]
        raise MalformedTaskState(name, value, f"must be one of {vocab}") from None


def _node(raw: Any) -> NodeRef | None:
    """The ``next_node`` of an untrusted mapping: null → None; a mapping with exactly the
    node's six fields → NodeRef; anything else raises `MalformedTaskState` naming the field."""
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise MalformedTaskState("next_node", raw, "must be an object or null")
    extra = sorted(str(k) for k in raw if k not in _NODE_KEYS)
    if extra:
        raise MalformedTaskState(f"next_node.{extra[0]}", raw[extra[0]], "unknown field")
    missing = [k for k in _NODE_KEYS if k not in raw]
    if missing:
        raise MalformedTaskState(f"next_node.{missing[0]}", None, "missing field")
    if isinstance(raw["index"], float):  # JSON 3.0 is not an index
        raise MalformedTaskState("next_node.index", raw["index"], "must be an integer >= 0")
    return NodeRef(index=raw["index"], dx=raw["dx"], dy=raw["dy"], dyaw=raw["dyaw"],
                   mode=raw["mode"], last=raw["last"])


def parse_task_state(raw: Any) -> TaskState | MalformedTaskState:
    """Parse an untrusted mapping (a reasoner's output) into a TaskState, or say why not.

    Returns the error instead of raising so the runtime can keep the last valid state and
    record the refusal without a try/except around every reasoner call. ``next_node`` may be
    absent (an image-goal answer, a record written before route memory) or null: None.
    """
    if isinstance(raw, TaskState):
        return raw
    if not isinstance(raw, Mapping):
        return MalformedTaskState("task_state", type(raw).__name__, "must be a mapping")
    extra = sorted(str(k) for k in raw if k not in _TASK_KEYS + _OPTIONAL_TASK_KEYS)
    if extra:
        return MalformedTaskState(extra[0], raw[extra[0]], "unknown field")
    missing = [k for k in _TASK_KEYS if k not in raw]
    if missing:
        return MalformedTaskState(missing[0], None, "missing field")
    try:
        deps_raw = raw["dependencies"]
        if isinstance(deps_raw, str | bytes) or not isinstance(deps_raw, list | tuple):
            return MalformedTaskState("dependencies", deps_raw, "must be a list of subgoals")
        deps = tuple(_subgoal("dependencies", d) for d in deps_raw)
        return TaskState(
            progress=raw["progress"],
            evidence=raw["evidence"],
            subgoal=_subgoal("subgoal", raw["subgoal"]),
            confidence=raw["confidence"],
            dependencies=deps,
            next_node=_node(raw.get("next_node")),
        )
    except MalformedTaskState as err:
        return err
    except InvalidValue as err:
        return MalformedTaskState(err.field, err.value, err.reason)


# ---------------------------------------------------------------- prediction


@dataclass(frozen=True, kw_only=True, eq=False)
class Prediction:
    """One joint world–action rollout of H steps (eq:world-action), validated.

    Step j (0-based) pairs the action â_{t+j} and its mode m̂_{t+j} with the successor latent
    ẑ_{t+j+1}. A step whose mode differs from the robot's current mode is a transition
    proposal and ends the prefix. ``stamp``, ``assumed_mode`` and ``assumed_task`` record the
    context it was computed from, so a buffered prediction can be checked before reuse.
    """

    latent: F32  # (H, D)
    action: F64  # (H, 3) drive (vx, vy, wz)
    posture: F64  # (H,) body-height targets (m)
    mode: tuple[Mode, ...]  # (H,)
    action_entropy: F64  # (H,)
    disagreement: F64  # (H,)
    extra: Mapping[str, F64] = field(default_factory=dict)  # name -> (H,) cue
    stamp: float
    assumed_mode: Mode
    assumed_task: TaskState
    prediction_id: int = -1

    def __post_init__(self) -> None:
        latent = frozen_array("latent", self.latent, np.float32, 2)
        h = latent.shape[0]
        if h != HORIZON or latent.shape[1] < 1:
            raise ShapeError("latent", latent.shape, f"must be ({HORIZON}, D) with D >= 1")
        action = frozen_array("action", self.action, np.float64, 2)
        if action.shape != (h, 3):
            raise ShapeError("action", action.shape, f"must be ({h}, 3)")
        object.__setattr__(self, "latent", latent)
        object.__setattr__(self, "action", action)
        for name in ("posture", "action_entropy", "disagreement"):
            object.__setattr__(self, name, _cue(name, getattr(self, name), h))
        if bool((self.posture <= 0).any()):
            raise InvalidValue("posture", "non-positive height", "heights are positive metres")
        if bool((self.action_entropy < 0).any()) or bool((self.disagreement < 0).any()):
            raise InvalidValue("action_entropy/disagreement", "negative", "must be >= 0")
        if not isinstance(self.mode, tuple) or len(self.mode) != h:
            raise ShapeError("mode", _len(self.mode), f"must be a tuple of {h} modes")
        object.__setattr__(self, "mode", tuple(_mode("mode", m) for m in self.mode))
        if not isinstance(self.extra, Mapping):
            raise InvalidValue("extra", type(self.extra).__name__, "must be a mapping")
        extra = {str(k): _cue(f"extra.{k}", v, h) for k, v in self.extra.items()}
        object.__setattr__(self, "extra", extra)
        object.__setattr__(self, "stamp", _number("stamp", self.stamp))
        object.__setattr__(self, "assumed_mode", _mode("assumed_mode", self.assumed_mode))
        if not isinstance(self.assumed_task, TaskState):
            raise InvalidValue("assumed_task", self.assumed_task, "must be a TaskState")

    @property
    def horizon(self) -> int:
        return int(self.action.shape[0])


def _cue(name: str, value: Any, h: int) -> F64:
    arr = frozen_array(name, value, np.float64, 1)
    if arr.shape != (h,):
        raise ShapeError(name, arr.shape, f"must be ({h},)")
    return arr


def _len(value: Any) -> Any:
    try:
        return len(value)
    except TypeError:
        return type(value).__name__


# ---------------------------------------------------------------- command


Drive = tuple[float, float, float]
ZERO_DRIVE: Drive = (0.0, 0.0, 0.0)


@dataclass(frozen=True, kw_only=True)
class Command:
    """One published command: drive, posture target, mode event or stop; stamped, with TTL.

    ``offset`` is j, the step of the prefix it came from (0 for commands without a prefix),
    ``prediction_id`` the rollout it came from (-1 for none), ``command_id`` a runtime-unique
    id. Re-publishing a held command keeps its id and refreshes ``stamp``.
    """

    kind: CommandKind
    drive: Drive = ZERO_DRIVE
    posture: float | None = None
    mode: Mode | None = None
    stamp: float
    ttl: float = DEFAULT_ROBOT.command_ttl
    offset: int = 0
    prediction_id: int = -1
    command_id: int = -1

    def __post_init__(self) -> None:
        if not isinstance(self.kind, CommandKind):
            raise InvalidValue("kind", self.kind, "must be a CommandKind")
        if not (isinstance(self.drive, tuple) and len(self.drive) == 3):
            raise ShapeError("drive", self.drive, "must be a (vx, vy, wz) tuple")
        drive = (
            _number("drive.vx", self.drive[0]),
            _number("drive.vy", self.drive[1]),
            _number("drive.wz", self.drive[2]),
        )
        object.__setattr__(self, "drive", drive)
        if self.kind is not CommandKind.DRIVE and drive != ZERO_DRIVE:
            raise InvalidValue("drive", drive, f"a {self.kind} command carries zero drive")
        if (self.kind is CommandKind.POSTURE) != (self.posture is not None):
            raise InvalidValue("posture", self.posture, "set exactly for posture commands")
        if self.posture is not None and not _number("posture", self.posture) > 0:
            raise InvalidValue("posture", self.posture, "must be a positive height")
        if (self.kind is CommandKind.MODE) != (self.mode is not None):
            raise InvalidValue("mode", self.mode, "set exactly for mode commands")
        if self.mode is not None:
            object.__setattr__(self, "mode", _mode("mode", self.mode))
        object.__setattr__(self, "stamp", _number("stamp", self.stamp))
        if not _number("ttl", self.ttl) > 0:
            raise InvalidValue("ttl", self.ttl, "must be positive")
        if self.offset < 0:
            raise InvalidValue("offset", self.offset, "must be >= 0")

    def refreshed(self, stamp: float) -> Command:
        """The same command re-published at ``stamp`` (TTL refresh); skips re-validation."""
        new = object.__new__(Command)
        new.__dict__.update(self.__dict__)
        object.__setattr__(new, "stamp", float(stamp))
        return new

    def expired(self, now: float) -> bool:
        """True when the command was not refreshed within its TTL."""
        return now - self.stamp > self.ttl + 1e-9

    @property
    def moving(self) -> bool:
        return self.kind is CommandKind.DRIVE and self.drive != ZERO_DRIVE
