"""Execution records (eq:audit-record) and the versioned JSONL audit log.

One record per dispatched command: the observation it was decided on (stamps and a compact
summary, not the images), ẑ, â, the executed a, r̂_j, R_t(j), authorization α, the five gate
outcomes γ by name, the veto code v and stamps. Rejected commands, refused rollouts and
refused task states get their own records with ``rejected=True``: no successor state can be
attributed to them. Each line carries the format version; the writer appends and flushes
per record so a crashed run keeps everything it logged.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

from wavego import _json
from wavego.errors import AuditFileError
from wavego.executor.gate import FACTORS, GateOutcome
from wavego.types import CommandKind, Observation, VetoCode

AUDIT_VERSION = 1


@dataclass(frozen=True)
class ObsSummary:
    """o_{t+j} in a record: stamps and the few numbers a reader needs."""

    t: float
    rgbd_stamp: float
    lidar_stamp: float
    proprio_stamp: float
    min_range: float
    measured: tuple[float, float, float]
    mode: str
    transition_active: bool
    body_height: float

    @staticmethod
    def of(obs: Observation) -> ObsSummary:
        p = obs.proprio
        return ObsSummary(obs.t, obs.rgbd_stamp, obs.lidar_stamp, p.stamp,
                          float(obs.lidar.min()), (p.vx, p.vy, p.wz), p.mode.value,
                          p.transition_active, p.body_height)


@dataclass(frozen=True)
class ExecutionRecord:
    """ℰ_{t,j} of eq:audit-record plus veto code, ids and stamps."""

    seq: int
    t: float  # publication (or refusal) time
    rejected: bool
    kind: CommandKind
    command_id: int
    prediction_id: int
    offset: int  # j − 1: the step of the rollout (0-based)
    obs: ObsSummary
    z_hat: tuple[float, ...] | None  # ẑ_{t+j}
    a_hat: tuple[float, float, float] | None  # â_{t+j−1}
    a_exec: tuple[float, float, float]  # what was published (zero unless a drive command)
    posture: float | None
    mode_target: str | None
    r_hat: float | None  # r̂_{t+j}
    prefix_risk: float | None  # R_t(j)
    k_selected: int  # K_t of the prefix (0 when none)
    selector: str
    authorized: bool  # α_{t,j−1}
    gate: GateOutcome  # γ_{t,j−1}
    veto: VetoCode  # v_{t,j−1}
    note: str = ""
    task_subgoal: str = ""
    extra: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> str:
        # shallow: only the two nested records need asdict (a deep copy of every field
        # cost ~5 % of an evaluation episode); json writes tuples as lists either way
        body = {name: getattr(self, name) for name in self.__dataclass_fields__}
        body["obs"] = asdict(self.obs)
        body["gate"] = asdict(self.gate)
        body["version"] = AUDIT_VERSION
        body["kind"] = self.kind.value
        body["veto"] = self.veto.value
        return json.dumps(body, separators=(",", ":"), allow_nan=False, default=_jsonable)


def _jsonable(value: Any) -> Any:
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


class AuditSink(Protocol):
    """Where the runtime writes its records."""

    def write(self, record: ExecutionRecord) -> None: ...


class MemoryAudit:
    """An in-memory sink (tests, benchmarks, callers that post-process records)."""

    def __init__(self) -> None:
        self.records: list[ExecutionRecord] = []

    def write(self, record: ExecutionRecord) -> None:
        self.records.append(record)


class JsonlAudit:
    """Appends one JSON line per record and flushes it at once."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[str] = self.path.open("a", encoding="utf-8")
        self.count = 0

    def write(self, record: ExecutionRecord) -> None:
        self._fh.write(record.to_json() + "\n")
        self._fh.flush()
        self.count += 1

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> JsonlAudit:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------- reader


def _get(row: dict[str, Any], name: str, types: type | tuple[type, ...], where: tuple[str, int],
         nullable: bool = False) -> Any:
    if name not in row:
        raise AuditFileError(where[0], where[1], name, "missing")
    value = row[name]
    if value is None and nullable:
        return None
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        raise AuditFileError(where[0], where[1], name, f"bool where {types} expected")
    if not isinstance(value, types):
        raise AuditFileError(where[0], where[1], name, f"{value!r} is not {types}")
    return value


def _floats(row: dict[str, Any], name: str, n: int | None, where: tuple[str, int],
            nullable: bool = False) -> tuple[float, ...] | None:
    value = _get(row, name, list, where, nullable)
    if value is None:
        return None
    if (n is not None and len(value) != n) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        for v in value
    ):
        raise AuditFileError(where[0], where[1], name, f"must be {n or 'a list of'} floats")
    return tuple(float(v) for v in value)


def _record(row: dict[str, Any], where: tuple[str, int]) -> ExecutionRecord:
    version = _get(row, "version", int, where)
    if version != AUDIT_VERSION:
        raise AuditFileError(where[0], where[1], "version", f"{version} != {AUDIT_VERSION}")
    num = (int, float)
    o = _get(row, "obs", dict, where)
    obs = ObsSummary(
        float(_get(o, "t", num, where)), float(_get(o, "rgbd_stamp", num, where)),
        float(_get(o, "lidar_stamp", num, where)), float(_get(o, "proprio_stamp", num, where)),
        float(_get(o, "min_range", num, where)),
        _floats(o, "measured", 3, where),  # type: ignore[arg-type]
        _get(o, "mode", str, where), _get(o, "transition_active", bool, where),
        float(_get(o, "body_height", num, where)),
    )
    g = _get(row, "gate", dict, where)
    gate = GateOutcome(**{name: _get(g, name, bool, where) for name in FACTORS})
    try:
        kind = CommandKind(_get(row, "kind", str, where))
        veto = VetoCode(_get(row, "veto", str, where))
    except ValueError as err:
        raise AuditFileError(where[0], where[1], "kind/veto", str(err)) from None
    r_hat = _get(row, "r_hat", num, where, nullable=True)
    risk = _get(row, "prefix_risk", num, where, nullable=True)
    posture = _get(row, "posture", num, where, nullable=True)
    return ExecutionRecord(
        seq=_get(row, "seq", int, where), t=float(_get(row, "t", num, where)),
        rejected=_get(row, "rejected", bool, where), kind=kind,
        command_id=_get(row, "command_id", int, where),
        prediction_id=_get(row, "prediction_id", int, where),
        offset=_get(row, "offset", int, where), obs=obs,
        z_hat=_floats(row, "z_hat", None, where, nullable=True),
        a_hat=_floats(row, "a_hat", 3, where, nullable=True),  # type: ignore[arg-type]
        a_exec=_floats(row, "a_exec", 3, where),  # type: ignore[arg-type]
        posture=None if posture is None else float(posture),
        mode_target=_get(row, "mode_target", str, where, nullable=True),
        r_hat=None if r_hat is None else float(r_hat),
        prefix_risk=None if risk is None else float(risk),
        k_selected=_get(row, "k_selected", int, where), selector=_get(row, "selector", str, where),
        authorized=_get(row, "authorized", bool, where), gate=gate, veto=veto,
        note=_get(row, "note", str, where), task_subgoal=_get(row, "task_subgoal", str, where),
        extra=_extra(row, where),
    )


def _extra(row: dict[str, Any], where: tuple[str, int]) -> dict[str, float]:
    raw = _get(row, "extra", dict, where)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in raw.values()):
        raise AuditFileError(where[0], where[1], "extra", "values must be finite numbers")
    return {str(k): float(v) for k, v in raw.items()}


def read_audit(path: str | Path) -> list[ExecutionRecord]:
    """All records of an audit log; raises `AuditFileError` naming line and field."""
    out = []
    name = str(path)
    with Path(path).open("rb") as fh:
        for number, raw in enumerate(fh, start=1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as err:
                raise AuditFileError(name, number, "<line>", f"not UTF-8: {err.reason}") from None
            if not line.strip():
                continue
            try:
                row = _json.loads(line)
            except _json.JsonError as err:  # malformed, nested too deeply, a huge integer
                raise AuditFileError(name, number, "<line>", f"not JSON: {err}") from None
            if not isinstance(row, dict):
                raise AuditFileError(name, number, "<line>", "must be a JSON object")
            out.append(_record(row, (name, number)))
    return out
