"""`calibrate`: collections in, the risk artifact and ``calibration.md`` out.

Steps: fit the hazard on ``train``; calibrate on the even ``calib`` episodes; evaluate at
prefix level on the odd ones (and on any test-suite collections); reliability PNGs; the
distribution-free budgets; write the artifact; sweep δ, θ_entropy and θ_uncertainty closed
loop on ``calib`` episodes; write the artifact again with the chosen defaults, and the report.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wavego.assembly import FALLBACK_THRESHOLDS, RunConfig
from wavego.calibrate.fit import Dataset, evaluate, fit_all, load_dataset, prefix_pairs
from wavego.calibrate.report import Report, write_report
from wavego.calibrate.sweep import choose, run_sweep
from wavego.errors import ConfigError
from wavego.risk.artifact import RiskArtifact, save_risk_artifact
from wavego.risk.calibration import KS, Metrics, cumulative_risk, ece_null, plot_reliability
from wavego.risk.conformal import (
    BudgetChoice,
    conformal_risk_control,
    learn_then_test,
    prefix_losses,
    rate_at,
    unit_losses,
)
from wavego.risk.cues import STEP_CUES, CueConfig
from wavego.risk.labels import CAUSES, FailureConfig, failed_within
from wavego.risk.model import HazardModel
from wavego.sim.episodes import make_suite
from wavego.types import F64

SHIPPED = "banded"  # the calibration the artifact ships (`fit_banded_prefix_platt`)
SWEEP_DELTAS = (0.05, 0.1, 0.2, 0.5)  # δ values swept, plus the learn-then-test δ̂
# quantiles of a cue's largest value over the first 8 steps at calib replanning times: the
# θ values swept for EntropyK and UncertaintyK (on the predictor's own scale)
SWEEP_QUANTILES = (0.1, 0.5, 0.9)


@dataclass(frozen=True)
class CalibrateConfig:
    train: Path
    calib: Path
    out: Path
    tests: tuple[Path, ...] = ()
    alpha: float = 0.1
    epsilon: float = 0.1
    sweep_episodes: int = 10
    workers: int = 1
    l2: float = 1.0
    sweep_dir: Path | None = None  # where the sweep's run folders go (None: a temp folder)
    # calib episodes per θ value of the EntropyK / UncertaintyK sweeps (None: sweep_episodes);
    # δ, the shipped method's threshold, may get more episodes than the ablation rows' θ
    theta_sweep_episodes: int | None = None
    commands: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.sweep_episodes < 0:
            raise ConfigError("sweep_episodes", self.sweep_episodes, "must be >= 0")
        if self.theta_sweep_episodes is not None and self.theta_sweep_episodes < 1:
            raise ConfigError("theta_sweep_episodes", self.theta_sweep_episodes,
                              "must be >= 1 (leave it unset to use sweep_episodes)")

    @property
    def theta_episodes(self) -> int:
        """Calib episodes per θ value: `theta_sweep_episodes`, else `sweep_episodes`."""
        return (self.sweep_episodes if self.theta_sweep_episodes is None
                else self.theta_sweep_episodes)


def _collection_config(folder: Path) -> dict[str, object]:
    body = json.loads((folder / "index.json").read_text())
    cfg = body.get("config")
    if not isinstance(cfg, dict):
        raise ConfigError("collection", str(folder), "index.json has no config")
    return cfg


def _summary(d: Dataset) -> dict[str, object]:
    out: dict[str, object] = {"episodes": d.episodes, "successes": d.ep_success, "rows": d.rows}
    for k in KS:
        y, known = failed_within(d.fail_j, d.n_obs, k)
        out[f"fail{k}"] = float(y[known].mean()) if known.any() else float("nan")
    first = np.zeros(d.rows, np.uint8)
    has = d.fail_j > 0
    first[has] = d.causes[np.flatnonzero(has), d.fail_j[has] - 1]
    for name, bit in CAUSES.items():
        out[name] = int(((first & bit) != 0).sum())
    return out


def _grid(values: np.ndarray, qs: tuple[float, ...]) -> list[float]:
    return sorted({float(f"{v:.3g}") for v in np.quantile(values, qs) if np.isfinite(v)})


def _budgets(model: HazardModel, held: Dataset, tests: list[Dataset], alpha: float,
             epsilon: float) -> tuple[list[BudgetChoice], dict[str, dict[str, float]]]:
    risk = cumulative_risk(model.hazard(held.x))
    deltas = np.unique(np.concatenate([[0.0], np.quantile(risk[:, list(k - 1 for k in KS)],
                                                          np.linspace(0, 1, 81)), [1.0]]))
    units = unit_losses(prefix_losses(risk, held.fail_j, held.n_obs, deltas), held.episode)
    choices = [learn_then_test(units, deltas, alpha, epsilon),
               conformal_risk_control(units, deltas, alpha)]
    rates: dict[str, dict[str, float]] = {}
    for c in choices:
        rates[c.method] = {"calib-held": rate_at(units, deltas, c.delta)}
        for t in tests:
            tr = cumulative_risk(model.hazard(t.x))
            tu = unit_losses(prefix_losses(tr, t.fail_j, t.n_obs, deltas), t.episode)
            rates[c.method][t.name] = rate_at(tu, deltas, c.delta)
    return choices, rates


ECE_GOAL, AUC_GOAL = 0.05, 0.70  # issue 16: per suite, at every k of KS
NULL_SEED = 0  # the outcome draws of `ece_null` in the report


def _verdict(missed: list[int]) -> str:
    return "meets at every k" if not missed else "misses at k = " + ", ".join(map(str, missed))


def _goal_notes(rows: dict[str, tuple[dict[int, Metrics], Metrics]],
                pairs: dict[str, dict[int, tuple[F64, np.ndarray]]]) -> list[str]:
    """One line per collection: its prefix-level ECE and AUC per k against the goals, and the
    ECE a perfectly calibrated model would reach at 95 % on the same predictions (`ece_null`,
    seeded: the same report every run)."""
    out = []
    for name, (per_k, _) in rows.items():
        rng = np.random.default_rng(NULL_SEED)
        null = [ece_null(pairs[name][k][0], rng) for k in KS]
        ece_miss = [k for k in KS if not per_k[k].ece <= ECE_GOAL]
        auc_miss = [k for k in KS if not per_k[k].auc >= AUC_GOAL]
        out.append(f"{name}: ECE " + " / ".join(f"{per_k[k].ece:.3f}" for k in KS)
                   + f" ({_verdict(ece_miss)} <= {ECE_GOAL}; a perfectly calibrated model: "
                   "<= " + " / ".join(f"{v:.3f}" for v in null) + " at 95 %), AUC "
                   + " / ".join(f"{per_k[k].auc:.3f}" for k in KS)
                   + f" ({_verdict(auc_miss)} >= {AUC_GOAL})")
    return out


def calibrate(cfg: CalibrateConfig, progress: bool = True) -> Path:
    """Run every step; returns the artifact folder."""
    tcfg, ccfg = _collection_config(cfg.train), _collection_config(cfg.calib)
    if tcfg.get("predictor_id") != ccfg.get("predictor_id"):
        raise ConfigError("calib", str(cfg.calib), "was collected with another predictor than "
                          "the train collection")
    if tcfg.get("failure") != ccfg.get("failure") or tcfg.get("cues") != ccfg.get("cues"):
        raise ConfigError("calib", str(cfg.calib), "uses other failure/cue configs than train")
    failure = FailureConfig.from_dict(dict(tcfg["failure"]))  # type: ignore[call-overload]
    cues = CueConfig(**dict(tcfg["cues"]))  # type: ignore[call-overload]
    train, calib = load_dataset(cfg.train, "train"), load_dataset(cfg.calib, "calib")
    tests = [load_dataset(p, str(_collection_config(p).get("split", p.name))) for p in cfg.tests]
    fitted = fit_all(train, calib, cfg.l2)
    held = fitted.held_out
    variants = {"raw": fitted.raw, "stepwise": fitted.stepwise, "prefix": fitted.prefix,
                SHIPPED: fitted.banded}
    shipped = variants[SHIPPED]
    calib_rows = {f"{n} / calib-held": evaluate(m, held) for n, m in variants.items()}
    calib_rows[f"{SHIPPED} / train (in-sample hazard)"] = evaluate(shipped, train)
    test_rows = {f"{SHIPPED} / {t.name}": evaluate(shipped, t) for t in tests}
    out = cfg.out
    out.mkdir(parents=True, exist_ok=True)
    # the shipped model's (R_t(k), outcome) pairs, for the reliability plots and the goal lines
    held_name = f"{SHIPPED} / calib-held"
    shipped_pairs = {n: {k: prefix_pairs(shipped, d, k) for k in KS} for n, d in
                     {held_name: held, **{f"{SHIPPED} / {t.name}": t for t in tests}}.items()}
    figures = []
    for k in KS:
        name = f"reliability_k{k}.png"
        curves = {n: shipped_pairs[held_name][k] if n == SHIPPED else prefix_pairs(m, held, k)
                  for n, m in variants.items()}
        curves.update({f"{SHIPPED} / {t.name}": shipped_pairs[f"{SHIPPED} / {t.name}"][k]
                       for t in tests})
        plot_reliability(out / name, curves, f"R_t({k}) vs failure within {k} "
                         f"(calib-held{' + tests' if tests else ''})")
        figures.append(name)
    budgets, rates = _budgets(shipped, held, tests, cfg.alpha, cfg.epsilon)
    ltt = budgets[0].delta
    predictor_id = str(tcfg["predictor_id"])
    info = {"alpha": cfg.alpha, "epsilon": cfg.epsilon,
            "budgets": [b.to_dict() for b in budgets],
            "calibration": SHIPPED,
            "prefix_ece": {str(k): calib_rows[f"{SHIPPED} / calib-held"][0][k].ece
                           for k in KS},
            "train": str(cfg.train), "calib": str(cfg.calib)}
    thresholds = dict(FALLBACK_THRESHOLDS)
    if ltt is not None:
        thresholds["delta"] = ltt
    save_risk_artifact(out, RiskArtifact(shipped, cues, failure, predictor_id,
                                         thresholds, info))
    rows, chosen = [], {}
    notes = []
    if cfg.sweep_episodes > 0:
        ent = held.step[:, :8, STEP_CUES.index("entropy")].max(axis=1)
        dis = held.step[:, :8, STEP_CUES.index("disagreement")].max(axis=1)
        deltas = sorted({*SWEEP_DELTAS, *(() if ltt is None else (float(f"{ltt:.3g}"),))})
        grid = {"risk": deltas, "entropy": _grid(ent, SWEEP_QUANTILES),
                "uncertainty": _grid(dis, SWEEP_QUANTILES)}
        base = RunConfig(predictor="learned", checkpoint=str(tcfg["checkpoint"]),
                         goal_head=tcfg.get("goal_head"),  # type: ignore[arg-type]
                         risk_artifact=str(out))
        seed = int(ccfg.get("seed", 0))  # type: ignore[call-overload]
        n_theta = cfg.theta_episodes
        with tempfile.TemporaryDirectory(prefix="wavego-risk-sweep-") as tmp:
            where = cfg.sweep_dir if cfg.sweep_dir is not None else Path(tmp)
            if n_theta == cfg.sweep_episodes:
                rows = run_sweep(base, grid, make_suite("calib", n_theta, seed), where,
                                 cfg.workers, progress)
            else:  # the first n episodes of a suite do not depend on its length
                rows = run_sweep(base, {"risk": grid.pop("risk")},
                                 make_suite("calib", cfg.sweep_episodes, seed), where,
                                 cfg.workers, progress)
                rows += run_sweep(base, grid, make_suite("calib", n_theta, seed), where,
                                  cfg.workers, progress)
        for sel, key in (("risk", "delta"), ("entropy", "entropy_threshold"),
                         ("uncertainty", "uncertainty_threshold")):
            best = choose(rows, sel)
            chosen[sel] = best.value
            thresholds[key] = best.value
        info["sweep"] = [r.to_dict() for r in rows]
        save_risk_artifact(out, RiskArtifact(shipped, cues, failure, predictor_id,
                                             thresholds, info))
    else:
        notes.append("no sweep run (--sweep-episodes 0): δ is the learn-then-test δ̂, the "
                     "entropy/uncertainty thresholds the hand-set fallbacks")
    for d in (train, calib):
        summ = _summary(d)
        firsts = sum(int(summ[n]) for n in CAUSES)  # type: ignore[call-overload]
        if firsts:
            share = {n: int(summ[n]) / firsts for n in CAUSES}  # type: ignore[call-overload]
            notes.append(f"{d.name}: first failures by cause " + ", ".join(
                f"{n} {100 * v:.1f}%" for n, v in share.items()) + (
                "; stalls dominate, so failure within k >= "
                f"{failure.stall_window} is nearly determined by the offset and the prefix-"
                "level ECE there says little; k = 4 (collisions, transitions) is the "
                "informative figure" if share["stall"] > 0.5 else ""))
    worst = max(calib_rows[f"{SHIPPED} / calib-held"][0][k].ece for k in KS)
    notes.append(f"largest held-out prefix-level ECE over k ∈ {KS}: {worst:.3f} "
                 f"({'meets' if worst <= 0.05 else 'misses'} the 0.05 target)")
    notes += _goal_notes({held_name: calib_rows[held_name], **test_rows}, shipped_pairs)
    rep = Report(list(cfg.commands), predictor_id, failure,
                 {d.name: _summary(d) for d in (train, calib, *tests)},
                 calib_rows, test_rows, figures, budgets, rates, rows, chosen,
                 cfg.sweep_episodes, notes, cfg.theta_episodes)
    write_report(out / "calibration.md", rep)
    return out
