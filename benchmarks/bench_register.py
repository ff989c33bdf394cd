"""Cost of route registration (`wavego.route.register`) against the ICP it replaced.

    python benchmarks/bench_register.py [--episode 0] [--cap-s 60] [--reps 3]

Runs one closed-loop episode of the ``id`` suite (the default run config with the learned
predictor, its timeout capped at ``--cap-s`` simulated seconds) and records every
``register`` call of its route tracker: the node's view points, the live scan, the estimate
and the alternatives — realistic inputs (about 260 view points, 350 scan points, 9 or 18
starts). Then it times ``register`` on all of them, pass after pass interleaved with the reference,
the algorithm as it was before the lock-step ICP (one start after the other, one
``cKDTree.query`` per ICP step; kept in tests/route/test_register_exact.py), and, where
numba is installed, with the lock-step ICP's numpy look-ups and fit in place of its compiled
ones (`wavego.route._icp_kernels`), and prints the milliseconds per call of each (process
CPU time, the best of ``--reps`` passes: on a shared machine the CPU figure is the one to
read), their ratio, and how many answers differ (0: identical). The episode's wall time and
the part of it spent in ``register`` come first.
Figures only, never asserted: they depend on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import wavego.route.tracker as tracker
from wavego.assembly import RunConfig
from wavego.eval.closed_loop import run_episode
from wavego.route import _icp_kernels
from wavego.route.register import register
from wavego.sim.episodes import make_suite

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "route" / "test_register_exact.py"

Call = tuple[Any, ...]  # node points, scan points, estimate, config, alternatives, weak


def _reference() -> ModuleType:
    spec = importlib.util.spec_from_file_location("register_reference", REFERENCE)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load the reference from {REFERENCE}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def record(episode: int, cap_s: float, predictor: str) -> tuple[list[Call], float, float]:
    """The register calls of one episode, its wall time and the seconds spent in them."""
    calls: list[Call] = []
    spent = [0.0]
    inner = tracker.register

    def recording(node, scan, estimate, config=tracker.DEFAULT_REGISTER,  # type: ignore[no-untyped-def]
                  alternatives=(), weak=None):
        # the tracker passes each view's small-object test as ``weak`` (made once per node);
        # a wrapper without it made every call a TypeError, which the runtime's fail-closed
        # reasoner path swallowed: the episode ran unregistered, 0 calls recorded
        t0 = time.perf_counter()
        out = inner(node, scan, estimate, config, alternatives, weak)
        spent[0] += time.perf_counter() - t0
        calls.append((node, scan.copy(), estimate, config, alternatives, weak))
        return out

    ep = make_suite("id", episode + 1, 0)[episode]
    ep = dataclasses.replace(ep, timeout_s=min(ep.timeout_s, cap_s))
    tracker.register = recording  # type: ignore[assignment]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            run_episode(ep, RunConfig(predictor=predictor), Path(tmp))
            wall = float(json.loads((Path(tmp) / "result.json").read_text())["wall_s"])
    finally:
        tracker.register = inner
    return calls, wall, spent[0]


def _pass(fn: Callable[..., object], calls: list[Call]) -> tuple[float, list[object]]:
    t0 = time.process_time()
    out = [fn(*c) for c in calls]
    return time.process_time() - t0, out


def _answer(r: object) -> object:
    return None if r is None else dataclasses.astuple(r)  # type: ignore[call-overload]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episode", type=int, default=0, help="index in the id suite (default 0)")
    p.add_argument("--cap-s", type=float, default=60.0, help="simulated-time cap (default 60)")
    p.add_argument("--predictor", default="learned", help="run config predictor (learned)")
    p.add_argument("--reps", type=int, default=3, help="timed passes of each (default 3)")
    args = p.parse_args()
    calls, wall, spent = record(args.episode, args.cap_s, args.predictor)
    print(f"episode id[{args.episode}] ({args.predictor}, capped at {args.cap_s:g} s): wall "
          f"{wall:.2f} s, {len(calls)} register calls, {spent:.2f} s in them "
          f"({100 * spent / wall:.0f} %)")
    if not calls:  # a route-setting episode registers every metre: none is a broken hook
        raise SystemExit("no register call recorded: the tracker's call no longer matches "
                         "this benchmark's wrapper, or the episode ran without a route")
    ref = _reference()
    shipped = _icp_kernels.KERNEL

    def with_kernel(kernel: str) -> Callable[..., object]:
        def run(*call: Any) -> object:
            _icp_kernels.KERNEL = kernel
            try:
                return register(*call)
            finally:
                _icp_kernels.KERNEL = shipped
        return run

    rows: dict[str, Callable[..., object]] = {
        # the reference makes the small-object test itself, at every call, as register did
        "reference (one start at a time)": lambda *c: ref._reference_register(*c[:5]),
        "register, numpy look-ups and fit": with_kernel("numpy")}
    if shipped == "numba":
        rows["register, compiled (shipped)"] = with_kernel("numba")
        register(*calls[0])  # compile, or load the kernel cache, before timing
    best = dict.fromkeys(rows, float("inf"))
    answers: dict[str, list[object]] = {}
    for _ in range(args.reps):
        for name, fn in rows.items():
            t, out = _pass(fn, calls)
            best[name] = min(best[name], t)
            answers[name] = out
    per = {k: 1e3 * v / len(calls) for k, v in best.items()}
    first = next(iter(rows))
    for name in rows:
        differ = sum(_answer(a) != _answer(b)
                     for a, b in zip(answers[first], answers[name], strict=True))
        note = "" if name == first else (f"  ({per[first] / per[name]:.2f}x faster; answers "
                                         f"that differ: {differ} of {len(calls)})")
        print(f"{name:<34} {per[name]:8.2f} ms/call{note}")

if __name__ == "__main__":
    main()
