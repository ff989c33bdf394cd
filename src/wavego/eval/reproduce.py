"""`wavego reproduce`: every table and probe of the paper's evaluation into one report folder.

    reproduce("runs/reproduce", quick=True, workers=2)

Runs (each a resumable run folder under ``OUT/runs/<suite>/<method>``): Table main-results
(five methods × three suites), Table ablations (the seven execution rules on ``id``; ``fixed8``
is the NavWAM-style run and ``full`` the WAVE-Go run, run once), the stopping probes, the long
multi-goal episode, and the calibration report of the risk model (copied when present). All
episodes of every run, in both settings, share one worker pool and one progress bar with
ETA; the stopping probes and the long episode run beside it, in a process each (with
``workers=1``: here, after the episodes). Methods that cannot run here (checkpoint missing,
predictor not built) are listed as not run. Episodes come from the committed
``episodes/<suite>.jsonl`` (99 each), the first N of them.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import warnings
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from wavego import paths
from wavego._atomic import sha256_file, write_json, write_text
from wavego._lifetime import parent_bound
from wavego.assembly import ABLATIONS, EVAL_SUITES, MAIN_METHODS, method_config
from wavego.errors import ConfigError
from wavego.eval.backends import _init_worker
from wavego.eval.harness import PreparedRun, finish, prepare, run_prepared
from wavego.eval.long_episode import make_legs, run_long_episode
from wavego.eval.report import CEILING, Results, write_report
from wavego.eval.runs import NUMERIC_PACKAGES, StaleRunError, git_commit, read_run_json, software
from wavego.eval.stopping import (
    CancellationProbe,
    cancellation_probes,
    settling_trials,
    summarize_cancellation,
)
from wavego.sim.episodes import SUITE_SIZE, EpisodeSpec, make_suite, read_episodes

SUITE_SEED = 0


@dataclass(frozen=True)
class Sizes:
    episodes: int  # per suite and method
    probes: int  # scheduled invalidations per (K, interruption)
    goals: int  # of the long episode
    n_boot: int
    # per suite and main method in the image-goal setting (no route memory): its own
    # section, the first episodes of each suite (paired with the route runs); 0: not run
    image_episodes: int = 0

    def __post_init__(self) -> None:
        for name in ("episodes", "probes", "goals", "n_boot"):
            if getattr(self, name) < 1:
                raise ConfigError(name, getattr(self, name), "must be >= 1")
        for name in ("episodes", "image_episodes"):
            if not 0 <= getattr(self, name) <= SUITE_SIZE:
                raise ConfigError(name, getattr(self, name), f"a suite holds {SUITE_SIZE}")


# the image-goal setting scores 0 % (docs/predictor.md), so its episodes run to the timeout:
# 12 per suite and method keep its section to a few minutes (an exact interval is printed)
FULL = Sizes(episodes=99, probes=18, goals=8, n_boot=1000, image_episodes=12)
QUICK = Sizes(episodes=4, probes=6, goals=2, n_boot=300, image_episodes=1)


def load_suite(suite: str, n: int, root: str | Path = ".") -> tuple[list[EpisodeSpec],
                                                                   str | None]:
    """The first ``n`` episodes of ``suite`` and the sha256 of the file they came from."""
    path = Path(root) / "episodes" / f"{suite}.jsonl"
    if path.is_file():
        return read_episodes(path)[:n], sha256_file(path)
    return make_suite(suite, n, SUITE_SEED), None  # a stream: the first n of the 99


def plan() -> list[tuple[str, str]]:
    """(suite, method) of every run, main results first, then the ablations, then the
    privileged reference predictor on every suite (`CEILING`: the executor's ceiling row of
    the main table, never a compared method)."""
    runs = [(s, m) for s in EVAL_SUITES for m in MAIN_METHODS]
    runs += [("id", m) for _, m in ABLATIONS if ("id", m) not in runs]
    runs += [(s, CEILING) for s in EVAL_SUITES]
    return runs


def image_plan() -> list[tuple[str, str]]:
    """(suite, method) of the image-goal setting's runs: the main table's methods."""
    return [(s, m) for s in EVAL_SUITES for m in MAIN_METHODS]


def find_calibration(root: str | Path = ".") -> Path | None:
    base = Path(root) / paths.CHECKPOINTS
    first = Path(root) / paths.RISK / "calibration.md"
    if first.is_file():
        return first
    found = sorted(base.glob("*/calibration.md")) if base.is_dir() else []
    return found[0] if found else None


def reproduce(out: str | Path, *, quick: bool = False, sizes: Sizes | None = None,
              workers: int | None = None, backend: str = "process",
              address: str | None = None, root: str | Path = ".", docs: str | Path | None = None,
              progress: bool = True, argv: str = "") -> Path:
    """Run everything and write the report; returns the path of report.md."""
    sz = sizes or (QUICK if quick else FULL)
    out_p = Path(out)
    out_p.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    timing: dict[str, float] = {"load_avg_start": os.getloadavg()[0]}
    started = git_commit()  # the code that ran: a commit made during the run is not it
    not_run: dict[str, str] = {}
    prepared: list[PreparedRun] = []
    suites = {s: load_suite(s, sz.episodes, root) for s in EVAL_SUITES}
    for suite, method in plan():
        if method in not_run:
            continue
        episodes, sha = suites[suite]
        try:
            prepared.append(_prepare(method, episodes, out_p / "runs" / suite / method,
                                     root, sha))
        except ConfigError as err:
            not_run[method] = str(err)
    image: list[PreparedRun] = []
    for suite, method in image_plan() if sz.image_episodes else ():
        if method in not_run:
            continue
        episodes, sha = suites[suite]
        try:
            image.append(_prepare(method, episodes[: sz.image_episodes],
                                  out_p / "runs-image" / suite / method, root, sha, "image"))
        except ConfigError as err:  # named apart: the method's route rows stand
            not_run[f"{method} (image-goal setting)"] = str(err)
    every = prepared + image
    total = sum(len(r.ids) for r in every)
    todo = sum(len(r.tasks) for r in every)
    # the stopping probes and the long episode (one process each, beside the pool: they
    # would otherwise run one after the other on one core once the episodes are done)
    side = _SideJobs(out_p, sz, root, workers)
    try:
        with tqdm(total=total, initial=total - todo, desc="episodes", unit="ep",
                  disable=not progress, dynamic_ncols=True) as bar:
            t0 = time.perf_counter()
            # one pool for both settings: a row finds its run folder by its task
            run_prepared(prepared + image, workers=workers, backend=backend,
                         address=address, bar=bar)
            timing["episodes_s"] = time.perf_counter() - t0
    except BaseException:
        side.close()
        raise
    timing["episodes_run"] = float(todo)
    timing["episodes_resumed"] = float(total - todo)
    rows = {(r.suite, r.method): finish(r, sz.n_boot) for r in prepared}
    image_rows = {(r.suite, r.method): finish(r, sz.n_boot) for r in image}

    t0 = time.perf_counter()
    (settle, cancellation, timing["probes_s"]), (long, timing["long_episode_s"]) = side.wait()
    timing["side_wait_s"] = time.perf_counter() - t0  # after the episodes, waiting on them
    probes = [CancellationProbe.from_dict(p) for p in cancellation]
    write_json(out_p / "stopping.json", {"settling": settle, "cancellation": cancellation})

    calib = find_calibration(root)
    calib_link = None
    reliability: list[str] = []
    if calib is not None:
        shutil.copyfile(calib, out_p / "calibration.md")
        calib_link = "calibration.md"
        for png in sorted(calib.parent.glob("*.png"), key=lambda q: (len(q.name), q.name)):
            shutil.copyfile(png, out_p / png.name)
            reliability.append(png.name)
    timing["total_s"] = time.perf_counter() - t_start
    timing["load_avg_end"] = os.getloadavg()[0]  # 1-min load: was the machine shared?
    res = Results(rows=rows, not_run=not_run, settling=settle, cancellation=cancellation,
                  cancellation_summary=summarize_cancellation(probes), long_episode=long,
                  calibration=calib_link, sizes={**asdict(sz), "probes": sz.probes},
                  timing=timing, n_boot=sz.n_boot, image_rows=image_rows)
    extra = _episode_trajectories(out_p, {k: v[0] for k, v in suites.items()})
    extra += _trajectory(out_p, long, root) + reliability
    report = write_report(res, out_p, _header(res, quick, workers, backend, argv, started),
                          extra_figures=extra)
    if docs is not None:
        _to_docs(out_p, Path(docs))
    _print_summary(res)
    return report


def _prepare(method: str, episodes: list[EpisodeSpec], folder: Path, root: str | Path,
             sha: str | None, setting: str = "route") -> PreparedRun:
    """`prepare`, except that a folder left by another configuration of the same run (a
    retrained checkpoint, a changed config) is moved aside to ``<folder>.stale-<key>`` with a
    warning, and the run starts afresh: nothing is deleted, nothing stale is resumed."""
    try:
        return prepare(method, episodes, folder, root=root, episodes_sha256=sha,
                       setting=setting)
    except StaleRunError:
        old = read_run_json(folder / "run.json")
        aside = folder.with_name(f"{folder.name}.stale-{str(old.get('key'))[:12]}")
        if aside.exists():
            shutil.rmtree(aside)
        folder.rename(aside)
        warnings.warn(f"{folder}: made with another configuration (checkpoint or config "
                      f"changed); moved to {aside.name}, running afresh", stacklevel=2)
        return prepare(method, episodes, folder, root=root, episodes_sha256=sha,
                       setting=setting)


def _stopping(n_probes: int) -> tuple[list[dict[str, Any]], list[dict[str, Any]], float]:
    """The settling trials and the cancellation probes (as dicts) and the seconds they
    took."""
    t0 = time.perf_counter()
    settle = [s.to_dict() for s in settling_trials()]
    probes = [p.to_dict() for p in cancellation_probes(n_probes)]
    return settle, probes, time.perf_counter() - t0


def _long_timed(out: Path, sz: Sizes, root: str | Path) -> tuple[dict[str, Any], float]:
    t0 = time.perf_counter()
    return _long(out, sz, root), time.perf_counter() - t0


class _SideJobs:
    """`_stopping` and `_long_timed` in a process of their own each (``workers`` 1: here,
    when waited for). Both are functions of their arguments alone: the same answers
    wherever they run. `close` ends the processes at once (a run that failed or was
    interrupted does not wait for them)."""

    def __init__(self, out: Path, sz: Sizes, root: str | Path, workers: int | None) -> None:
        self._args = (out, sz, root)
        self._pool: Any = None
        self._jobs: list[Any] = []
        if workers != 1:
            self._pool = get_context("spawn").Pool(2, **parent_bound(_init_worker))
            self._jobs = [self._pool.apply_async(_stopping, (sz.probes,)),
                          self._pool.apply_async(_long_timed, (out, sz, root))]

    def wait(self) -> tuple[tuple[list[dict[str, Any]], list[dict[str, Any]], float],
                            tuple[dict[str, Any], float]]:
        out, sz, root = self._args
        if self._pool is None:
            return _stopping(sz.probes), _long_timed(out, sz, root)
        try:
            done = self._jobs[0].get(), self._jobs[1].get()
        except BaseException:
            self.close()
            raise
        self._pool.close()
        self._pool.join()
        self._pool = None
        return done

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None


def _long(out: Path, sz: Sizes, root: str | Path) -> dict[str, Any]:
    try:
        config = method_config("wavego", root)
    except ConfigError as err:
        return {"error": str(err)}
    base = load_suite("id", 1, root)[0][0]  # the first id episode is leg 0
    legs = make_legs(base, sz.goals, np.random.default_rng([SUITE_SEED, 0x10]))
    summary = run_long_episode(legs, config, out / "long_episode")
    summary["legs_spec"] = [leg.to_dict() for leg in legs]
    write_json(out / "long_episode" / "summary.json", summary)
    return summary


def _trajectory(out: Path, long: dict[str, Any], root: str | Path) -> list[str]:
    """A top-down map of the long episode with its driven trajectory."""
    if "trace" not in long:
        return []
    import matplotlib.pyplot as plt

    from wavego.sim.episodes import spec_from_dict
    from wavego.sim.figure import draw_map

    legs = [spec_from_dict(d) for d in long["legs_spec"]]
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_map(ax, legs[0].scene(), legs[0], driven=np.asarray(long["trace"]))
    for i, leg in enumerate(legs):
        ax.annotate(f"G{i}", leg.goal, color="black", fontsize=9, weight="bold")
    ax.set_title(f"long episode: {long['reached']}/{long['goals']} goals")
    fig.tight_layout()
    fig.savefig(out / "long_episode.png", dpi=110)
    plt.close(fig)
    return ["long_episode.png"]


def _episode_trajectories(out: Path, suites: dict[str, list[EpisodeSpec]]) -> list[str]:
    """Top-down maps of the first episode of each suite with every main method's driven path
    (from each episode's trajectory.json; a method without one is left out of its panel)."""
    import matplotlib.pyplot as plt

    from wavego.sim.figure import draw_map

    fig, axes = plt.subplots(1, len(suites), figsize=(5.2 * len(suites), 5.4), squeeze=False)
    drawn = 0
    for ax, (suite, episodes) in zip(axes[0], suites.items(), strict=True):
        spec = episodes[0]
        draw_map(ax, spec.scene(), spec)
        for i, method in enumerate(MAIN_METHODS):
            path = out / "runs" / suite / method / "episodes" / spec.id / "trajectory.json"
            if not path.is_file():
                continue
            xy = np.asarray(json.loads(path.read_text())["trace"], dtype=float)
            ax.plot(xy[:, 0], xy[:, 1], "-", lw=1.4, color=f"C{i}", label=method)
            ax.plot(xy[-1:, 0], xy[-1:, 1], "o", ms=4, color=f"C{i}")
            drawn += 1
        ax.set_title(f"{suite}: {spec.id}  l*={spec.l_star:.1f} m", fontsize=9)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    if drawn:
        fig.savefig(out / "trajectories.png", dpi=110)
    plt.close(fig)
    return ["trajectories.png"] if drawn else []


def _header(res: Results, quick: bool, workers: int | None, backend: str, argv: str,
            started: dict[str, Any]) -> str:
    g, end = started, git_commit()
    changed = "" if end == started else (
        f" (at its end: commit {end['commit']}"
        f"{', working tree modified' if end['dirty'] else ''})")
    t = res.timing
    n = int(t.get("episodes_run", 0))
    rate = n / t["episodes_s"] if n and t.get("episodes_s") else None
    lines = [
        "# Reproduction report", "",
        f"Generated by `{argv or 'wavego reproduce'}` — do not edit by hand. "
        f"Mode: {'QUICK (fewer episodes than the paper)' if quick else 'full'}. "
        + (f"Commit {g['commit']} at the start of the run, working tree "
           f"{'modified' if g['dirty'] else 'clean'}{changed}." if g["commit"]
           else "Not run from a git checkout (no commit to name)."), "",
        _software_line(), "",
        f"Sizes: {res.sizes['episodes']} episodes per suite and method (paper: 99), "
        f"{res.sizes['probes']} scheduled-invalidation probes per (K, interruption) "
        f"(paper: 18), 9 settling trials, a long episode of {res.sizes['goals']} goals, "
        f"{res.n_boot} bootstrap resamples.", "",
        f"Wall time: {t.get('total_s', 0):.0f} s in all; {n} episodes run in "
        f"{t.get('episodes_s', 0):.0f} s"
        + (f" ({int(t['episodes_resumed'])} more resumed from an earlier call)"
           if t.get("episodes_resumed") else "")
        + (f" ({rate:.2f} episodes/s, backend {backend}, workers {workers or 'all cores'})"
           if rate else "")
        + f"; probes {t.get('probes_s', 0):.0f} s; long episode "
        f"{t.get('long_episode_s', 0):.0f} s"
        + (f" (both beside the episodes, one process each; {t['side_wait_s']:.0f} s waited "
           "for them after the episodes)" if "side_wait_s" in t else "")
        + (f"; 1-min load average {t['load_avg_start']:.1f} before the run and "
           f"{t['load_avg_end']:.1f} at its end on {os.cpu_count()} cores" if "load_avg_start" in t
           else "") + ".", "",
        "Absolute numbers come from our MuJoCo benchmark, not the paper's simulator; each "
        "claim is judged on our paired episodes whatever the outcome.", "",
        "Setting of every table: **route memory** (the default; a "
        "prior traversal of each scene gives the next subgoal, localised on from drifting "
        "odometry: docs/route.md and docs/evaluation.md, \"Settings\")"
        + (f" — except the section \"Table main-results, image-goal setting\" (the goal "
           f"image alone), {res.sizes['image_episodes']} episode"
           f"{'s' if res.sizes['image_episodes'] != 1 else ''} per suite and method"
           if res.image_rows else "") + ".", ""]
    return "\n".join(lines)


def _software_line() -> str:
    sw = software()
    libs = ", ".join(f"{k} {sw[k]}" for k in ("python", *NUMERIC_PACKAGES))
    return (f"Software: {libs}; CPU {sw['cpu']} ({sw['machine']}). Outcomes depend on these "
            "besides the commit (floating-point results differ between library versions and "
            "CPUs; docs/evaluation.md, \"Reproducibility\").")


def _to_docs(out: Path, docs: Path) -> None:
    """docs/REPRODUCTION.md plus its figures under docs/reproduction/ (links rewritten)."""
    fig_dir = docs.parent / "reproduction"
    fig_dir.mkdir(parents=True, exist_ok=True)
    text = (out / "report.md").read_text(encoding="utf-8")
    for png in sorted(out.glob("*.png")):
        shutil.copyfile(png, fig_dir / png.name)
        text = text.replace(f"]({png.name})", f"](reproduction/{png.name})")
    for extra in ("calibration.md", "main_results.tex", "ablations.tex"):
        if (out / extra).is_file():
            shutil.copyfile(out / extra, fig_dir / extra)
            text = text.replace(f"]({extra})", f"](reproduction/{extra})")
    write_text(docs, text)


def _print_summary(res: Results) -> None:
    from wavego.eval.metrics import aggregate

    print(f"{'suite':<12} {'method':<18} {'n':>3} {'SR':>6} {'SPL':>6} {'coll/100m':>9} "
          f"{'replans/100m':>12} {'p95 (s)':>8}")
    for (suite, method), rows in sorted(res.rows.items()):
        a = aggregate(rows)

        def f(v: Any, nd: int = 1) -> str:
            return "n/a" if v is None else f"{v:.{nd}f}"

        print(f"{suite:<12} {method:<18} {a['n']:>3} {f(a['sr']):>6} {f(a['spl']):>6} "
              f"{f(a['coll_100m'], 2):>9} {f(a['replans_100m']):>12} "
              f"{f(a['reaction_p95'], 2):>8}")
    for m, why in sorted(res.not_run.items()):
        print(f"not run: {m}: {why}")
    print(json.dumps({"timing_s": {k: round(v, 1) for k, v in res.timing.items()}}))
