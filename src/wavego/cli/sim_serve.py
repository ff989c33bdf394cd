"""Serve one episode's MuJoCo world in real time as a stand-in robot on the wire.

    wavego sim serve --plant ros2 --suite id --episode 0 --out runs/serve-id-0
    wavego sim serve --plant unitree --suite id --episode 0     # Unitree SDK2 over CycloneDDS

ROS 2 topics over Zenoh (rmw_zenoh wire format, docs/deploy.md), listening on
``--endpoint`` (default tcp/127.0.0.1:7447, loopback; multicast scouting off). It obeys
``/cmd_vel`` with the controller's own TTL watchdog, scores the episode when told ``done``
(or at its timeout) and writes ``OUT/served.json`` (ground-truth metrics, its counters).
With ``--plant unitree`` it speaks the Go2-W's sport service and state over CycloneDDS on
``--iface`` (default lo: loopback only, multicast off, 127.0.0.1 the only peer).
"""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

from wavego.cli._common import add_episode_args, load_episodes
from wavego.deploy.ros2_node import Ros2Topics
from wavego.deploy.serve import serve_ros2
from wavego.deploy.zenoh_link import DEFAULT_ENDPOINT, ZenohLink
from wavego.eval.closed_loop import write_json_atomic


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego sim serve", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_episode_args(p, n_default=1)
    p.add_argument("--episode", type=int, default=0, help="index in the suite")
    p.add_argument("--plant", default="ros2", choices=("ros2", "unitree"),
                   help="protocol to speak: ROS 2 over Zenoh, or Unitree SDK2 over CycloneDDS")
    p.add_argument("--iface", default="lo",
                   help="unitree: network interface for CycloneDDS (default lo, loopback)")
    p.add_argument("--dds-domain", type=int, default=0, help="unitree: DDS domain id")
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="zenoh endpoint to listen on")
    p.add_argument("--domain", type=int, default=0, help="ROS domain id")
    p.add_argument("--stamped-cmd", action="store_true", help="cmd_vel is TwistStamped")
    p.add_argument("--max-s", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--out", type=Path, default=None, help="folder for served.json")
    args = p.parse_args(list(argv))
    episode = load_episodes(args, args.episode)[0]
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    if args.plant == "unitree":
        from wavego.deploy.dds_link import DdsLink
        from wavego.deploy.unitree_serve import serve_unitree

        dds = DdsLink(args.iface, args.dds_domain)
        print(f"wavego sim serve: {episode.id} on the Unitree wire, interface {dds.iface} "
              f"(DDS domain {dds.domain})", flush=True)
        stats = serve_unitree(episode, dds, stop=stop, max_s=args.max_s)
    else:
        link = ZenohLink(args.endpoint, args.domain)
        print(f"wavego sim serve: {episode.id} on {link.endpoint} (domain {link.domain})",
              flush=True)
        stats = serve_ros2(episode, link, Ros2Topics(stamped_cmd=args.stamped_cmd),
                           stop=stop, max_s=args.max_s)
    m = stats.metrics
    print(f"{episode.id}: success={m['success']} spl={m['spl']:.2f} "
          f"collisions={m['collisions']} t={m['completion_time']:.1f}s done={stats.done} "
          f"ticks={stats.ticks} commands={stats.commands} ttl_stops={stats.ttl_stops} "
          f"max_lag={stats.max_lag * 1e3:.1f}ms", flush=True)
    if args.out is not None:
        write_json_atomic(args.out / "served.json", {"episode_id": episode.id,
                                                     **stats.to_dict()})
    return 0
