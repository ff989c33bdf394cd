"""A `Reasoner` over a served vision-language model (OpenAI-compatible chat completions).

vLLM, SGLang and Ollama serve models such as Qwen3-VL behind ``POST {base_url}/chat/completions``.
`VLMReasoner` sends the goal image, the current view (PNG data URLs), optional language, the
previous task state and the robot's capabilities, asks for c_t in a fixed JSON Schema
(``response_format`` json_schema where the server supports it) and validates every answer
(`wavego.reasoner._schema`: envelope, schema, progression along the task chain).

Fail-safe: any answer that is malformed, partial, truncated, refused, late (past
``deadline_s``), failed (connection, timeout, HTTP error after bounded retries) or over the
episode's token budget is raised as a `VLMFailure`, a `MalformedTaskState`. The runtime's
`TaskTracker` then keeps the last validated state, suspends task progression and writes a
rejected ``taskstate_malformed`` audit record whose note says why, with the attempts and the
measured latency. Nothing invalid reaches the predictor.

Route setting (``route=``, a `wavego.route.tracker.LiveRoute`): each update localises on the
route memory first; the request then carries the tracker's next node and route progress, the
schema asks for ``next_node`` too, and an answer that does not name the tracker's node is a
dependency failure (the tracker's exact node replaces the model's copy).

Latency: every call's wall-clock latency is measured (`last_latency`, `calls`); in simulation
the runtime applies it in simulated time (`TimingConfig.measured_reasoner_latency`).

The API key is read from the environment variable named by ``api_key_env`` (`from_env`), is
sent only in the ``Authorization`` header and never appears in logs, exceptions, reprs or
records: whatever a server echoes is scrubbed before it is cut to length
(`wavego.reasoner._secret`). A key bound for a plain ``http://`` host that is not loopback
raises an `InsecureKeyWarning` once per endpoint. Retries back off exponentially and
deterministically (jitter only from a passed-in generator).
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from wavego import _json
from wavego.errors import ConfigError, MalformedTaskState
from wavego.executor.protocols import ReasonerContext
from wavego.reasoner import _http
from wavego.reasoner._prompt import messages
from wavego.reasoner._schema import (
    AnswerError,
    adopt_next_node,
    check_progression,
    parse_answer,
    read_completion,
    response_format,
    usage_tokens,
)
from wavego.reasoner._secret import InsecureKeyWarning as InsecureKeyWarning
from wavego.reasoner._secret import Secret, scrub, scrub_text, warn_if_plaintext
from wavego.reasoner.builtin import task_chain
from wavego.robot_spec import DEFAULT_ROBOT, RobotSpec
from wavego.route.tracker import RouteFix, RouteSource
from wavego.types import U8, TaskState

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())  # a library: the application decides where logs go

DEFAULT_KEY_ENV = "WAVEGO_VLM_API_KEY"
RESPONSE_FORMATS = ("json_schema", "json_object", "none")
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class VLMConfig:
    """Where the model is served and how hard to try. Times in seconds."""

    base_url: str = "http://127.0.0.1:8000/v1"
    model: str = "Qwen/Qwen3-VL-8B-Instruct"
    timeout_s: float = 10.0  # per attempt: connect and every socket read
    deadline_s: float = 20.0  # per update, retries and backoff included; later is "late"
    retries: int = 2  # further attempts after a retryable failure (connection, timeout, 5xx)
    backoff_s: float = 0.25  # first retry delay; doubles each retry
    max_backoff_s: float = 2.0
    max_tokens: int = 256  # completion tokens per request
    episode_token_budget: int | None = 200_000  # total tokens per episode (None: unbounded)
    api_key_env: str = DEFAULT_KEY_ENV  # NAME of the variable holding the key
    response_format: str = "json_schema"  # json_schema | json_object | none
    temperature: float = 0.0
    seed: int | None = 0  # sampling seed sent to the server (None: not sent)
    frames: int = 1  # views sent: the current one plus frames - 1 earlier ones
    image_min_side: int = 56  # small frames are enlarged by whole factors up to this
    image_max_side: int = 448  # large frames are strided down below this
    max_advance: int = 1  # subgoal steps along the chain one answer may take
    allow_goal_lost: bool = True  # approach -> explore is not a jump back
    max_response_bytes: int = 1 << 20
    max_call_log: int = 10_000  # CallRecords kept (oldest dropped)

    def __post_init__(self) -> None:
        _http.Endpoint.parse(self.base_url)
        if not isinstance(self.model, str) or not self.model.strip():
            raise ConfigError("model", self.model, "must be a non-empty model name")
        for name in ("timeout_s", "deadline_s", "backoff_s", "max_backoff_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value <= 0:
                raise ConfigError(name, value, "must be a finite positive number of seconds")
        if not (isinstance(self.temperature, int | float) and 0 <= self.temperature <= 2):
            raise ConfigError("temperature", self.temperature, "must lie in [0, 2]")
        _check_int("retries", self.retries, 0, 10)
        _check_int("max_tokens", self.max_tokens, 1, 1 << 20)
        _check_int("frames", self.frames, 1, 8)
        _check_int("image_min_side", self.image_min_side, 1, 4096)
        _check_int("image_max_side", self.image_max_side, self.image_min_side, 4096)
        _check_int("max_advance", self.max_advance, 1, 8)
        _check_int("max_response_bytes", self.max_response_bytes, 1024, 1 << 30)
        _check_int("max_call_log", self.max_call_log, 1, 10_000_000)
        if self.episode_token_budget is not None:
            _check_int("episode_token_budget", self.episode_token_budget, self.max_tokens,
                       1 << 40)
        if self.seed is not None:
            _check_int("seed", self.seed, 0, 2**63 - 1)
        if not isinstance(self.api_key_env, str) or not _ENV_NAME.match(self.api_key_env):
            raise ConfigError("api_key_env", self.api_key_env, "must be an environment name")
        if self.response_format not in RESPONSE_FORMATS:
            raise ConfigError("response_format", self.response_format,
                              f"must be one of {list(RESPONSE_FORMATS)}")

    @property
    def endpoint(self) -> _http.Endpoint:
        return _http.Endpoint.parse(self.base_url)


def _check_int(name: str, value: object, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(name, value, f"must be an integer in [{lo}, {hi}]")


class FailureKind(StrEnum):
    """Why an update produced no task state."""

    CONNECTION = "connection"  # refused, unreachable, closed without answering
    TIMEOUT = "timeout"  # no answer within timeout_s / deadline_s
    LATE = "late"  # an answer arrived, after deadline_s
    HTTP = "http"  # a non-200 status (after retries where retryable)
    TRUNCATED = "truncated"  # body cut short, or finish_reason "length"
    TOO_LARGE = "too_large"  # body over max_response_bytes
    PROTOCOL = "protocol"  # not an HTTP response
    REFUSED = "refused"  # message.refusal or finish_reason "content_filter"
    MALFORMED = "malformed"  # not JSON, or not a chat-completion envelope
    SCHEMA = "schema"  # JSON, but not c_t (types, ranges, vocabulary)
    DEPENDENCY = "dependency"  # c_t, but inconsistent with the previous state
    BUDGET = "budget"  # the episode's token budget is spent


class VLMFailure(MalformedTaskState):
    """An update that must not be adopted: field, value, reason, kind, attempts, latency."""

    def __init__(self, kind: FailureKind, field: str, value: Any, reason: str, *,
                 attempts: int, latency: float) -> None:
        self.kind = kind
        self.attempts = attempts
        self.latency = latency
        super().__init__(field, value,
                         f"{reason} [vlm {kind.value}, {attempts} attempt(s), {latency:.3f} s]")


class _Problem(Exception):
    def __init__(self, kind: FailureKind, field: str, value: Any, reason: str) -> None:
        self.kind, self.field, self.value, self.reason = kind, field, value, reason
        super().__init__(reason)


@dataclass(frozen=True)
class CallRecord:
    """One update: when (simulated t of its observation), how long (wall clock), outcome."""

    t: float
    latency: float
    attempts: int
    outcome: str  # "ok" or a FailureKind value
    tokens: int  # tokens charged to the episode budget by this update
    subgoal: str = ""  # the adopted subgoal when ok
    note: str = ""  # the failure message when not ok


class VLMReasoner:
    """Implements the `Reasoner` protocol over an OpenAI-compatible chat endpoint."""

    def __init__(self, config: VLMConfig | None = None, *, api_key: str | None = None,
                 robot: RobotSpec = DEFAULT_ROBOT, rng: np.random.Generator | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 route: RouteSource | None = None) -> None:
        self.config = config or VLMConfig()
        self.route = route
        self._endpoint = self.config.endpoint
        self._key = Secret(api_key) if api_key else None
        if self._key is not None:
            ep = self._endpoint
            warn_if_plaintext(ep.scheme, ep.host, ep.port)
        self._robot = robot
        self._rng = rng
        self._clock = clock
        self._sleep = sleep
        self._calls: deque[CallRecord] = deque(maxlen=self.config.max_call_log)
        self._frames: deque[tuple[float, U8]] = deque(maxlen=max(self.config.frames - 1, 1))
        self._attempts = 0
        self._failing = False
        self.tokens_spent = 0
        self.last_latency: float | None = None

    @classmethod
    def from_env(cls, config: VLMConfig | None = None, *,
                 environ: Mapping[str, str] | None = None, **kwargs: Any) -> VLMReasoner:
        """A reasoner whose key comes from ``environ[config.api_key_env]`` (os.environ by
        default); no key (unset or empty) sends no Authorization header."""
        cfg = config or VLMConfig()
        env = os.environ if environ is None else environ
        key = env.get(cfg.api_key_env) or None
        if key is None:
            log.debug("no API key in $%s: sending no Authorization header", cfg.api_key_env)
        return cls(cfg, api_key=key, **kwargs)

    def __repr__(self) -> str:
        key = "set" if self._key is not None else "unset"
        return (f"VLMReasoner(base_url={_http.redact_url(self.config.base_url)!r}, "
                f"model={self.config.model!r}, api_key={key})")

    # ------------------------------------------------------------ public

    @property
    def calls(self) -> tuple[CallRecord, ...]:
        return tuple(self._calls)

    def reset(self) -> None:
        """Start a new episode: the token budget, frame history and call log are cleared."""
        self.tokens_spent = 0
        self.last_latency = None
        self._failing = False
        self._calls.clear()
        self._frames.clear()

    def served_models(self) -> list[str]:
        """The model ids the server lists at ``GET {base_url}/models``; raises `VLMFailure`."""
        start = self._clock()
        self._attempts = 1
        try:
            names = self._models()
        except _Problem as p:
            failure = self._failure(p, self._clock() - start)
        else:
            return names
        raise failure  # outside the handler: no __context__ holding unscrubbed text

    def update(self, context: ReasonerContext) -> TaskState:
        """c_t for ``context``; raises `VLMFailure` for anything that must not be adopted."""
        start = self._clock()
        self._attempts = 0
        charged = [0]
        try:
            state = self._run(context, start, charged)
        except _Problem as p:
            latency = self._clock() - start
            failure = self._failure(p, latency)
            self._finish(context, latency, p.kind.value, charged[0], note=str(failure))
            # warn when the server starts failing; repeats go to info (the audit has each)
            (log.info if self._failing else log.warning)("vlm update refused: %s", failure)
            self._failing = True
        else:
            latency = self._clock() - start
            self._finish(context, latency, "ok", charged[0], subgoal=state.subgoal.value)
            self._failing = False
            log.debug("vlm update ok in %.3f s (%d attempt(s), %d tokens): %s", latency,
                      self._attempts, charged[0], state.subgoal.value)
            return state
        raise failure  # outside the handler: no __context__ holding unscrubbed text

    def _failure(self, p: _Problem, latency: float) -> VLMFailure:
        return VLMFailure(p.kind, p.field, self._scrub(p.value), self._scrub(p.reason),
                          attempts=self._attempts, latency=latency)

    # ------------------------------------------------------------ one update

    def _run(self, ctx: ReasonerContext, start: float, charged: list[int]) -> TaskState:
        cfg = self.config
        budget = cfg.episode_token_budget
        if budget is not None and self.tokens_spent + cfg.max_tokens > budget:
            raise _Problem(FailureKind.BUDGET, "episode_token_budget", budget,
                           f"{self.tokens_spent} tokens spent; a request may need "
                           f"max_tokens={cfg.max_tokens} more")
        chain = ctx.previous.dependencies or task_chain(ctx.terminal_mode)
        fix = self.route.locate(ctx.observation) if self.route is not None else None
        reply = self._exchange(self._body(ctx, chain, fix), start)
        try:
            doc = reply.json()
        except ValueError as err:
            raise _Problem(FailureKind.MALFORMED, "response", self._head(reply.body),
                           f"body is not JSON ({err})") from None
        charged[0] = self._charge(doc)
        try:
            state = parse_answer(read_completion(doc).content)
            check_progression(ctx.previous, state, chain, max_advance=cfg.max_advance,
                              allow_goal_lost=cfg.allow_goal_lost)
            if fix is not None:
                state = adopt_next_node(state, fix.node_ref())
        except AnswerError as err:
            raise _Problem(FailureKind(err.kind), err.field, err.value, err.reason) from None
        elapsed = self._clock() - start
        if elapsed > cfg.deadline_s:
            raise _Problem(FailureKind.LATE, "deadline_s", cfg.deadline_s,
                           f"a valid answer arrived after {elapsed:.3f} s")
        return state

    def _models(self) -> list[str]:
        cfg = self.config
        outcome = self._attempt(None, min(cfg.timeout_s, cfg.deadline_s), False, "GET", "/models")
        if not isinstance(outcome, _http.Reply):
            raise outcome[0]
        try:
            data = outcome.json().get("data")
            if not isinstance(data, list):
                raise ValueError("no 'data' list")
        except (ValueError, AttributeError) as err:
            raise _Problem(FailureKind.MALFORMED, "models", "GET /models",
                           f"not an OpenAI model list ({err})") from None
        return [str(m["id"]) for m in data if isinstance(m, dict) and "id" in m]

    def _charge(self, doc: Any) -> int:
        used = usage_tokens(doc)
        tokens = used if used is not None else self.config.max_tokens
        self.tokens_spent += tokens
        return tokens

    def _body(self, ctx: ReasonerContext, chain: tuple[Any, ...],
              fix: RouteFix | None = None) -> bytes:
        cfg = self.config
        earlier = [img for _, img in self._frames] if cfg.frames > 1 else []
        payload: dict[str, Any] = {
            "model": cfg.model,
            "messages": messages(self._robot, ctx, chain, earlier,
                                 min_side=cfg.image_min_side, max_side=cfg.image_max_side,
                                 route=fix),
            "max_tokens": cfg.max_tokens,
            "temperature": cfg.temperature,
            "stream": False,
        }
        if cfg.seed is not None:
            payload["seed"] = cfg.seed
        fmt = response_format(cfg.response_format, route=fix is not None)
        if fmt is not None:
            payload["response_format"] = fmt
        obs = ctx.observation
        if cfg.frames > 1 and (not self._frames or self._frames[-1][0] != obs.rgbd_stamp):
            self._frames.append((obs.rgbd_stamp, obs.rgb))
        return json.dumps(payload, separators=(",", ":")).encode("utf-8")

    def _headers(self) -> dict[str, str]:
        headers = {"Content-Type": "application/json", "Accept": "application/json",
                   "Connection": "close", "User-Agent": "wavego-reasoner"}
        if self._key is not None:
            headers["Authorization"] = "Bearer " + self._key.reveal()
        return headers

    # ------------------------------------------------------------ transport and retries

    def _exchange(self, body: bytes, start: float) -> _http.Reply:
        cfg = self.config
        deadline = start + cfg.deadline_s
        while True:
            remaining = deadline - self._clock()
            if remaining <= 0:
                raise _Problem(FailureKind.TIMEOUT, "deadline_s", cfg.deadline_s,
                               "no answer within the deadline")
            self._attempts += 1
            timeout = min(cfg.timeout_s, remaining)
            outcome = self._attempt(body, timeout, timeout < cfg.timeout_s, "POST",
                                    "/chat/completions")
            if isinstance(outcome, _http.Reply):
                return outcome
            problem, retry = outcome
            if not retry or self._attempts > cfg.retries:
                raise problem
            delay = self._backoff(self._attempts)
            if self._clock() + delay >= deadline:
                raise problem
            log.debug("vlm attempt %d failed (%s); retrying in %.3f s", self._attempts,
                      problem.kind.value, delay)
            self._sleep(delay)

    def _attempt(self, body: bytes | None, timeout: float, deadline_bound: bool, method: str,
                 path: str) -> _http.Reply | tuple[_Problem, bool]:
        """The 200 reply, or the problem and whether a retry may help."""
        cfg = self.config
        try:
            reply = _http.request(self._endpoint, method, path, body, self._headers(), timeout,
                                  cfg.max_response_bytes)
        except _http.TransportError as err:
            kind = FailureKind(err.kind)
            if kind is FailureKind.TIMEOUT:
                name = "deadline_s" if deadline_bound else "timeout_s"
                value = cfg.deadline_s if deadline_bound else cfg.timeout_s
                return _Problem(kind, name, value, err.detail), err.retryable
            return _Problem(kind, "base_url", _http.redact_url(cfg.base_url), err.detail), \
                err.retryable
        if reply.status != 200:
            reason = f"server answered HTTP {reply.status}: {self._error_message(reply.body)}"
            problem = _Problem(FailureKind.HTTP, "http_status", reply.status, reason)
            return problem, reply.status in _http.RETRYABLE_STATUS
        return reply

    def _backoff(self, attempt: int) -> float:
        cfg = self.config
        delay = min(cfg.max_backoff_s, cfg.backoff_s * 2.0 ** (attempt - 1))
        if self._rng is not None:
            delay *= float(self._rng.uniform(0.5, 1.0))
        return delay

    # ------------------------------------------------------------ bookkeeping

    def _finish(self, ctx: ReasonerContext, latency: float, outcome: str, tokens: int, *,
                subgoal: str = "", note: str = "") -> None:
        self.last_latency = latency
        self._calls.append(CallRecord(ctx.observation.t, latency, self._attempts, outcome,
                                      tokens, subgoal, note))

    def _scrub(self, value: Any) -> Any:
        """``value`` with the key blanked out wherever a server echoed it back (whole, or a
        prefix of it, or any bearer token; `wavego.reasoner._secret.scrub`)."""
        return scrub(value, self._reveal())

    def _reveal(self) -> str | None:
        return None if self._key is None else self._key.reveal()

    def _head(self, body: bytes, limit: int = 120) -> str:
        """The first ``limit`` characters of ``body``, scrubbed *before* they are cut."""
        return scrub_text(body.decode("utf-8", errors="replace"), self._reveal())[:limit]

    def _error_message(self, body: bytes) -> str:
        """The ``error.message`` of an OpenAI-style error body, else its first bytes (scrubbed,
        then cut)."""
        try:
            doc = _json.loads(body)
        except ValueError:
            return self._head(body) or "(empty body)"
        err = doc.get("error") if isinstance(doc, dict) else None
        msg = err.get("message") if isinstance(err, dict) else (
            err if isinstance(err, str) else None)
        if isinstance(msg, str):
            return scrub_text(msg, self._reveal())[:160]
        return self._head(body)
