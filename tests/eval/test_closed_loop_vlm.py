"""`wavego run --reasoner vlm`: the closed loop with the task state from a served VLM, over
real HTTP on loopback (a local server plays the model and always answers "explore")."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

from wavego.assembly import RunConfig
from wavego.eval.closed_loop import run_episode
from wavego.reasoner import initial_task_state
from wavego.reasoner.vlm import VLMConfig
from wavego.sim.episodes import make_suite

MAX_REQUESTS = 2000  # bounded: the server refuses beyond this


@pytest.fixture
def vlm_url() -> Iterator[tuple[str, list[int]]]:
    state = initial_task_state(None).to_dict()
    content = json.dumps(state)
    body = json.dumps({"id": "c", "object": "chat.completion", "model": "fake",
                       "choices": [{"index": 0, "finish_reason": "stop",
                                    "message": {"role": "assistant", "content": content}}],
                       "usage": {"prompt_tokens": 10, "completion_tokens": 5,
                                 "total_tokens": 15}}).encode()
    count = [0]

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            pass

        def do_POST(self) -> None:
            self.rfile.read(int(self.headers.get("Content-Length", "0")))
            count[0] += 1
            ok = count[0] <= MAX_REQUESTS
            payload = body if ok else b'{"error":{"message":"cap"}}'
            self.send_response(200 if ok else 503)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(payload)))
            self.end_headers()
            self.wfile.write(payload)

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, args=(0.02,), daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/v1", count
    server.shutdown()
    server.server_close()
    thread.join(timeout=2.0)


def test_closed_loop_with_a_served_reasoner(vlm_url: tuple[str, list[int]],
                                            tmp_path: Path) -> None:
    url, count = vlm_url
    episode = next(e for e in make_suite("id", 6, 0) if e.terminal_mode is None)
    config = RunConfig(reasoner_backend="vlm", vlm=VLMConfig(base_url=url, model="fake"))
    r = run_episode(episode, config, tmp_path)
    assert count[0] > 10  # the runtime asked the model on task-evidence change
    assert r.runtime["reasoner_calls"] == count[0]
    # the model never says the goal is reached, so done is never declared: no success
    assert not r.done_declared and not r.metrics["success"]
    assert r.config["reasoner_backend"] == "vlm"
    assert (tmp_path / "result.json").exists()
