"""``calibration.md``: the failure thresholds, prefix-level calibration (stepwise vs prefix),
reliability diagrams, the distribution-free budget against observed rates, and the sweeps."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wavego._atomic import write_text
from wavego.calibrate.sweep import SweepRow
from wavego.risk.calibration import KS, Metrics
from wavego.risk.conformal import BudgetChoice
from wavego.risk.labels import FailureConfig


def _f(v: float | None, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}"


@dataclass
class Report:
    commands: list[str]
    predictor_id: str
    failure: FailureConfig
    data: dict[str, dict[str, Any]]  # name -> summary counts
    calibration: dict[str, tuple[dict[int, Metrics], Metrics]]  # variant -> per k, stepwise
    tests: dict[str, tuple[dict[int, Metrics], Metrics]]
    figures: list[str]
    budgets: list[BudgetChoice]
    budget_rates: dict[str, dict[str, float]]  # method -> data name -> observed rate
    sweeps: list[SweepRow] = field(default_factory=list)
    chosen: dict[str, float] = field(default_factory=dict)
    sweep_episodes: int = 0
    notes: list[str] = field(default_factory=list)
    theta_sweep_episodes: int = 0  # 0: as sweep_episodes


def _metrics_table(rows: dict[str, tuple[dict[int, Metrics], Metrics]]) -> list[str]:
    head = "| model / data | " + " | ".join(
        f"k={k}: n, observed, predicted, ECE, Brier, AUC" for k in KS) + (
        " | stepwise ECE, Brier |")
    out = [head, "|" + " --- |" * (len(KS) + 2)]
    for name, (per_k, step) in rows.items():
        cells = [f"{m.n}, {_f(m.observed_rate)}, {_f(m.mean_predicted)}, **{_f(m.ece)}**, "
                 f"{_f(m.brier)}, {_f(m.auc)}" for m in (per_k[k] for k in KS)]
        out.append(f"| {name} | " + " | ".join(cells) + f" | {_f(step.ece)}, {_f(step.brier)} |")
    return out


def _sweep_table(rows: Sequence[SweepRow], chosen: float | None) -> list[str]:
    out = ["| value | episodes | SR | coll./100 m | replans/100 m | replans/min | path (m) | "
           "K share (0/4/8/16) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        share = "/".join(f"{r.k_share.get(str(k), 0.0):.2f}" for k in (0, 4, 8, 16))
        mark = " (default)" if chosen is not None and abs(r.value - chosen) < 1e-12 else ""
        out.append(f"| {r.value:.4g}{mark} | {r.episodes} | {100 * r.success_rate:.1f}% | "
                   f"{r.collisions_per_100m:.2f} | {_f(r.replans_per_100m, 1)} | "
                   f"{r.replans_per_min:.1f} | {r.path_m:.1f} | {share} |")
    return out


def write_report(path: Path, rep: Report) -> None:
    fc = rep.failure
    lines = ["# Conditional-risk model: calibration report", "",
             "Produced by `wavego calibrate` (do not edit by hand). Reproduce with:", "",
             "```", *rep.commands, "```", "",
             f"Predictor checkpoint (sha256 of its manifest.json): `{rep.predictor_id}`.", "",
             "## Failure events (fixed before calibration)", "",
             "| event | definition |", "| --- | --- |",
             f"| collision | a new contact starts during command step j (counted: "
             f"{fc.collisions}) |",
             f"| invalid mode transition | a dispatched transition fails or the controller "
             f"refuses it during step j (counted: {fc.transitions}) |",
             f"| sustained lack of goal progress | j >= {fc.stall_window} and the goal "
             f"cost-to-go fell by less than {fc.min_progress} m over steps j−{fc.stall_window}+1"
             f"..j |", "",
             f"A command step is {fc.ticks_per_step} controller ticks (0.1 s); outcomes are read "
             "on the world timeline after t (an e-stop cut does not end the observation).", "",
             "## Data", "", "| collection | episodes | episode successes | started prefixes | "
             "failure within 4 / 8 / 16 | causes (collision / stall / transition) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for name, d in rep.data.items():
        lines.append(f"| {name} | {d['episodes']} | {d['successes']} | {d['rows']} | "
                     f"{d['fail4']:.3f} / {d['fail8']:.3f} / {d['fail16']:.3f} | "
                     f"{d['collision']} / {d['stall']} / {d['transition']} |")
    lines += ["", "## Prefix-level calibration (held-out calib episodes)", "",
              "R_t(k) = 1 − Π_{j≤k}(1 − r̂_{t+j}) against the observed failure within k; ECE over "
              "10 equal-width bins. *raw*: the hazard model fitted on train; *stepwise*: Platt "
              "(a, b) on the person-period rows of the even calib episodes; *prefix*: (a, b) "
              "fitted on the prefix outcomes (k ∈ {4, 8, 16}) of the same episodes; *banded*: "
              "(a, b) and a logit shift per band of offsets (5–8, 9–16) fitted on the same "
              "prefix outcomes (shipped). All evaluated on the odd calib episodes.", "",
              *_metrics_table(rep.calibration), ""]
    if rep.tests:
        lines += ["### Test-suite collections (shipped model)", "",
                  *_metrics_table(rep.tests), ""]
    lines += ["### Reliability diagrams", ""]
    lines += [f"![{f}]({f})" for f in rep.figures]
    tests = [n for n in next(iter(rep.budget_rates.values()), {}) if n != "calib-held"]
    lines += ["", "## Distribution-free budget", "",
              "Units are episodes (the loss of one is the share of its replanning times whose "
              "prefix K(δ) failed, K(δ) = max{k : R_t(k) <= δ} without the validity test); the "
              "rule runs on the held-out calib episodes and is checked on each test suite.", "",
              "| method | α | confidence | δ̂ | units | rate at δ̂ on calib-held |"
              + "".join(f" observed on {n} |" for n in tests),
              "| --- | --- | --- | --- | --- | --- |" + " --- |" * len(tests)]
    for b in rep.budgets:
        rates = rep.budget_rates.get(b.method, {})
        conf = f"{1 - b.epsilon:.2f}" if b.epsilon > 0 else "in expectation"
        others = "".join(f" {_f(rates.get(n))} |" for n in tests)
        lines.append(f"| {b.method} | {b.alpha} | {conf} | {_f(b.delta, 4)} | {b.n_units} | "
                     f"{_f(rates.get('calib-held'))} |{others}")
    if rep.sweeps:
        n_theta = rep.theta_sweep_episodes or rep.sweep_episodes
        size = (f"{rep.sweep_episodes} episodes" if n_theta == rep.sweep_episodes else
                f"δ: {rep.sweep_episodes} episodes a value, θ: {n_theta}")
        lines += ["", f"## Threshold sweeps on calib ({size}, closed loop, interruption on)",
                  "",
                  "Default per selector: highest SR; among those, values that travelled >= half "
                  "the longest path; then fewest collisions/100 m, then fewest replans per "
                  "minute.", ""]
        for sel, title in (("risk", "δ (RiskBudgetK, calibrated model)"),
                           ("entropy", "θ (EntropyK)"), ("uncertainty", "θ (UncertaintyK)")):
            rows = [r for r in rep.sweeps if r.selector == sel]
            if rows:
                lines += [f"### {title}", "", *_sweep_table(rows, rep.chosen.get(sel)), ""]
    if rep.notes:
        lines += ["## Notes", "", *(f"- {n}" for n in rep.notes), ""]
    write_text(path, "\n".join(lines) + "\n")
