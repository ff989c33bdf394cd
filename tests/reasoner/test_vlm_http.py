"""The VLM reasoner over real HTTP on loopback: a threaded http.server plays the model.

Every case checks the resulting task state, the record that says why, and that a Runtime
driven on the point-robot test device keeps running. Servers bind 127.0.0.1 on an ephemeral
port, cap the requests they answer and are always shut down.
"""

from __future__ import annotations

import base64
import importlib.util
import io
import json
import logging
import socket
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from wavego.cli import reasoner as cli
from wavego.executor import (
    FixedK,
    JsonlAudit,
    MemoryAudit,
    ReasonerContext,
    Runtime,
    RuntimeConfig,
    TimingConfig,
    drive_plant,
)
from wavego.reasoner import initial_task_state, task_chain
from wavego.reasoner.vlm import FailureKind, VLMConfig, VLMFailure, VLMReasoner
from wavego.types import Subgoal, TaskState, VetoCode


def _pointbot() -> ModuleType:
    if "pointbot" in sys.modules:
        return sys.modules["pointbot"]
    path = Path(__file__).resolve().parents[1] / "executor" / "pointbot.py"
    spec = importlib.util.spec_from_file_location("pointbot", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["pointbot"] = module
    spec.loader.exec_module(module)
    return module


pb = _pointbot()
CHAIN = task_chain(None)
EXPLORE = initial_task_state(None)
APPROACH = TaskState(0.34, 1.2, Subgoal.APPROACH, 0.7, CHAIN)
MAX_REQUESTS = 40


# ---------------------------------------------------------------- the fake VLM server


@dataclass
class Answer:
    status: int = 200
    body: bytes = b""
    delay: float = 0.0  # seconds before answering (cut short at shutdown)
    truncate_to: int | None = None  # send only this many body bytes, claim the full length
    drip: float = 0.0  # seconds between 16-byte pieces of the body (a dribbling server)


def completion(content: str | None, *, finish: str | None = "stop", refusal: str | None = None,
               tokens: int | None = 120) -> Answer:
    body: dict[str, Any] = {
        "id": "cmpl-1", "object": "chat.completion", "model": "fake-vl",
        "choices": [{"index": 0, "finish_reason": finish,
                     "message": {"role": "assistant", "content": content, "refusal": refusal}}],
    }
    if tokens is not None:
        body["usage"] = {"prompt_tokens": tokens - 20, "completion_tokens": 20,
                         "total_tokens": tokens}
    return Answer(body=json.dumps(body).encode())


def state_json(state: TaskState, **override: Any) -> str:
    doc = state.to_dict()
    doc.update(override)
    return json.dumps(doc)


VALID = completion(state_json(APPROACH))


@dataclass
class FakeVLM:
    answer: Callable[[int], Answer]
    requests: list[dict[str, Any]] = field(default_factory=list)
    headers: list[dict[str, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.release = threading.Event()
        self.lock = threading.Lock()
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:  # quiet
                pass

            def do_GET(self) -> None:
                body = json.dumps({"object": "list", "data": [{"id": "fake-vl"}]}).encode()
                self._send(Answer(body=body))

            def do_POST(self) -> None:
                raw = self.rfile.read(int(self.headers.get("Content-Length", "0")))
                with fake.lock:
                    index = len(fake.requests)
                    fake.requests.append(json.loads(raw))
                    fake.headers.append(dict(self.headers))
                if index >= MAX_REQUESTS:
                    self._send(Answer(status=503, body=b'{"error":{"message":"cap"}}'))
                    return
                ans = fake.answer(index)
                if ans.delay:
                    fake.release.wait(ans.delay)
                self._send(ans)

            def _send(self, ans: Answer) -> None:
                self.send_response(ans.status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(ans.body)))
                self.end_headers()
                cut = ans.body if ans.truncate_to is None else ans.body[: ans.truncate_to]
                step = 16 if ans.drip else max(len(cut), 1)
                try:
                    for i in range(0, len(cut), step):
                        self.wfile.write(cut[i : i + step])
                        self.wfile.flush()
                        if ans.drip and fake.release.wait(ans.drip):
                            break
                except OSError:  # the client gave up (deadline): nothing to answer
                    pass
                self.close_connection = True

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, args=(0.02,),
                                       daemon=True)
        self.thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}/v1"

    def close(self) -> None:
        self.release.set()
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=2.0)


@pytest.fixture
def serve() -> Iterator[Callable[[Callable[[int], Answer]], FakeVLM]]:
    servers: list[FakeVLM] = []

    def start(answer: Callable[[int], Answer]) -> FakeVLM:
        srv = FakeVLM(answer)
        servers.append(srv)
        return srv

    yield start
    for srv in servers:
        srv.close()


def closed_port_url() -> str:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()  # nothing listens here now: connecting is refused
    return f"http://127.0.0.1:{port}/v1"


def config(base_url: str, **kw: Any) -> VLMConfig:
    base: dict[str, Any] = {"base_url": base_url, "model": "fake-vl", "timeout_s": 1.0,
                            "deadline_s": 2.0, "retries": 0, "backoff_s": 0.01}
    base.update(kw)
    return VLMConfig(**base)


def context(previous: TaskState = EXPLORE, t: float = 0.0) -> ReasonerContext:
    obs = pb.PointBot().observe()
    if t:
        obs = type(obs)(t=t, rgb=obs.rgb, depth=obs.depth, rgbd_stamp=t, lidar=obs.lidar,
                        lidar_stamp=0.0, lidar_max_range=obs.lidar_max_range,
                        proprio=obs.proprio)
    return ReasonerContext(obs, pb.goal_image(), "find the red door", previous, None)


def drive(reasoner: VLMReasoner, ticks: int = 30, audit: Any = None,
          **timing: Any) -> tuple[Runtime, Any]:
    bot = pb.PointBot()
    rt = Runtime(predictor=pb.ConstPredictor((0.3, 0.0, 0.0)), risk=pb.ZeroRisk(),
                 selector=FixedK(16), goal_image=pb.goal_image(), task_state=EXPLORE,
                 reasoner=reasoner, config=RuntimeConfig(timing=TimingConfig(**timing)),
                 audit=audit if audit is not None else MemoryAudit())
    drive_plant(rt, bot, ticks)
    return rt, bot


def refusals(rt: Runtime) -> list[Any]:
    return [r for r in rt.audit.records  # type: ignore[attr-defined]
            if r.veto is VetoCode.TASKSTATE_MALFORMED]


def assert_kept_running(rt: Runtime, bot: Any, ticks: int = 30) -> None:
    assert rt.counters.ticks == ticks
    assert sum(c is not None for _, c in bot.published) == ticks  # a command every tick
    assert bot.x > 0.02  # it drove: a reasoner failure does not stop motion by itself


# ---------------------------------------------------------------- valid answers


def test_valid_answer_is_adopted_with_its_measured_latency(serve: Any) -> None:
    srv = serve(lambda i: VALID)
    vlm = VLMReasoner(config(srv.base_url))
    rt, bot = drive(vlm)
    assert rt.task_state == APPROACH and not rt.suspended
    assert not refusals(rt) and rt.counters.taskstate_malformed == 0
    assert_kept_running(rt, bot)
    calls = vlm.calls
    assert calls and all(c.outcome == "ok" and c.attempts == 1 for c in calls)
    assert all(0.0 < c.latency < 1.0 for c in calls)
    assert vlm.tokens_spent == 120 * len(calls) == 120 * len(srv.requests)
    # one request per evidence change, not one per tick
    assert len(srv.requests) < rt.counters.ticks / 3


def test_request_carries_images_context_and_schema(serve: Any) -> None:
    srv = serve(lambda i: VALID)
    VLMReasoner(config(srv.base_url, max_tokens=99)).update(context())
    req = srv.requests[0]
    assert req["model"] == "fake-vl" and req["max_tokens"] == 99 and req["stream"] is False
    fmt = req["response_format"]
    assert fmt["type"] == "json_schema"
    assert fmt["json_schema"]["schema"]["properties"]["subgoal"]["enum"] == [
        s.value for s in Subgoal]
    parts = req["messages"][1]["content"]
    urls = [p["image_url"]["url"] for p in parts if p["type"] == "image_url"]
    assert len(urls) == 2  # goal and current view
    for url in urls:
        assert url.startswith("data:image/png;base64,")
        assert base64.b64decode(url.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    facts = json.loads(parts[0]["text"].removeprefix("Facts: "))
    assert facts["previous_task_state"] == EXPLORE.to_dict()
    assert facts["language"] == "find the red door"
    assert facts["capabilities"]["modes"] == ["wheel", "walk", "crouch"]
    assert facts["capabilities"]["nominal_body_height_m"]["crouch"] == pytest.approx(0.18)
    assert facts["task_chain"] == [s.value for s in CHAIN]


def test_measured_latency_is_applied_in_simulated_time(serve: Any) -> None:
    srv = serve(lambda i: Answer(body=VALID.body, delay=0.08))
    vlm = VLMReasoner(config(srv.base_url))
    bot = pb.PointBot()
    rt = Runtime(predictor=pb.ConstPredictor(), risk=pb.ZeroRisk(), selector=FixedK(16),
                 goal_image=pb.goal_image(), task_state=EXPLORE, reasoner=vlm)
    obs = bot.tick(None)
    adopted_at = None
    for _ in range(40):
        cmd = rt.tick(obs)
        if adopted_at is None and rt.task_state == APPROACH:
            adopted_at = obs.t
        obs = bot.tick(cmd)
    first = vlm.calls[0]
    assert first.latency >= 0.08
    assert adopted_at is not None
    # available one measured latency after the request, on the next controller tick
    assert first.t + first.latency - 1e-9 <= adopted_at <= first.t + first.latency + 0.02 + 1e-9


def test_fixed_latency_when_measured_latency_is_off(serve: Any) -> None:
    srv = serve(lambda i: VALID)
    vlm = VLMReasoner(config(srv.base_url))
    bot = pb.PointBot()
    rt = Runtime(predictor=pb.ConstPredictor(), risk=pb.ZeroRisk(), selector=FixedK(16),
                 goal_image=pb.goal_image(), task_state=EXPLORE, reasoner=vlm,
                 config=RuntimeConfig(timing=TimingConfig(measured_reasoner_latency=False)))
    obs = bot.tick(None)
    adopted_at = None
    for _ in range(30):
        cmd = rt.tick(obs)
        if adopted_at is None and rt.task_state == APPROACH:
            adopted_at = obs.t
        obs = bot.tick(cmd)
    assert adopted_at is not None
    assert adopted_at - vlm.calls[0].t == pytest.approx(0.3, abs=0.021)


def test_earlier_frames_are_sent_when_asked(serve: Any) -> None:
    srv = serve(lambda i: completion(state_json(EXPLORE)))
    vlm = VLMReasoner(config(srv.base_url, frames=3))
    for t in (0.1, 0.2, 0.3):
        vlm.update(context(t=t))
    counts = [sum(p["type"] == "image_url" for p in r["messages"][1]["content"])
              for r in srv.requests]
    assert counts == [2, 3, 4]  # goal + current, then up to frames - 1 earlier views


def test_retry_after_503_recovers(serve: Any) -> None:
    srv = serve(lambda i: Answer(status=503, body=b"busy") if i == 0 else VALID)
    vlm = VLMReasoner(config(srv.base_url, retries=2))
    assert vlm.update(context()) == APPROACH
    assert vlm.calls[-1].attempts == 2 and len(srv.requests) == 2


# ---------------------------------------------------------------- the failure matrix

FAST = 0.15  # deadline of the slow case (s)

CASES: dict[str, tuple[Answer, dict[str, Any], FailureKind, str]] = {
    # name: (answer after the first valid one, config overrides, kind, field named)
    "malformed_json": (completion('{"progress": 0.5, "evidence": '), {}, FailureKind.MALFORMED,
                       "message.content"),
    "not_json_body": (Answer(body=b"<html>oops</html>"), {}, FailureKind.MALFORMED, "response"),
    "wrong_types": (completion(state_json(APPROACH, progress="0.5")), {}, FailureKind.SCHEMA,
                    "progress"),
    "bool_for_number": (completion(state_json(APPROACH, evidence=True)), {},
                        FailureKind.SCHEMA, "evidence"),
    "out_of_range": (completion(state_json(APPROACH, confidence=1.5)), {}, FailureKind.SCHEMA,
                     "confidence"),
    "unknown_subgoal": (completion(state_json(APPROACH, subgoal="fly")), {},
                        FailureKind.SCHEMA, "subgoal"),
    "missing_field": (completion(json.dumps({"progress": 0.3, "subgoal": "approach"})), {},
                      FailureKind.SCHEMA, "evidence"),
    "truncated_answer": (completion('{"progress": 0.34, "evidence": 1.2, "subg',
                                    finish="length"), {}, FailureKind.TRUNCATED,
                         "finish_reason"),
    "truncated_body": (Answer(body=VALID.body, truncate_to=40), {}, FailureKind.TRUNCATED,
                       "base_url"),
    "refused": (completion(None, refusal="I cannot help with that."), {},
                FailureKind.REFUSED, "message.refusal"),
    "jump_back": (completion(state_json(EXPLORE)), {"allow_goal_lost": False},
                  FailureKind.DEPENDENCY, "subgoal"),
    "skip_ahead": (completion(state_json(APPROACH, subgoal="done")), {},
                   FailureKind.DEPENDENCY, "subgoal"),
    "rewritten_chain": (completion(state_json(APPROACH, dependencies=["approach", "done"])), {},
                        FailureKind.DEPENDENCY, "dependencies"),
    "slow_past_deadline": (Answer(body=VALID.body, delay=2.0),
                           {"deadline_s": FAST, "timeout_s": 1.0}, FailureKind.TIMEOUT,
                           "deadline_s"),
    "dribbling_body": (Answer(body=VALID.body, drip=0.05), {"timeout_s": 0.2},
                       FailureKind.TIMEOUT, "timeout_s"),
    "http_500": (Answer(status=500, body=b'{"error": {"message": "engine died"}}'),
                 {"retries": 2}, FailureKind.HTTP, "http_status"),
    "http_400": (Answer(status=400, body=b'{"error": {"message": "bad response_format"}}'),
                 {"retries": 2}, FailureKind.HTTP, "http_status"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_failure_keeps_last_state_records_why_and_runtime_runs(serve: Any, name: str) -> None:
    bad, overrides, kind, field_name = CASES[name]
    srv = serve(lambda i: VALID if i == 0 else bad)
    # the reasoner alone: the first answer is valid, the second is refused with its reason
    vlm = VLMReasoner(config(srv.base_url, **overrides))
    assert vlm.update(context()) == APPROACH
    with pytest.raises(VLMFailure) as info:
        vlm.update(context(APPROACH))
    err = info.value
    assert err.kind is kind and err.field == field_name
    assert f"[vlm {kind.value}" in str(err)
    assert vlm.last_latency == pytest.approx(err.latency)
    assert vlm.calls[-1].outcome == kind.value
    if name == "http_500":
        assert err.attempts == 3 and len(srv.requests) == 1 + 3  # bounded retries
    if name == "http_400":
        assert err.attempts == 1 and "bad response_format" in str(err)  # not retried
    if name == "slow_past_deadline":
        assert FAST <= err.latency < FAST + 0.5
    if name == "dribbling_body":
        assert 0.2 <= err.latency < 0.5  # the whole exchange is bounded, not each read
    # the runtime: the valid state is kept, progression suspended, a record per refusal
    srv2 = serve(lambda i: VALID if i == 0 else bad)
    vlm2 = VLMReasoner(config(srv2.base_url, **overrides))
    rt, bot = drive(vlm2)
    assert rt.task_state == APPROACH
    assert rt.suspended
    recs = refusals(rt)
    assert recs and all(r.rejected for r in recs)
    assert all(f"[vlm {kind.value}" in r.note for r in recs)
    assert rt.counters.taskstate_malformed == len(recs)
    assert_kept_running(rt, bot)
    assert len(srv2.requests) <= MAX_REQUESTS


def test_connection_refused(serve: Any) -> None:
    url = closed_port_url()
    slept: list[float] = []
    vlm = VLMReasoner(config(url, retries=2, backoff_s=0.01), sleep=slept.append)
    with pytest.raises(VLMFailure) as info:
        vlm.update(context())
    err = info.value
    assert err.kind is FailureKind.CONNECTION and err.field == "base_url"
    assert err.attempts == 3 and slept == [0.01, 0.02]
    rt, bot = drive(VLMReasoner(config(url, retries=1)))
    assert rt.task_state == EXPLORE and rt.suspended
    recs = refusals(rt)
    assert recs and all("[vlm connection, 2 attempt(s)" in r.note for r in recs)
    assert_kept_running(rt, bot)


def test_valid_answer_past_the_deadline_is_late(serve: Any) -> None:
    srv = serve(lambda i: VALID)
    reads = [0]

    def clock() -> float:  # start, before the request; then 5 s later, once it has arrived
        reads[0] += 1
        return 0.0 if reads[0] <= 2 else 5.0

    vlm = VLMReasoner(config(srv.base_url, deadline_s=1.0), clock=clock)
    with pytest.raises(VLMFailure) as info:
        vlm.update(context())
    assert info.value.kind is FailureKind.LATE and info.value.field == "deadline_s"


def test_token_budget_stops_requests(serve: Any) -> None:
    srv = serve(lambda i: VALID)
    vlm = VLMReasoner(config(srv.base_url, max_tokens=100, episode_token_budget=300))
    vlm.update(context())  # 120 spent
    vlm.update(context(APPROACH))  # 240 spent
    with pytest.raises(VLMFailure) as info:
        vlm.update(context(APPROACH))
    assert info.value.kind is FailureKind.BUDGET and len(srv.requests) == 2
    vlm.reset()
    assert vlm.update(context()) == APPROACH and len(srv.requests) == 3


# ---------------------------------------------------------------- the API key


def test_api_key_never_leaks(serve: Any, monkeypatch: pytest.MonkeyPatch,
                             caplog: pytest.LogCaptureFixture, tmp_path: Path) -> None:
    key = "sk-TEST-0123456789-secret"
    monkeypatch.setenv("MY_VLM_KEY", key)

    def answer(i: int) -> Answer:  # a hostile server that echoes the header back
        if i % 3 == 0:
            return VALID
        echo = srv.headers[i].get("Authorization", "")
        if i % 3 == 1:
            msg = json.dumps({"error": {"message": f"bad key {echo}"}}).encode()
            return Answer(status=401, body=msg)
        return completion(f"not json {echo}")

    srv = serve(answer)
    caplog.set_level(logging.DEBUG)
    cfg = config(srv.base_url, api_key_env="MY_VLM_KEY")
    vlm = VLMReasoner.from_env(cfg)
    texts = [repr(vlm), str(vlm), repr(cfg)]
    for _ in range(6):
        try:
            vlm.update(context(EXPLORE))
        except VLMFailure as err:
            texts += [str(err), repr(err), repr(err.value), repr(err.args)]
            assert err.__context__ is None and err.__cause__ is None
    refused = VLMReasoner.from_env(config(closed_port_url(), api_key_env="MY_VLM_KEY"))
    with pytest.raises(VLMFailure) as info:
        refused.update(context())
    texts += [str(info.value), repr(refused)]
    path = tmp_path / "audit.jsonl"
    with JsonlAudit(path) as audit:
        drive(VLMReasoner.from_env(cfg), ticks=20, audit=audit)
    texts += [path.read_text(), caplog.text, repr(vlm.calls)]
    assert srv.headers[0]["Authorization"] == f"Bearer {key}"  # it was sent...
    assert any("bad key" in t for t in texts)  # ...echoed back...
    for text in texts:  # ...and never shown
        assert key not in text


def test_no_key_sends_no_authorization(serve: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("WAVEGO_VLM_API_KEY", raising=False)
    srv = serve(lambda i: VALID)
    vlm = VLMReasoner.from_env(config(srv.base_url))
    vlm.update(context())
    assert "Authorization" not in srv.headers[0]
    assert "api_key=unset" in repr(vlm)


# ---------------------------------------------------------------- the CLI


def test_cli_check_reports_in_schema(serve: Any, capsys: pytest.CaptureFixture[str]) -> None:
    srv = serve(lambda i: completion(state_json(EXPLORE)))
    assert cli.main(["--base-url", srv.base_url]) == 0  # model from GET /models
    out = capsys.readouterr().out
    assert "model: fake-vl" in out and "OK: fake-vl answered in schema in" in out
    assert srv.requests[0]["model"] == "fake-vl"


def test_cli_check_reports_out_of_schema(serve: Any, capsys: pytest.CaptureFixture[str]) -> None:
    srv = serve(lambda i: completion(state_json(EXPLORE, progress=7)))
    assert cli.main(["--base-url", srv.base_url, "--model", "fake-vl"]) == 1
    assert "FAIL (schema)" in capsys.readouterr().out
    assert cli.main(["--base-url", closed_port_url(), "--model", "m"]) == 1
    assert "FAIL (connection)" in capsys.readouterr().out
    assert cli.main(["--base-url", "ftp://x"]) == 2


def test_cli_is_a_wavego_verb(serve: Any, capsys: pytest.CaptureFixture[str]) -> None:
    from wavego.cli.main import main

    srv = serve(lambda i: completion(state_json(EXPLORE)))
    assert main(["reasoner", "check", "--base-url", srv.base_url, "--model", "fake-vl"]) == 0
    assert "answered in schema" in capsys.readouterr().out


def test_png_decodes_with_pillow() -> None:
    image = pytest.importorskip("PIL.Image")
    from wavego.reasoner._png import encode_png

    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (7, 11, 3), dtype=np.uint8)
    decoded = np.asarray(image.open(io.BytesIO(encode_png(img))).convert("RGB"))
    assert np.array_equal(decoded, img)


# ---------------------------------------------------------------- route setting


class _Route:
    """A scripted route source (the route setting)."""

    def __init__(self) -> None:
        from wavego.robot_spec import Mode
        from wavego.route.tracker import RouteFix
        self.fix = RouteFix(index=4, dx=0.4321, dy=-0.0567, dyaw=0.1234, mode=Mode.WALK,
                            last=False, progress=0.3756, distance=0.436)

    def locate(self, observation: Any = None) -> Any:
        return self.fix


def test_route_request_carries_the_node_and_the_tracker_node_is_adopted(serve: Any) -> None:
    route = _Route()
    node = route.fix.node_ref()
    echo = {**node.to_dict(), "dx": 0.432, "dy": -0.057, "dyaw": 0.123}  # rounded copy
    srv = serve(lambda i: completion(state_json(EXPLORE, progress=0.38, next_node=echo)))
    state = VLMReasoner(config(srv.base_url), route=route).update(context())
    assert state.next_node == node  # the tracker's exact values, not the rounded echo
    assert state.progress == 0.38 and state.subgoal is Subgoal.EXPLORE
    req = srv.requests[0]
    schema = req["response_format"]["json_schema"]["schema"]
    assert "next_node" in schema["required"] and "next_node" in schema["properties"]
    facts = json.loads(req["messages"][1]["content"][0]["text"].removeprefix("Facts: "))
    assert facts["route"]["next_node"] == {**echo, "dyaw": 0.123}
    assert facts["route"]["progress"] == 0.376
    system = req["messages"][0]["content"]
    assert '"next_node": the route\'s next node' in system and "Route memory" in system


@pytest.mark.parametrize("answer", [None, "other"])
def test_route_answer_naming_another_node_is_refused(serve: Any, answer: Any) -> None:
    route = _Route()
    node = None if answer is None else {**route.fix.node_ref().to_dict(), "index": 5}
    srv = serve(lambda i: completion(state_json(EXPLORE, next_node=node)))
    with pytest.raises(VLMFailure) as info:
        VLMReasoner(config(srv.base_url), route=route).update(context())
    assert info.value.kind is FailureKind.DEPENDENCY and info.value.field == "next_node.index"


def test_image_goal_request_has_no_route_and_todays_schema(serve: Any) -> None:
    srv = serve(lambda i: VALID)
    VLMReasoner(config(srv.base_url)).update(context())
    req = srv.requests[0]
    schema = req["response_format"]["json_schema"]["schema"]
    assert "next_node" not in schema["properties"] and "next_node" not in schema["required"]
    facts = json.loads(req["messages"][1]["content"][0]["text"].removeprefix("Facts: "))
    assert "route" not in facts
    assert "Route memory" not in req["messages"][0]["content"]
