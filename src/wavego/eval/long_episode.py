"""Our analogue of the paper's Table real: one long multi-goal episode in one scene.

    legs = make_legs(read_episodes("episodes/id.jsonl")[0], n_goals=5, rng=np.random.default_rng(0))
    summary = run_long_episode(legs, method_config("wavego"), "out/long")   # wavego.assembly

`make_legs` keeps the first episode of a suite as leg 0 (without its terminal posture) and
draws each next goal in the same scene with the episode machinery's planner: a cell every mode
may stand on, ≥ 0.45 m from anything blocked, 3–12 m of mode-aware path from the previous goal;
its goal image faces along the arrival direction; its timeout is the suite's rule. The movers
of leg 0 run for the whole episode (their schedules are functions of absolute time).

`run_long_episode` keeps one world and one plant for the whole episode and builds a fresh
runtime per leg (a new goal image), in the order given; a leg ends when the task state reaches
done and the runtime stops, or at its timeout, and the next leg starts from wherever the robot
is. It reports the episode duration (simulated), action-selection rounds (rollouts that
started a prefix) and their mean rate, as the paper's Table real does, plus per-leg outcomes.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from wavego.assembly import (
    RunConfig,
    make_predictor,
    make_reasoner,
    make_risk_estimator,
    make_selector,
)
from wavego.eval.closed_loop import TRACE_EVERY
from wavego.executor import JsonlAudit, Runtime
from wavego.reasoner import initial_task_state
from wavego.sim.env import ImageNavEnv
from wavego.sim.episodes import DEFAULT_SAMPLING, EpisodeSpec
from wavego.sim.planner import DEFAULT_PLANNER, ModeAwarePlanner
from wavego.sim.plant import SimPlant
from wavego.types import Command, CommandKind, Subgoal

LEG_LENGTH = (3.0, 12.0)  # m of reference path between consecutive goals


def make_legs(base: EpisodeSpec, n_goals: int, rng: np.random.Generator) -> list[EpisodeSpec]:
    """``n_goals`` legs in ``base``'s scene, leg 0 being ``base`` itself."""
    grid = base.scene().rasterize(DEFAULT_PLANNER.res)
    planner = ModeAwarePlanner(grid)
    masks = planner.masks
    ok = masks.neutral & (masks.clearance >= DEFAULT_SAMPLING.pose_clearance)
    legs = [dataclasses.replace(base, id=f"{base.id}-long-0", terminal_mode=None)]
    pos, yaw = base.goal, base.goal_image_pose[2]
    for i in range(1, n_goals):
        cost = planner.cost_field(pos)
        cand = ok & (cost >= LEG_LENGTH[0]) & (cost <= LEG_LENGTH[1])
        iy, ix = np.nonzero(cand)
        if len(iy) == 0:
            break
        k = int(rng.integers(len(iy)))
        cx, cy = grid.centre(int(iy[k]), int(ix[k]))
        goal = (round(cx, 4), round(cy, 4))
        ref = planner.plan(pos, goal)
        wp = ref.waypoints
        a, b = (wp[-2], wp[-1]) if len(wp) > 1 else (np.asarray(pos), np.asarray(goal))
        face = math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))
        legs.append(dataclasses.replace(
            base, id=f"{base.id}-long-{i}", start=(pos[0], pos[1], yaw),
            goal=goal, goal_image_pose=(goal[0], goal[1], round(face, 4)),
            l_star=round(ref.length, 4), ref_modes=ref.required_modes, terminal_mode=None,
            timeout_s=DEFAULT_SAMPLING.timeout.timeout(ref.length)))
        pos, yaw = goal, face
    return legs


def run_long_episode(legs: list[EpisodeSpec], config: RunConfig, out_dir: str | Path
                     ) -> dict[str, Any]:
    """Run the legs back to back in one world; writes one audit log per leg."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = ImageNavEnv()
    env.reset(seed=config.seed, options={"episode": legs[0]})
    world = env.world
    if world is None:
        raise RuntimeError("env.reset() built no world")
    plant = SimPlant(world, warmup=False)
    t0 = world.time
    rounds = 0
    trace: list[tuple[float, float]] = [world.pose()[:2]]
    leg_rows: list[dict[str, Any]] = []
    for i, leg in enumerate(legs):
        rcfg = dataclasses.replace(config.runtime, interruption=config.interruption,
                                   terminal_mode=None)
        audit_path = out / f"audit-leg{i}.jsonl"
        audit_path.unlink(missing_ok=True)
        start_t, start_len = world.time, world.tally.path_length
        with JsonlAudit(audit_path) as audit:
            runtime = Runtime(predictor=make_predictor(config, world, leg),
                              risk=make_risk_estimator(config),
                              selector=make_selector(config),
                              goal_image=world.render_view(leg.goal_image_pose)[0],
                              task_state=initial_task_state(None),
                              reasoner=make_reasoner(config), config=rcfg, audit=audit)
            cmd: Command | None = None
            done = False
            while world.time < start_t + leg.timeout_s - 1e-9:
                obs = plant.tick(cmd)
                cmd = runtime.tick(obs)
                if runtime.counters.ticks % TRACE_EVERY == 0:
                    trace.append(world.pose()[:2])
                if runtime.task_state.subgoal is Subgoal.DONE and cmd.kind is CommandKind.STOP:
                    done = True
                    break
        rounds += runtime.counters.predictions_used
        dist = math.dist(world.pose()[:2], leg.goal)
        leg_rows.append({"leg": i, "id": leg.id, "l_star": leg.l_star, "done": done,
                         "success": done and dist <= leg.goal_radius, "goal_distance": dist,
                         "duration_s": world.time - start_t,
                         "path_length": world.tally.path_length - start_len,
                         "rounds": runtime.counters.predictions_used,
                         "replans": runtime.counters.predictor_calls})
    duration = world.time - t0
    return {"duration_s": duration, "rounds": rounds,
            "rate_hz": rounds / duration if duration > 0 else None, "goals": len(legs),
            "reached": sum(r["success"] for r in leg_rows), "collisions": world.tally.collisions,
            "path_length": world.tally.path_length, "legs": leg_rows,
            "selector": config.selector, "predictor": config.predictor,
            "trace": [[round(x, 3), round(y, 3)] for x, y in trace]}
