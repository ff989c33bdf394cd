"""Seeing an episode: an mp4 video and a rerun recording, live or from a finished run.

    rec = Recorder()                                   # a `run_episode` observer
    run_episode(episode, config, out, observer=rec)
    media = EpisodeMedia.of(episode, rec.frames, read_audit(out / "audit.jsonl"))
    write_video(media, "out/id-0000.mp4")              # needs av       (wavego[viz])
    write_rerun(media, "out/id-0000.rrd")              # needs rerun-sdk (wavego[viz])

A video frame is one 0.1 s command step: first-person RGB, depth, and the top-down map with
the driven trail, the *executed* part of the running prefix (thick), the *pending* commands
projected from the current pose (dashed, from ``Runtime.pending()``), the movers where they
are, every veto so far (a red x where the robot was when a command was refused or cancelled
for a reason: `is_veto`, a prefix running out as planned is not one)
and a caption with K chosen, R_t(j) of the step running and the last veto. The rerun recording
holds the same streams on a ``sim_time`` timeline, plus K, R_t(j), r̂ and every audit record
as a text log entry.
A replay (`replay.py`) has no images: its frames carry the trail only.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wavego.errors import DependencyNotInstalled, InvalidValue
from wavego.executor import ExecutionRecord, Runtime
from wavego.sim.episodes import EpisodeSpec
from wavego.sim.scene import FAMILIES, Scene, generate_scene
from wavego.sim.world import World
from wavego.types import CommandKind, Observation, VetoCode

FPS = 10  # one frame per 0.1 s command step
NOT_A_VETO = frozenset({VetoCode.OK, VetoCode.PREFIX_END})  # a prefix running out is routine


def starts_prefix(record: ExecutionRecord) -> bool:
    """The first dispatched drive command of a prefix (its K and R_t(j) start here)."""
    return not record.rejected and record.kind is CommandKind.DRIVE and record.offset == 0


def is_veto(record: ExecutionRecord) -> bool:
    """A command refused or cancelled for a reason (not a prefix ending as planned)."""
    return record.veto not in NOT_A_VETO


@dataclass(frozen=True)
class Frame:
    """What the episode looked like at time ``t``. ``rgb``/``depth``/``yaw`` are None in a
    replay (the run folder keeps the trail, not the images); ``pending`` is (n, 2)."""

    t: float
    xy: tuple[float, float]
    yaw: float | None = None
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    pending: np.ndarray | None = None


def project(x: float, y: float, yaw: float, pending: Sequence[tuple[Any, float]],
            dt: float = 0.05) -> np.ndarray:
    """(n, 2) the path the pending drive commands ``(drive, seconds)`` would drive from the
    pose (body-frame vx, vy, wz integrated in ``dt`` steps, no physics)."""
    pts = [(x, y)]
    for drive, seconds in pending:
        vx, vy, wz = (float(v) for v in drive)
        for _ in range(max(1, round(seconds / dt))):
            c, s = math.cos(yaw), math.sin(yaw)
            x, y = x + (vx * c - vy * s) * dt, y + (vx * s + vy * c) * dt
            yaw += wz * dt
            pts.append((x, y))
    return np.asarray(pts, np.float64)


class Recorder:
    """A `run_episode` observer keeping one `Frame` every ``every_ticks`` controller ticks."""

    def __init__(self, every_ticks: int = 5) -> None:
        if every_ticks < 1:
            raise InvalidValue("every_ticks", every_ticks, "must be >= 1")
        self.every_ticks = every_ticks
        self.frames: list[Frame] = []

    def __call__(self, world: World, obs: Observation, runtime: Runtime) -> None:
        if runtime.counters.ticks % self.every_ticks:
            return
        x, y, yaw = world.pose()
        self.frames.append(Frame(
            t=world.time, xy=(x, y), yaw=yaw, rgb=np.array(obs.rgb), depth=np.array(obs.depth),
            pending=project(x, y, yaw, runtime.pending())))


@dataclass(frozen=True)
class EpisodeMedia:
    """An episode's frames joined with its audit records (sorted by time)."""

    episode: EpisodeSpec
    scene: Scene
    frames: tuple[Frame, ...]
    records: tuple[ExecutionRecord, ...]

    @staticmethod
    def of(episode: EpisodeSpec, frames: Sequence[Frame],
           records: Sequence[ExecutionRecord]) -> EpisodeMedia:
        if not frames:
            raise InvalidValue("frames", 0, "an episode needs at least one frame")
        scene = generate_scene(FAMILIES[episode.family], episode.scene_seed)
        return EpisodeMedia(episode, scene, tuple(frames),
                            tuple(sorted(records, key=lambda r: (r.t, r.seq))))

    def state_at(self, t: float) -> dict[str, Any]:
        """K of the running prefix, R_t(j) of the last dispatched step, the prefix's start
        time and the last veto at time ``t``."""
        k, risk, start, veto = 0, None, None, None
        for r in self.records:
            if r.t > t + 1e-9:
                break
            if starts_prefix(r):
                k, start = r.k_selected, r.t
            if not r.rejected and r.kind is CommandKind.DRIVE:
                risk = r.prefix_risk
            if is_veto(r):
                veto = f"{r.veto.value} @ {r.t:.1f} s"
        return {"k": k, "risk": risk, "prefix_start": start, "veto": veto}

    def veto_points(self) -> list[tuple[float, float, float, str]]:
        """(t, x, y, code) of each vetoed record, placed at the robot's position then."""
        ts = np.array([f.t for f in self.frames])
        xy = np.array([f.xy for f in self.frames])
        out = []
        for r in self.records:
            if not is_veto(r):
                continue
            x = float(np.interp(r.t, ts, xy[:, 0]))
            y = float(np.interp(r.t, ts, xy[:, 1]))
            out.append((r.t, x, y, r.veto.value))
        return out


def _require(module: str, package: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise DependencyNotInstalled(package, "viz", f"writing {package} output") from exc


def render_frames(media: EpisodeMedia, dpi: int = 100) -> Any:
    """Yield each frame as an (H, W, 3) uint8 image (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wavego.sim.figure import draw_map

    ep = media.episode
    has_images = media.frames[0].rgb is not None
    fig = plt.figure(figsize=(11.2, 3.8) if has_images else (5.6, 4.2), dpi=dpi)
    axes = fig.subplots(1, 3 if has_images else 1, squeeze=False,
                        width_ratios=[1, 1, 1.9] if has_images else [1])[0]
    ax_map = axes[-1]
    draw_map(ax_map, media.scene, ep)
    trail, = ax_map.plot([], [], "-", color="0.15", lw=1.2)
    # the robot drives ~0.3 m per prefix: the marker stays small and under the two prefixes
    robot, = ax_map.plot([], [], "o", color="w", ms=3.5, zorder=4)
    executed, = ax_map.plot([], [], "-", color="deepskyblue", lw=3.0, zorder=6,
                            label="executed prefix")
    pending, = ax_map.plot([], [], "-", color="orange", lw=2.2, zorder=6, label="pending")
    movers = ax_map.scatter([], [], s=40, color="purple")
    vetoes = ax_map.scatter([], [], marker="x", s=36, color="red", label="veto", zorder=4)
    ax_map.legend(loc="lower left", fontsize=6, framealpha=0.8)
    im_rgb = im_depth = None
    if has_images:
        f0 = media.frames[0]
        depth0 = np.asarray(f0.depth)
        im_rgb = axes[0].imshow(f0.rgb)
        im_depth = axes[1].imshow(depth0, cmap="viridis", vmin=0.0,
                                  vmax=max(1e-6, float(np.max(depth0))))
        for ax, title in ((axes[0], "RGB"), (axes[1], "depth")):
            ax.set_title(title, fontsize=9)
            ax.axis("off")
    caption = fig.text(0.01, 0.01, "", fontsize=8, family="monospace")
    fig.tight_layout(rect=(0, 0.1, 1, 0.96))  # room for the map title above its square
    ts = np.array([f.t for f in media.frames])
    xy = np.array([f.xy for f in media.frames])
    vpts = media.veto_points()
    for i, f in enumerate(media.frames):
        st = media.state_at(f.t)
        trail.set_data(xy[: i + 1, 0], xy[: i + 1, 1])
        if st["prefix_start"] is not None:
            j = int(np.searchsorted(ts, st["prefix_start"]))
            executed.set_data(xy[j: i + 1, 0], xy[j: i + 1, 1])
        p = f.pending if f.pending is not None and len(f.pending) > 1 else np.empty((0, 2))
        pending.set_data(p[:, 0], p[:, 1])
        robot.set_data([f.xy[0]], [f.xy[1]])
        movers.set_offsets(np.array([mv.position_at(f.t) for mv in ep.obstacles])
                           if ep.obstacles else np.empty((0, 2)))
        shown = [(x, y) for t, x, y, _ in vpts if t <= f.t + 1e-9]
        vetoes.set_offsets(np.array(shown) if shown else np.empty((0, 2)))
        if im_rgb is not None and im_depth is not None:
            im_rgb.set_data(f.rgb)
            im_depth.set_data(f.depth)
        risk = "n/a" if st["risk"] is None else f"{st['risk']:.2g}"
        caption.set_text(f"{ep.id}  t={f.t:5.1f} s  K={st['k']:>2}  R_t(j)={risk}\n"
                         f"vetoes={len(shown)}  last veto: {st['veto'] or '-'}")
        fig.canvas.draw()
        buf = np.asarray(fig.canvas.buffer_rgba())[..., :3]  # type: ignore[attr-defined]
        h, w = (buf.shape[0] // 2) * 2, (buf.shape[1] // 2) * 2  # yuv420p needs even sides
        yield np.ascontiguousarray(buf[:h, :w])
    plt.close(fig)


def write_video(media: EpisodeMedia, path: str | Path, fps: int = FPS, crf: int = 30,
                dpi: int = 100) -> Path:
    """Encode the frames as H.264 mp4 (``crf``: 0 lossless … 51 worst); returns the path."""
    av = _require("av", "av")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(out), mode="w") as container:
        stream = None
        for image in render_frames(media, dpi=dpi):
            if stream is None:
                stream = container.add_stream("libx264", rate=fps)
                stream.height, stream.width = image.shape[:2]
                stream.pix_fmt = "yuv420p"
                stream.options = {"crf": str(crf)}
            for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                container.mux(packet)
        if stream is not None:
            for packet in stream.encode():
                container.mux(packet)
    return out


def write_rerun(media: EpisodeMedia, path: str | Path) -> Path:
    """The episode as a rerun ``.rrd`` recording on the ``sim_time`` timeline."""
    rr = _require("rerun", "rerun-sdk")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("wavego", recording_id=media.episode.id)
    rec.save(str(out))
    for kind in sorted({e.kind for e in media.scene.elements}):
        els = [e for e in media.scene.elements if e.kind == kind]
        rec.log(f"map/scene/{kind.value}", rr.Boxes2D(
            centers=[[e.x, e.y] for e in els], sizes=[[2 * e.hx, 2 * e.hy] for e in els],
            colors=[[int(255 * c) for c in e.rgba[:3]] for e in els]), static=True)
    gx, gy = media.episode.goal
    rec.log("map/goal", rr.Points2D([[gx, gy]], radii=media.episode.goal_radius,
                                    colors=[[0, 160, 0]]), static=True)
    trail: list[tuple[float, float]] = []
    for f in media.frames:
        rec.set_time("sim_time", duration=f.t)
        trail.append(f.xy)
        rec.log("map/trail", rr.LineStrips2D([trail], colors=[[90, 90, 90]]))
        rec.log("map/robot", rr.Points2D([f.xy], radii=0.2, colors=[[31, 119, 180]]))
        if f.pending is not None and len(f.pending) > 1:
            rec.log("map/pending", rr.LineStrips2D([f.pending], colors=[[255, 127, 14]]))
        if f.rgb is not None:
            rec.log("camera/rgb", rr.Image(f.rgb))
        if f.depth is not None:
            rec.log("camera/depth", rr.DepthImage(f.depth, meter=1.0))
    for r in media.records:
        rec.set_time("sim_time", duration=r.t)
        level = "WARN" if is_veto(r) else "INFO"
        rec.log("audit", rr.TextLog(r.to_json(), level=level))
        if starts_prefix(r):
            rec.log("risk/K", rr.Scalars(float(r.k_selected)))
        if r.prefix_risk is not None and not r.rejected and r.kind is CommandKind.DRIVE:
            rec.log("risk/R_t(j)", rr.Scalars(float(r.prefix_risk)))
        if r.r_hat is not None:
            rec.log("risk/r_hat", rr.Scalars(float(r.r_hat)))
    for t, x, y, code in media.veto_points():
        rec.set_time("sim_time", duration=t)
        rec.log("map/vetoes", rr.Points2D([[x, y]], radii=0.12, colors=[[220, 0, 0]],
                                          labels=[code]))
    rec.flush()
    rec.disconnect()
    return out


def trail_frames(trajectory: dict[str, Any], tick_s: float) -> list[Frame]:
    """The frames of a run folder's ``trajectory.json`` (x, y every ``every_ticks`` ticks)."""
    every = trajectory.get("every_ticks")
    trace = trajectory.get("trace")
    if not isinstance(every, int) or every < 1:
        raise InvalidValue("trajectory.every_ticks", every, "must be an int >= 1")
    if not isinstance(trace, list) or not trace:
        raise InvalidValue("trajectory.trace", type(trace).__name__, "must be a non-empty list")
    # the last point is the end pose, one partial interval after the last full one
    return [Frame(t=i * every * tick_s, xy=(float(p[0]), float(p[1]))) for i, p in
            enumerate(trace[:-1])] + [Frame(t=(len(trace) - 2) * every * tick_s + tick_s,
                                            xy=(float(trace[-1][0]), float(trace[-1][1])))]


def read_json(path: Path) -> dict[str, Any]:
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidValue("run folder", str(path), f"unreadable: {exc}") from None
    if not isinstance(body, dict):
        raise InvalidValue(str(path), type(body).__name__, "must hold a JSON object")
    return body
