"""A misbehaving VLM server on loopback, for the reasoner faults over real HTTP.

`FaultyVLMServer` is a threaded `http.server` bound to 127.0.0.1 on an ephemeral port that
speaks the OpenAI chat-completions API. A valid answer echoes the previous task state the
request carries (always consistent with progression); a faulty one is, in turn, each way a
served model fails: HTTP 500 and 400, a body that is not JSON, a body shorter than its
Content-Length, ``finish_reason`` "length", a refusal, an answer outside the schema, a
skipped subgoal, no answer within the deadline, a connection closed without answering, a
body over the client's size limit, and bytes that are not HTTP. With ``kinds=SLOW`` (the
``vlm_slow_headers`` fault) a faulty answer is a valid one whose status line and headers come
one byte per ``byte_s`` seconds (for at most `MAX_DRIP_S`): each read sees a byte well within
the socket timeout, so only a bound on the whole exchange ends it. The real `VLMReasoner`
client (no retries, so each request is one update) is what meets them. A valid answer after
the deadline cannot be staged over a socket the client closes at the deadline, and the token
budget is not a server's doing: those two kinds are in the `reasoner_failures` fault.
"""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

SERVER_FAULTS: tuple[str, ...] = ("http_500", "http_400", "not_json", "truncated_body",
                                  "length", "refusal", "schema", "dependency", "no_answer",
                                  "closed", "too_large", "not_http")
DEADLINE_S = 0.2  # the client's deadline per update in this fault (VLMConfig.deadline_s)
TIMEOUT_S = 0.5  # per attempt (VLMConfig.timeout_s)
MAX_BYTES = 8192  # the client's max_response_bytes in this fault
SLOW: tuple[str, ...] = ("slow_headers",)
MAX_DRIP_S = 2.0  # a slow answer stops dribbling after this long (and the connection closes)
# a call that took longer than DEADLINE_S + this broke its deadline (scheduling on a loaded
# machine stays far below it; an unbounded one takes MAX_DRIP_S)
DEADLINE_SLACK_S = 0.5


def _completion(content: str | None, finish: str = "stop", refusal: str | None = None) -> bytes:
    body = {"id": "cmpl-fault", "object": "chat.completion", "model": "fault-vl",
            "choices": [{"index": 0, "finish_reason": finish,
                         "message": {"role": "assistant", "content": content,
                                     "refusal": refusal}}],
            "usage": {"prompt_tokens": 100, "completion_tokens": 20, "total_tokens": 120}}
    return json.dumps(body).encode()


def _previous(request: Any) -> dict[str, Any]:
    """The previous task state the request's facts carry."""
    text = request["messages"][1]["content"][0]["text"]
    facts = json.loads(text[len("Facts: "):])
    state: dict[str, Any] = facts["previous_task_state"]
    return state


class FaultyVLMServer:
    """Serve until `close`; ``schedule[i]`` is the answer kind of request i ("ok" or one of
    `SERVER_FAULTS`; past its end, "ok")."""

    def __init__(self, rng: np.random.Generator, rate: float, n: int = 2000,
                 kinds: tuple[str, ...] = SERVER_FAULTS, byte_s: float = 0.05) -> None:
        start = int(rng.integers(len(kinds)))
        draws = rng.random(n)
        self.byte_s = byte_s
        self.schedule: list[str] = []
        k = start
        for d in draws:
            if d < rate:
                self.schedule.append(kinds[k % len(kinds)])
                k += 1
            else:
                self.schedule.append("ok")
        self.served: list[str] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:  # quiet
                pass

            def do_POST(self) -> None:
                raw = self.rfile.read(int(self.headers.get("Content-Length", "0")))
                with server._lock:
                    i = len(server.served)
                    kind = server.schedule[i] if i < len(server.schedule) else "ok"
                    server.served.append(kind)
                server._answer(self, kind, json.loads(raw))

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, args=(0.02,),
                                        daemon=True)
        self._thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self._server.server_address[1]}/v1"

    @property
    def injections(self) -> int:
        return sum(k != "ok" for k in self.served)

    def close(self) -> None:
        self._stop.set()
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2.0)

    def __enter__(self) -> FaultyVLMServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ answers
    def _answer(self, h: BaseHTTPRequestHandler, kind: str, request: Any) -> None:
        prev = _previous(request)
        status, body, claimed = 200, _completion(json.dumps(prev)), None
        if kind == "closed":
            h.close_connection = True
            return
        if kind == "not_http":
            h.wfile.write(b"\x00\x01 this is not HTTP\r\n\r\n")
            h.close_connection = True
            return
        if kind == "slow_headers":
            self._drip(h, body)
            return
        if kind == "no_answer":
            self._stop.wait(DEADLINE_S + 1.0)
        if kind == "http_500":
            status, body = 500, b'{"error": {"message": "engine died"}}'
        elif kind == "http_400":
            status, body = 400, b'{"error": {"message": "bad request"}}'
        elif kind == "not_json":
            body = b"<html>upstream error</html>"
        elif kind == "truncated_body":
            claimed = len(body)
            body = body[: len(body) // 2]
        elif kind == "length":
            body = _completion(json.dumps(prev)[:20], finish="length")
        elif kind == "refusal":
            body = _completion(None, refusal="I cannot help with that.")
        elif kind == "schema":
            body = _completion(json.dumps({**prev, "progress": 2.0}))
        elif kind == "dependency":
            body = _completion(json.dumps({**prev, "subgoal": "done"}))
        elif kind == "too_large":
            body = _completion(json.dumps(prev) + " " * (2 * MAX_BYTES))
        try:
            h.send_response(status)
            h.send_header("Content-Type", "application/json")
            h.send_header("Content-Length", str(claimed if claimed is not None else len(body)))
            h.end_headers()
            h.wfile.write(body)
            h.wfile.flush()
        except OSError:  # the client gave up (deadline): nothing to answer
            pass
        h.close_connection = True

    def _drip(self, h: BaseHTTPRequestHandler, body: bytes) -> None:
        """A valid answer, its status line and headers one byte per ``byte_s``."""
        head = (b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: "
                + str(len(body)).encode() + b"\r\nConnection: close\r\n\r\n")
        t_end = time.monotonic() + MAX_DRIP_S
        try:
            for i in range(len(head)):
                h.wfile.write(head[i : i + 1])
                if self._stop.wait(self.byte_s) or time.monotonic() > t_end:
                    break
            else:
                h.wfile.write(body)
        except OSError:  # the client gave up at its deadline
            pass
        h.close_connection = True
