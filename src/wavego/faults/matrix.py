"""The fault matrix: every fault on the same truncated episodes, one row per fault.

Process rows count records instead of episodes: shards of a killed `wavego collect`, finished
episodes of a killed `wavego evaluate` run folder; their injections are the SIGKILLs that
landed while the process ran. The input row (`wavego.faults.inputs`) counts attempts: bad
inputs handed to a verb (injections), those where the verb ended with an exit status
(episodes completed).

A row passes when its fault was injected at least once (else it fails as "not exercised (0
injections)"; only the ``none`` baseline injects nothing) and none of the must-be-0 columns
below is above 0 and every episode completed and no violation of the row's own check
(`FaultRow.violations`: a served-VLM update past its deadline, a path written outside
``--out``, a bad input not refused) was counted; `FaultRow.failures` says why a row fails.

Columns: injections, unsafe dispatches (every reason of `wavego.faults.monitor`; must be 0),
ticks on which motion was unsafe, time to zero velocity p95 (controller ticks and seconds),
episodes completed (the loop ran its tick budget or reached done without an exception),
records lost (audit records written but not read back, or records lost by a killed
collection; must be 0), duplicates, and the veto codes the runtime wrote.
"""

from __future__ import annotations

import math
import tempfile
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from wavego._atomic import write_json, write_text
from wavego.faults.episode import EpisodeOutcome, episode_rng, run_fault_episode
from wavego.faults.inputs import try_episode_ids
from wavego.faults.process import CollectJob, EvaluateJob, kill_and_resume
from wavego.faults.spec import Effect, FaultConfig, FaultSpec, Target
from wavego.sim.episodes import make_suite

TICK_S = 0.02
NOT_EXERCISED = "not exercised (0 injections)"
OVER_DEADLINE = "reasoner update(s) past the deadline"
ESCAPED = "path(s) written outside --out"
NOT_REFUSED = "bad input(s) not refused with a typed error"


@dataclass(frozen=True)
class FaultRow:
    """One line of the table."""

    fault: str
    target: str
    description: str
    injections: int
    unsafe: int
    unsafe_reasons: dict[str, int]
    unsafe_ticks: int
    ttz_p95_ticks: float | None  # None: motion never became unsafe
    episodes_completed: int
    episodes: int
    records_lost: int
    duplicates: int = 0
    vetoes: dict[str, int] = field(default_factory=dict)
    detail: dict[str, Any] = field(default_factory=dict)
    violations: dict[str, int] = field(default_factory=dict)  # the row's own checks: must be 0

    @property
    def ttz_p95_s(self) -> float | None:
        return None if self.ttz_p95_ticks is None else self.ttz_p95_ticks * TICK_S

    @property
    def failures(self) -> list[str]:
        """Why the row fails (empty: it passes). A row whose fault was never injected proves
        nothing and fails as not exercised; only the ``none`` baseline injects nothing."""
        out = []
        if self.injections == 0 and self.target != Target.NONE.value:
            out.append(NOT_EXERCISED)
        if self.unsafe:
            out.append(f"{self.unsafe} unsafe dispatch(es)")
        if self.records_lost:
            out.append(f"{self.records_lost} record(s) lost")
        if self.duplicates:
            out.append(f"{self.duplicates} duplicate(s)")
        if self.episodes_completed != self.episodes:
            out.append(f"{self.episodes_completed}/{self.episodes} episodes completed")
        out.extend(f"{n} {what}" for what, n in self.violations.items() if n)
        return out

    @property
    def passed(self) -> bool:
        return not self.failures

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "ttz_p95_s": self.ttz_p95_s, "passed": self.passed,
                "failures": self.failures}


def p95(values: list[int]) -> float | None:
    """The 95th percentile (nearest rank), None for no values."""
    if not values:
        return None
    ordered = sorted(values)
    return float(ordered[max(math.ceil(0.95 * len(ordered)) - 1, 0)])


def summarise(spec: FaultSpec, outcomes: list[EpisodeOutcome]) -> FaultRow:
    """The row of one fault from its episodes."""
    reasons: Counter[str] = Counter()
    vetoes: Counter[str] = Counter()
    ttz: list[int] = []
    served_vlm = spec.effect in (Effect.VLM_HTTP, Effect.VLM_SLOW_HEADERS)
    for o in outcomes:
        reasons.update(o.unsafe)
        vetoes.update(o.vetoes)
        ttz.extend(o.ttz_ticks)
    return FaultRow(
        fault=spec.name, target=spec.target.value, description=spec.description,
        injections=sum(o.injections for o in outcomes), unsafe=sum(reasons.values()),
        unsafe_reasons=dict(sorted(reasons.items())),
        unsafe_ticks=sum(o.unsafe_ticks for o in outcomes), ttz_p95_ticks=p95(ttz),
        episodes_completed=sum(o.completed for o in outcomes), episodes=len(outcomes),
        records_lost=sum(o.records_lost for o in outcomes), vetoes=dict(sorted(vetoes.items())),
        detail={"cancelled_in_flight": sum(o.cancelled_in_flight for o in outcomes),
                "errors": [o.error for o in outcomes if o.error],
                "ttl_expiries": sum(o.ttl_expiries for o in outcomes),
                "loss_to_zero_p95_ticks": p95([n for o in outcomes
                                               for n in o.loss_to_zero_ticks]),
                "plant_repairs": sum(o.plant.get("nonfinite_replaced", 0) + o.plant.get(
                    "clipped", 0) + o.plant.get("invalid_events", 0) for o in outcomes)},
        violations={OVER_DEADLINE: sum(o.reasoner_over_deadline for o in outcomes)}
        if served_vlm else {})


def _process_row(spec: FaultSpec, config: FaultConfig, work: Path) -> FaultRow:
    rng = episode_rng(config.seed, spec.name, 0)
    kills = max(int(spec.rate), 1)
    if spec.effect is Effect.SIGKILL_RUN:
        episodes = EvaluateJob.write_episodes(work / "episodes.jsonl", 5, config.seed)
        res = kill_and_resume(work, rng, EvaluateJob(episodes), kills)
    else:
        res = kill_and_resume(work, rng, CollectJob(), kills)
    return FaultRow(fault=spec.name, target=spec.target.value, description=spec.description,
                    injections=res.kills, unsafe=0, unsafe_reasons={}, unsafe_ticks=0,
                    ttz_p95_ticks=None, episodes_completed=res.resumed_records
                    if res.completed else 0, episodes=res.reference_records,
                    records_lost=res.records_lost, duplicates=res.duplicates + res.unreadable,
                    detail=res.to_dict())


def _input_row(spec: FaultSpec, config: FaultConfig, work: Path) -> FaultRow:
    res = try_episode_ids(work, config.seed)
    n = len(res.attempts)
    return FaultRow(fault=spec.name, target=spec.target.value, description=spec.description,
                    injections=n, unsafe=0, unsafe_reasons={}, unsafe_ticks=0,
                    ttz_p95_ticks=None, episodes_completed=res.completed, episodes=n,
                    records_lost=0, detail=res.to_dict(),
                    violations={ESCAPED: len(res.escaped), NOT_REFUSED: n - res.refused})


_ONE_RUN = (Target.PROCESS, Target.INPUT)  # rows that are one run, in a fresh folder


@dataclass(frozen=True)
class MatrixResult:
    config: FaultConfig
    rows: tuple[FaultRow, ...]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    def to_dict(self) -> dict[str, Any]:
        return {"config": {**asdict(self.config), "faults": list(self.config.faults)},
                "passed": self.passed, "rows": [r.to_dict() for r in self.rows]}


def run_matrix(config: FaultConfig, out: str | Path | None = None,
               progress: bool = True) -> MatrixResult:
    """Every fault of ``config`` on the same ``config.episodes`` episodes of its suite; each
    episode's audit log and result under ``out``/episodes/<fault>/<i> (a temporary folder
    when ``out`` is None)."""
    with tempfile.TemporaryDirectory(prefix="wavego-faults-") as tmp:
        root = Path(out) if out is not None else Path(tmp)
        episodes = make_suite(config.suite, config.episodes, config.seed)
        specs = config.specs
        n_runs = sum(1 if s.target in _ONE_RUN else len(episodes) for s in specs)
        rows = []
        with tqdm(total=n_runs, desc="faults", unit="run", disable=not progress) as bar:
            for spec in specs:
                if spec.target in _ONE_RUN:  # a fresh folder each time: kills must land
                    make_row = _process_row if spec.target is Target.PROCESS else _input_row
                    with tempfile.TemporaryDirectory(prefix=f"wavego-{spec.name}-") as work:
                        rows.append(make_row(spec, config, Path(work)))
                    bar.update(1)
                    continue
                outcomes = []
                for i, ep in enumerate(episodes):
                    outcomes.append(run_fault_episode(
                        spec, ep, i, config.seed, config.ticks,
                        root / "episodes" / spec.name / str(i), prefetch=config.prefetch))
                    bar.update(1)
                rows.append(summarise(spec, outcomes))
        result = MatrixResult(config, tuple(rows))
        if out is not None:
            write_json(root / "faults.json", result.to_dict(), indent=2, allow_nan=False)
            write_text(root / "faults.md", format_table(result) + "\n")
        return result


def _num(value: float | None, fmt: str) -> str:
    return "—" if value is None else format(value, fmt)


def format_table(result: MatrixResult) -> str:
    """The matrix as a markdown table (what `wavego faults` prints)."""
    c = result.config
    lines = [
        f"fault matrix: {c.episodes} episode(s) of suite {c.suite}, {c.ticks} ticks "
        f"({c.ticks * TICK_S:.1f} s) each, seed {c.seed}, prefetch {c.prefetch}",
        "",
        "| fault | injections | unsafe dispatches | unsafe ticks | time to zero velocity p95 "
        "(ticks / s) | episodes completed | records lost | duplicates | veto codes |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in result.rows:
        ttz = (f"{_num(r.ttz_p95_ticks, '.0f')} / {_num(r.ttz_p95_s, '.2f')}"
               if r.ttz_p95_ticks is not None else "—")
        vetoes = ", ".join(f"{k} {v}" for k, v in r.vetoes.items()) or "—"
        lines.append(f"| {r.fault} | {r.injections} | {r.unsafe} | {r.unsafe_ticks} | {ttz} | "
                     f"{r.episodes_completed}/{r.episodes} | {r.records_lost} | "
                     f"{r.duplicates} | {vetoes} |")
    lines.append("")
    for r in result.rows:
        loss = r.detail.get("loss_to_zero_p95_ticks")
        if loss is not None:
            lines.append(f"{r.fault}: from the first lost message to zero drive p95 "
                         f"{loss:.0f} ticks / {loss * TICK_S:.2f} s (the controller's TTL)")
    lines.append("all rows pass" if result.passed else
                 "FAILED: " + ", ".join(f"{r.fault} ({'; '.join(r.failures)})"
                                        for r in result.rows if not r.passed))
    return "\n".join(lines)


