"""`wavego reasoner check`: does a served vision-language model answer in the task-state schema?

    wavego reasoner check --base-url http://127.0.0.1:8000/v1 --model Qwen/Qwen3-VL-8B-Instruct

Sends one request with a synthetic goal image and view (the robot at rest, exploring) through
the same `VLMReasoner` the runtime uses, and reports whether the answer passed every check, with
the measured latency. Without ``--model`` the first model the server lists at ``/models`` is
used. The API key, if the server needs one, is read from the variable named by
``--api-key-env`` (default WAVEGO_VLM_API_KEY). ``--deadline`` bounds the whole check, the
model listing included; ``--timeout`` each attempt (both hard bounds, response headers
included). Exit status: 0 in schema, 1 not, 2 bad usage.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import numpy as np

from wavego.errors import ConfigError
from wavego.executor.protocols import ReasonerContext
from wavego.reasoner.builtin import initial_task_state
from wavego.reasoner.vlm import (
    DEFAULT_KEY_ENV,
    RESPONSE_FORMATS,
    VLMConfig,
    VLMFailure,
    VLMReasoner,
)
from wavego.robot_spec import Mode
from wavego.types import U8, Observation, Proprio


def synthetic_image(size: int = 64) -> U8:
    """A deterministic RGB test card: colour ramps plus a dark square in the middle."""
    ramp = np.linspace(0, 255, size).astype(np.uint8)
    img = np.zeros((size, size, 3), np.uint8)
    img[..., 0] = ramp[None, :]
    img[..., 1] = ramp[:, None]
    img[..., 2] = 160
    q = size // 4
    img[q : 3 * q, q : 3 * q] = 30
    return img


def synthetic_context(language: str | None = None) -> ReasonerContext:
    """A robot at rest in walk mode whose view matches the goal image."""
    img = synthetic_image()
    prop = Proprio(vx=0.0, vy=0.0, wz=0.0, body_height=0.34, roll=0.0, pitch=0.0,
                   mode=Mode.WALK, stamp=0.0)
    obs = Observation(t=0.0, rgb=img, depth=np.ones(img.shape[:2], np.float32), rgbd_stamp=0.0,
                      lidar=np.full(36, 5.0, np.float32), lidar_stamp=0.0,
                      lidar_max_range=8.0, proprio=prop)
    return ReasonerContext(obs, img, language, initial_task_state(None), None)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wavego reasoner check", description=__doc__.split("\n")[0])
    p.add_argument("--base-url", required=True, help="e.g. http://127.0.0.1:8000/v1")
    p.add_argument("--model", default=None, help="served model name (default: the first listed)")
    p.add_argument("--timeout", type=float, default=30.0, help="seconds per attempt (30)")
    p.add_argument("--deadline", type=float, default=60.0, help="seconds in all (60)")
    p.add_argument("--retries", type=int, default=0, help="retries on 5xx/connection (0)")
    p.add_argument("--max-tokens", type=int, default=256, help="completion tokens (256)")
    p.add_argument("--response-format", default="json_schema", choices=RESPONSE_FORMATS,
                   help="constrained output asked of the server (json_schema)")
    p.add_argument("--api-key-env", default=DEFAULT_KEY_ENV,
                   help=f"variable holding the API key ({DEFAULT_KEY_ENV})")
    p.add_argument("--language", default=None, help="optional language instruction")
    return p


def _config(args: argparse.Namespace, model: str, deadline: float | None = None) -> VLMConfig:
    return VLMConfig(base_url=args.base_url, model=model, timeout_s=args.timeout,
                     deadline_s=args.deadline if deadline is None else deadline,
                     retries=args.retries, max_tokens=args.max_tokens,
                     response_format=args.response_format, api_key_env=args.api_key_env,
                     episode_token_budget=None)


def _model(args: argparse.Namespace) -> str | None:
    if args.model:
        return str(args.model)
    probe = VLMReasoner.from_env(_config(args, "probe"))
    try:
        names = probe.served_models()
    except VLMFailure as err:
        print(f"FAIL: cannot list models: {err}", file=sys.stderr)
        return None
    if not names:
        print("FAIL: the server lists no models; pass --model", file=sys.stderr)
        return None
    print(f"model: {names[0]} (first of {len(names)} listed)")
    return names[0]


def check(args: argparse.Namespace) -> int:
    start = time.monotonic()
    model = _model(args)
    if model is None:
        return 1
    # --deadline is for the whole check: what listing the models took is spent
    left = args.deadline if args.model else round(args.deadline - (time.monotonic() - start), 3)
    if left <= 0:
        print(f"FAIL (timeout): listing the models used up --deadline {args.deadline} s")
        return 1
    reasoner = VLMReasoner.from_env(_config(args, model, deadline=left))
    try:
        state = reasoner.update(synthetic_context(args.language))
    except VLMFailure as err:
        print(f"FAIL ({err.kind.value}) after {err.latency:.3f} s: {err}")
        return 1
    latency = reasoner.last_latency or 0.0
    print(f"OK: {model} answered in schema in {latency:.3f} s "
          f"({reasoner.calls[-1].attempts} attempt(s), {reasoner.tokens_spent} tokens)")
    print(f"task state: {state.to_dict()}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    try:
        args = _parser().parse_args(args_list)
    except SystemExit as exit_:
        return int(exit_.code or 0)
    try:
        return check(args)
    except ConfigError as err:
        print(f"wavego reasoner check: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
