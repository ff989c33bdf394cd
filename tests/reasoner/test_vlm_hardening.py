"""Issue 17, the VLM adapter: a hard deadline over the whole exchange (response headers
included), bounded JSON before parsing, the key scrubbed before messages are cut, and a
warning when a key would travel in clear text.

Servers bind 127.0.0.1 on an ephemeral port, answer a bounded number of connections, wait
at most a few seconds and are always shut down.
"""

from __future__ import annotations

import json
import socket
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from wavego.cli import reasoner as cli
from wavego.executor import ReasonerContext
from wavego.reasoner import _secret, initial_task_state
from wavego.reasoner._secret import InsecureKeyWarning, scrub_text
from wavego.reasoner.vlm import FailureKind, VLMConfig, VLMFailure, VLMReasoner

KEY = "sk-AUDIT-SECRET-0123456789abcdef"
MAX_WAIT_S = 3.0  # no server thread blocks longer than this


class RawServer:
    """Accepts connections on loopback; ``reply(conn, request, stop)`` writes whatever bytes
    it likes (``stop`` is set at shutdown: every wait must use it)."""

    def __init__(self, reply: Callable[[socket.socket, bytes, threading.Event], None]) -> None:
        self.requests: list[bytes] = []
        self.stop = threading.Event()
        self._reply = reply
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.listen(8)
        self._sock.settimeout(0.05)
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self._sock.getsockname()[1]}/v1"

    def _serve(self) -> None:
        for _ in range(16):  # a bounded number of connections
            conn = None
            while not self.stop.is_set():
                try:
                    conn, _ = self._sock.accept()
                    break
                except TimeoutError:
                    continue
            if conn is None:
                return
            with conn:
                conn.settimeout(MAX_WAIT_S)
                try:
                    request = _read_request(conn)
                    self.requests.append(request)
                    self._reply(conn, request, self.stop)
                except OSError:  # the client gave up: fine
                    pass

    def close(self) -> None:
        self.stop.set()
        self._thread.join(timeout=MAX_WAIT_S + 1)
        self._sock.close()


def _read_request(conn: socket.socket) -> bytes:
    data = b""
    while b"\r\n\r\n" not in data:
        piece = conn.recv(65536)
        if not piece:
            return data
        data += piece
    head, _, body = data.partition(b"\r\n\r\n")
    length = 0
    for line in head.split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            length = int(line.split(b":")[1])
    while len(body) < length:
        piece = conn.recv(65536)
        if not piece:
            break
        body += piece
    return head + b"\r\n\r\n" + body


def _http(status: int, body: bytes) -> bytes:
    return (f"HTTP/1.1 {status} X\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n").encode() + body


def send(status: int, body: bytes) -> Callable[[socket.socket, bytes, threading.Event], None]:
    def reply(conn: socket.socket, request: bytes, stop: threading.Event) -> None:
        conn.sendall(_http(status, body))
    return reply


def slow_headers(every_s: float) -> Callable[[socket.socket, bytes, threading.Event], None]:
    """The status line and headers one byte per ``every_s`` seconds (for at most
    `MAX_WAIT_S`), then a valid body."""
    def reply(conn: socket.socket, request: bytes, stop: threading.Event) -> None:
        data = _http(200, completion(json.dumps(initial_task_state(None).to_dict())))
        t_end = time.monotonic() + MAX_WAIT_S
        for i in range(len(data)):
            conn.sendall(data[i : i + 1])
            if stop.wait(every_s) or time.monotonic() > t_end:
                return
    return reply


def completion(content: str, **message: Any) -> bytes:
    return json.dumps({"choices": [{"index": 0, "finish_reason": "stop",
                                    "message": {"role": "assistant", "content": content,
                                                **message}}]}).encode()


@pytest.fixture
def serve() -> Iterator[Callable[..., RawServer]]:
    servers: list[RawServer] = []

    def start(reply: Callable[[socket.socket, bytes, threading.Event], None]) -> RawServer:
        servers.append(RawServer(reply))
        return servers[-1]

    yield start
    for srv in servers:
        srv.close()


def context() -> ReasonerContext:
    return cli.synthetic_context()


def vlm(base_url: str, **kw: Any) -> VLMReasoner:
    key = kw.pop("api_key", None)
    cfg: dict[str, Any] = {"base_url": base_url, "model": "m", "timeout_s": 0.5,
                           "deadline_s": 0.8, "retries": 0, "backoff_s": 0.01}
    cfg.update(kw)
    return VLMReasoner(VLMConfig(**cfg), api_key=key)


# ---------------------------------------------------------------- the deadline


def test_slow_headers_cannot_stretch_the_check_past_its_deadline(
        serve: Any, capsys: pytest.CaptureFixture[str]) -> None:
    """`reasoner check --timeout T --deadline D` against a server that sends its headers one
    byte per 0.1 s gives up after T, not after the ~20 s the headers would take."""
    srv = serve(slow_headers(0.1))
    t0 = time.monotonic()
    rc = cli.main(["--base-url", srv.base_url, "--model", "m", "--timeout", "0.5",
                   "--deadline", "0.8"])
    elapsed = time.monotonic() - t0
    assert rc == 1 and "FAIL (timeout)" in capsys.readouterr().out
    assert elapsed < 1.2, f"took {elapsed:.2f} s"


def test_the_deadline_bounds_every_retry_of_slow_headers(serve: Any) -> None:
    srv = serve(slow_headers(0.05))
    reasoner = vlm(srv.base_url, timeout_s=0.3, deadline_s=0.7, retries=5)
    t0 = time.monotonic()
    with pytest.raises(VLMFailure) as info:
        reasoner.update(context())
    elapsed = time.monotonic() - t0
    assert info.value.kind is FailureKind.TIMEOUT
    assert elapsed < 1.0, f"took {elapsed:.2f} s"


def test_the_model_listing_is_bounded_too(serve: Any,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    srv = serve(slow_headers(0.05))
    t0 = time.monotonic()
    assert cli.main(["--base-url", srv.base_url, "--timeout", "0.4", "--deadline", "0.6"]) == 1
    assert time.monotonic() - t0 < 1.0
    assert "cannot list models" in capsys.readouterr().err


# ---------------------------------------------------------------- bounded JSON


@pytest.mark.parametrize(("status", "body", "kind"), [
    (200, b"[" * 100_000, FailureKind.MALFORMED),  # the envelope
    (200, completion("[" * 100_000), FailureKind.MALFORMED),  # the answer inside it
    (200, b'{"usage": ' + b"1" * 5001 + b"}", FailureKind.MALFORMED),
    (500, b'{"error": ' + b"[" * 100_000 + b"}", FailureKind.HTTP),  # an error body
])
def test_hostile_json_is_a_typed_failure(serve: Any, status: int, body: bytes,
                                         kind: FailureKind) -> None:
    srv = serve(send(status, body))
    with pytest.raises(VLMFailure) as info:
        vlm(srv.base_url).update(context())
    assert info.value.kind is kind


def test_a_body_over_the_size_limit_is_refused_before_parsing(serve: Any) -> None:
    srv = serve(send(200, b"[" * 5000))
    with pytest.raises(VLMFailure) as info:
        vlm(srv.base_url, max_response_bytes=4096).update(context())
    assert info.value.kind is FailureKind.TOO_LARGE


# ---------------------------------------------------------------- the key


def _echo_cut(limit: int) -> bytes:
    """A message whose cut at ``limit`` characters lands in the middle of the key."""
    pad = "x" * (limit - len("Bearer sk-AUDIT-SECR"))
    return (pad + "Bearer " + KEY + " was refused").encode()


@pytest.mark.parametrize("reply", [
    # error.message cut at 160 characters
    lambda: send(401, json.dumps({"error": {"message": _echo_cut(160).decode()}}).encode()),
    lambda: send(401, _echo_cut(120)),  # a body that is not JSON, cut at 120
    lambda: send(200, _echo_cut(120)),  # the same with status 200
    lambda: send(200, completion("{}", refusal=_echo_cut(60).decode())),  # a refusal
    lambda: send(200, json.dumps({"choices": [{"message": _echo_cut(70).decode()}]}).encode()),
])
def test_an_echoed_key_is_scrubbed_before_it_is_cut(serve: Any, reply: Any) -> None:
    srv = serve(reply())
    with pytest.raises(VLMFailure) as info:
        vlm(srv.base_url, api_key=KEY).update(context())
    err = info.value
    for text in (str(err), repr(err), repr(err.value), repr(err.args), err.reason):
        assert "sk-AUDIT" not in text, text
    assert "<secre" in repr(err.value) + str(err)  # the mark (perhaps itself cut)


def test_scrub_text_removes_the_key_its_prefixes_and_bearer_tokens() -> None:
    assert scrub_text(f"a {KEY} b", KEY) == "a <secret> b"
    assert scrub_text("cut: sk-AUDIT-SECR", KEY) == "cut: <secret>"
    assert scrub_text("Bearer whatever-token x", None) == "Bearer <secret> x"
    assert scrub_text("sk-AUD", KEY) == "sk-AUD"  # shorter than 8 characters: not the key


@pytest.fixture
def fresh_warnings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_secret, "_WARNED", set())


def test_a_key_over_plain_http_to_another_host_warns_once(fresh_warnings: None) -> None:
    cfg = VLMConfig(base_url="http://10.11.12.13:8000/v1")
    with pytest.warns(InsecureKeyWarning, match="plain http:// to 10.11.12.13:8000"):
        VLMReasoner(cfg, api_key=KEY)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        VLMReasoner(cfg, api_key=KEY)  # once per endpoint
        for url in ("http://127.0.0.1:8000/v1", "http://localhost:8000/v1",
                    "http://[::1]:8000/v1", "https://10.11.12.13/v1"):
            VLMReasoner(VLMConfig(base_url=url), api_key=KEY)
        VLMReasoner(VLMConfig(base_url="http://10.11.12.14/v1"))  # no key: nothing to leak
    with pytest.warns(InsecureKeyWarning):
        VLMReasoner(VLMConfig(base_url="http://10.11.12.14/v1"), api_key=KEY)
