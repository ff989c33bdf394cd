"""The results ledger of a run folder (``OUT/episodes.jsonl``): one validated row per line.

A row counts only once it is a `LedgerRow`: every field of `wavego.eval.metrics.episode_row`
present with its type (a bool is ``true``/``false``, a count an integer, never a bool) and
its physical range (SPL in [0, 1] and > 0 exactly when the episode succeeded, lengths and
times finite and non-negative, ...); an unknown field is refused too. `read_ledger` drops a
torn last line — bytes after the last newline, what a crash mid-write leaves — and stops at
anything else with a `LedgerFileError` naming the file, the line and the field: resuming
must never silently re-run, drop or count a wrong row.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wavego import _json
from wavego.errors import InvalidValue, LedgerFileError
from wavego.eval.metrics import ROW_VERSION
from wavego.sim.episodes import SUITES, check_episode_id

# Far beyond any episode (timeouts cap at 80 s of simulated time, l* at 15 m), yet small
# enough that sums over a whole suite stay finite.
MAX_METRES = 1e6
MAX_SECONDS = 1e7
MAX_COUNT = 10**9
MAX_VARIATION = 1e6
_K = re.compile(r"[0-9]{1,3}")  # a prefix length K as the key of k_selected
_HINT = "fix or remove the line, or start afresh with a new --out"


def _bool(name: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise InvalidValue(name, value, "must be true or false")


def _count(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_COUNT:
        raise InvalidValue(name, value, f"must be an integer in [0, {MAX_COUNT}]")


def _real(name: str, value: Any, hi: float, positive: bool = False) -> None:
    lo = "(0" if positive else "[0"
    number = isinstance(value, int | float) and not isinstance(value, bool)
    # an int is compared exactly (math.isfinite would convert it: OverflowError past 1e308)
    finite = number and not (isinstance(value, float) and not math.isfinite(value))
    if not finite or not 0 <= value <= hi or (positive and value == 0):
        raise InvalidValue(name, value, f"must be a finite number in {lo}, {hi:g}]")


def _text(name: str, value: Any) -> None:
    if not isinstance(value, str) or not value:
        raise InvalidValue(name, value, "must be a non-empty string")


@dataclass(frozen=True)
class LedgerRow:
    """One finished episode of the ledger (the fields, in order, of `episode_row`)."""

    version: int
    episode_id: str
    suite: str
    method: str
    predictor: str
    selector: str
    interruption: bool
    success: bool
    spl: float
    path_length: float
    l_star: float
    collisions: int
    completion_time: float
    timed_out: bool
    deadlock: bool
    head_strikes: int
    final_goal_distance: float
    transitions_dispatched: int
    transitions_failed: int
    transitions_rejected: int
    replans: int
    selection_rounds: int
    k_selected: tuple[tuple[str, int], ...]  # (K, prefixes run with it), in file order
    cmd_variation: float | None
    cmd_samples: int
    latencies: tuple[float, ...]
    reaction_events: int
    reaction_unanswered: int
    reaction_preempted: int  # answered at once: the cancellation came before the reading
    reaction_contact: int  # events opened in contact: collisions, not in the other three
    sim_s: float
    wall_s: float

    def __post_init__(self) -> None:
        if isinstance(self.version, bool) or self.version != ROW_VERSION:
            raise InvalidValue("version", self.version, f"this code reads row version "
                                                        f"{ROW_VERSION}")
        try:
            check_episode_id(self.episode_id)
        except InvalidValue as e:
            raise InvalidValue("episode_id", self.episode_id, e.reason) from None
        if self.suite not in SUITES:
            raise InvalidValue("suite", self.suite, f"must be one of {SUITES}")
        for name in ("method", "predictor", "selector"):
            _text(name, getattr(self, name))
        for name in ("interruption", "success", "timed_out", "deadlock"):
            _bool(name, getattr(self, name))
        for name in ("collisions", "head_strikes", "transitions_dispatched",
                     "transitions_failed", "transitions_rejected", "replans",
                     "selection_rounds", "cmd_samples", "reaction_events",
                     "reaction_unanswered", "reaction_preempted", "reaction_contact"):
            _count(name, getattr(self, name))
        _real("spl", self.spl, 1.0)
        _real("l_star", self.l_star, MAX_METRES, positive=True)
        for name in ("path_length", "final_goal_distance"):
            _real(name, getattr(self, name), MAX_METRES)
        for name in ("completion_time", "sim_s", "wall_s"):
            _real(name, getattr(self, name), MAX_SECONDS)
        if self.cmd_variation is not None:
            _real("cmd_variation", self.cmd_variation, MAX_VARIATION)
        for i, x in enumerate(self.latencies):
            _real(f"latencies[{i}]", x, MAX_SECONDS)
        for k, n in self.k_selected:
            if not isinstance(k, str) or _K.fullmatch(k) is None:
                raise InvalidValue("k_selected", k, "keys must be prefix lengths (digits)")
            _count(f"k_selected[{k}]", n)
        self._check_consistency()

    def _check_consistency(self) -> None:
        if (self.spl > 0) != self.success:
            raise InvalidValue("spl", self.spl, f"must be > 0 exactly when the episode "
                                                f"succeeded (success={self.success})")
        if self.transitions_failed > self.transitions_dispatched:
            raise InvalidValue("transitions_failed", self.transitions_failed,
                               f"exceeds transitions_dispatched {self.transitions_dispatched}")
        if self.reaction_unanswered > self.reaction_events:
            raise InvalidValue("reaction_unanswered", self.reaction_unanswered,
                               f"exceeds reaction_events {self.reaction_events}")
        answered = self.reaction_events - self.reaction_unanswered
        if len(self.latencies) != answered:
            raise InvalidValue("latencies", len(self.latencies),
                               f"need one latency per answered event ({answered})")
        if self.reaction_preempted > answered:
            raise InvalidValue("reaction_preempted", self.reaction_preempted,
                               f"exceeds the answered events ({answered})")

    @staticmethod
    def from_dict(d: Any) -> LedgerRow:
        """Decode one JSON object; InvalidValue names the first bad field."""
        if not isinstance(d, dict):
            raise InvalidValue("<line>", d, f"expected a JSON object, got {type(d).__name__}")
        names = [f.name for f in dataclasses.fields(LedgerRow)]
        for name in names:
            if name not in d:
                raise InvalidValue(name, None, "missing")
        extra = sorted(set(d) - set(names))
        if extra:
            raise InvalidValue(extra[0], d[extra[0]], "unknown field")
        k_sel, lat = d["k_selected"], d["latencies"]
        if not isinstance(k_sel, dict):
            raise InvalidValue("k_selected", k_sel, "must be an object {K: count}")
        if not isinstance(lat, list):
            raise InvalidValue("latencies", lat, "must be a list of seconds")
        cv = d["cmd_variation"]
        return LedgerRow(**{**d, "k_selected": tuple(k_sel.items()), "latencies": tuple(lat),
                            **{n: _as_float(n, d[n]) for n in _FLOATS},
                            "cmd_variation": None if cv is None else _as_float("cmd_variation",
                                                                               cv)})

    def to_dict(self) -> dict[str, Any]:
        """The row as `episode_row` made it (what `aggregate` and the summaries read)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["k_selected"] = dict(self.k_selected)
        out["latencies"] = list(self.latencies)
        return out


_FLOATS = ("spl", "path_length", "l_star", "completion_time", "final_goal_distance", "sim_s",
           "wall_s")


def _as_float(name: str, value: Any) -> float:
    """A JSON number as a float (an integer is a number too); anything else is refused."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidValue(name, value, "must be a number")
    try:
        return float(value)
    except OverflowError:
        raise InvalidValue(name, value, "must be a finite number") from None


def _decode_line(raw: bytes) -> Any:
    """The JSON value of one line; ValueError (`wavego._json.JsonError`, with the reason:
    not UTF-8, malformed, nested too deeply, an integer of too many digits) when it is not
    one acceptable JSON value."""
    return _json.loads(raw)


def read_ledger(path: str | Path) -> tuple[list[LedgerRow], int]:
    """(every row of the ledger, the byte length of its complete lines). Bytes after the last
    newline are a torn write and not a row; any other defect raises `LedgerFileError`."""
    data = Path(path).read_bytes()
    rows: list[LedgerRow] = []
    pos = 0
    line_no = 0
    while (end := data.find(b"\n", pos)) >= 0:
        line_no += 1
        try:
            value = _decode_line(data[pos:end])
        except ValueError as e:
            raise LedgerFileError(str(path), line_no, "<json>", f"{e}; {_HINT}") from None
        try:
            rows.append(LedgerRow.from_dict(value))
        except InvalidValue as e:
            raise LedgerFileError(str(path), line_no, e.field, f"{e}; {_HINT}") from None
        pos = end + 1
    return rows, pos
