"""Run one episode in wall-clock time on a plant: a robot (or `wavego sim serve`) over ROS 2
topics on Zenoh, or the simulator in this process.

    wavego sim serve --plant ros2 --suite id --episode 0 &
    wavego deploy --plant ros2 --suite id --episode 0 --predictor reference --out runs/deploy
    wavego sim serve --plant unitree --suite id --episode 0 &
    wavego deploy --plant unitree --suite id --episode 0 --out runs/deploy-unitree

Writes OUT/audit.jsonl, OUT/timing.jsonl (every tick overrun), OUT/deploy.mcap (commands,
sensors and executor decisions; Foxglove opens it) and OUT/deploy.json. With no
robot answering on ``--endpoint`` within ``--wait-s`` it stops with an error naming the
silent topics. Loopback by default; a real robot's address is an explicit ``--endpoint``
(ROS 2) or ``--iface`` (Unitree: CycloneDDS on that interface; default lo, multicast off).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from wavego import paths
from wavego.assembly import PREDICTORS, RunConfig, Setting
from wavego.cli._common import add_episode_args, load_episodes
from wavego.deploy.dds_link import DdsLink
from wavego.deploy.ros2_node import Ros2Topics
from wavego.deploy.run import DEFAULT_RT_PRIORITY, PLANTS, deploy_episode
from wavego.deploy.zenoh_link import DEFAULT_ENDPOINT, ZenohLink


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego deploy", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_episode_args(p, n_default=1)
    p.add_argument("--episode", type=int, default=0, help="index in the suite")
    p.add_argument("--plant", default="ros2", choices=PLANTS,
                   help="ros2 (Zenoh), unitree (Unitree SDK2 over CycloneDDS) or sim "
                   "(in-process)")
    p.add_argument("--predictor", default="reference", choices=PREDICTORS)
    p.add_argument("--checkpoint", default=paths.PREDICTOR,
                   help="learned predictor checkpoint (with --predictor learned)")
    p.add_argument("--setting", default="route", choices=[s.value for s in Setting])
    p.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="zenoh endpoint to connect to")
    p.add_argument("--domain", type=int, default=0, help="ROS domain id")
    p.add_argument("--stamped-cmd", action="store_true", help="publish TwistStamped")
    p.add_argument("--iface", default="lo",
                   help="unitree: network interface for CycloneDDS (default lo, loopback); "
                   "a robot's interface only when named here")
    p.add_argument("--dds-domain", type=int, default=0, help="unitree: DDS domain id")
    p.add_argument("--wait-s", type=float, default=5.0,
                   help="seconds to wait for the robot's sensor topics at start")
    p.add_argument("--max-s", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--out", type=Path, default=Path("runs/deploy"), help="output folder")
    p.add_argument("--rt-priority", type=int, default=DEFAULT_RT_PRIORITY,
                   help="SCHED_FIFO priority of the tick thread, 1-99 (0: normal "
                        "scheduling; refused without CAP_SYS_NICE, then the run says so)")
    p.add_argument("--no-record", action="store_true",
                   help="do not write OUT/deploy.mcap (commands, sensors, executor decisions)")
    args = p.parse_args(list(argv))
    sys.setswitchinterval(0.0005)  # the tick thread waits at most 0.5 ms for the GIL
    episode = load_episodes(args, args.episode)[0]
    config = RunConfig(predictor=args.predictor, checkpoint=args.checkpoint,
                       setting=Setting(args.setting))
    r = deploy_episode(episode, config, args.plant, args.out,
                       link=ZenohLink(args.endpoint, args.domain),
                       topics=Ros2Topics(stamped_cmd=args.stamped_cmd), wait_s=args.wait_s,
                       max_s=args.max_s, dds=DdsLink(args.iface, args.dds_domain),
                       record=not args.no_record,
                       rt_priority=args.rt_priority or None)
    if r.realtime["requested"] is not None and not r.realtime["granted"]:
        print(f"warning: the tick ran under normal scheduling: {r.realtime['reason']}",
              file=sys.stderr, flush=True)
    print(f"{r.episode_id}: done={r.done_declared} ticks={r.ticks} overruns={r.overruns} "
          f"period p50/p99={r.period_p50_ms:.2f}/{r.period_p99_ms:.2f} ms "
          f"jitter p99={r.jitter_p99_ms:.2f} ms late_predictions={r.late_predictions} "
          f"-> {args.out}", flush=True)
    return 0
