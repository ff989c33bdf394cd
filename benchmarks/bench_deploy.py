"""Tick timing of the wall-clock runtime at 50 Hz with the predictor and reasoner running.

    python benchmarks/bench_deploy.py [--seconds 20] [--plant sim|ros2] [--rt-priority 50]

``sim``: the id-0000 world in this process, ticked once per period (the world's own tick
runs inside the controller tick, so this is pessimistic). ``ros2``: `wavego sim serve` in a
second process on a free loopback port, the deploy side here (the real wire). Prints the
tick period p50 / p99, |period - 20 ms| p99, overruns, and the observation-to-command
latency p95: from the capture stamp of the newest sensor reading in the tick's observation
to the command's publication (ros2), or the tick's own duration (sim: no transport).
The tick thread runs under SCHED_FIFO at ``--rt-priority`` as `wavego deploy` runs it (0:
the normal policy, for comparison); the line says which it got. Goal (issue 18): jitter
p99 <= 2 ms, printed with met / not met. Prints; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wavego.assembly import RunConfig
from wavego.deploy.run import DEFAULT_RT_PRIORITY, deploy_episode
from wavego.deploy.zenoh_link import ZenohLink
from wavego.sim.episodes import make_suite

GOAL_JITTER_MS = 2.0  # |period - 20 ms| p99


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--plant", default="sim", choices=("sim", "ros2"))
    p.add_argument("--rt-priority", type=int, default=DEFAULT_RT_PRIORITY,
                   help="SCHED_FIFO priority of the tick thread (0: normal scheduling)")
    args = p.parse_args()
    sys.setswitchinterval(0.0005)
    episode = make_suite("id", 1, 0)[0]
    out = Path(tempfile.mkdtemp(prefix="bench_deploy_"))
    serve = None
    link = ZenohLink(f"tcp/127.0.0.1:{_port()}")
    if args.plant == "ros2":
        exe = Path(sys.executable).with_name("wavego")
        serve = subprocess.Popen([str(exe), "sim", "serve", "--endpoint", link.endpoint,
                                  "--max-s", str(args.seconds + 20)],
                                 env={**os.environ, "OMP_NUM_THREADS": "1"},
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
    try:
        r = deploy_episode(episode, RunConfig(), args.plant, out, link=link,
                           wait_s=15.0, max_s=args.seconds,
                           rt_priority=args.rt_priority or None)
    finally:
        if serve is not None:
            serve.send_signal(signal.SIGTERM)
            serve.wait(timeout=20)
    load = os.getloadavg()
    rt = r.realtime
    policy = (f"SCHED_FIFO {rt['requested']}" if rt["granted"] else
              f"normal ({rt['reason']})")
    print(f"plant={args.plant} ticks={r.ticks} load(1 min)={load[0]:.1f} on "
          f"{os.cpu_count()} cores; tick thread: {policy}")
    verdict = "met" if r.jitter_p99_ms <= GOAL_JITTER_MS else "not met"
    print(f"tick period p50 {r.period_p50_ms:.2f} ms  p99 {r.period_p99_ms:.2f} ms  "
          f"|period-20ms| p99 {r.jitter_p99_ms:.2f} ms (goal <= {GOAL_JITTER_MS:g} ms: "
          f"{verdict})  overruns {r.overruns} (skipped {r.skipped_ticks})")
    o2c = "n/a (no transport)" if r.obs_to_command_p95_ms is None else (
        f"{r.obs_to_command_p95_ms:.2f} ms")
    pred = r.predictor_latency_p50_ms
    print(f"tick duration p99 {r.tick_p99_ms:.2f} ms; obs-to-command p95 {o2c}; "
          f"predictor p50 {pred:.2f} ms; "
          f"predictor calls {r.runtime['predictor_calls']}, reasoner calls "
          f"{r.runtime['reasoner_calls']}, late rollouts {r.late_predictions}")


if __name__ == "__main__":
    main()
