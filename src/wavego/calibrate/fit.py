"""Fit the hazard model on ``train``, calibrate it on ``calib``, evaluate it at prefix level.

The ``calib`` episodes are split by episode index parity: the even half fits the calibration
(a, b) (stepwise and prefix-level variants) and the banded prefix-level (a, b, d), the odd
half is held out for the reported ECE/Brier/reliability and for the distribution-free budget,
so neither figure is measured on data that fitted what it measures. Test-suite collections,
when given, are evaluated with the shipped (banded prefix-calibrated) model and get the
bound-against-observed report.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wavego.calibrate.collect import load_collection
from wavego.errors import ConfigError
from wavego.risk.calibration import (
    KS,
    Metrics,
    cumulative_risk,
    prefix_metrics,
    prefix_outcomes,
    stepwise_metrics,
)
from wavego.risk.model import (
    HazardModel,
    design,
    fit_banded_prefix_platt,
    fit_hazard,
    fit_platt,
    fit_prefix_platt,
    person_period,
)
from wavego.types import F64


@dataclass(frozen=True, eq=False)
class Dataset:
    """Started replanning records of a collection: features and outcomes."""

    name: str
    x: F64  # (R, H, F)
    fail_j: np.ndarray  # (R,) first failure offset, 0 = none observed
    n_obs: np.ndarray  # (R,) observed offsets
    episode: np.ndarray  # (R,) episode index in its suite
    causes: np.ndarray  # (R, H) cause bits
    step: np.ndarray  # (R, H, C) raw step cues
    episodes: int
    ep_success: int

    def subset(self, keep: np.ndarray, name: str) -> Dataset:
        eps = np.unique(self.episode[keep])
        return Dataset(name, self.x[keep], self.fail_j[keep], self.n_obs[keep],
                       self.episode[keep], self.causes[keep], self.step[keep], len(eps),
                       self.ep_success)

    @property
    def rows(self) -> int:
        return int(self.x.shape[0])


def load_dataset(folder: Path, name: str) -> Dataset:
    d = load_collection(folder)
    keep = d["started"] == 1
    if not keep.any():
        raise ConfigError("collection", str(folder), "holds no started prefix")
    causes = d["causes"][keep]
    observed = d["observed"][keep].astype(bool)
    hit = (causes != 0) & observed
    fail_j = np.where(hit.any(axis=1), hit.argmax(axis=1) + 1, 0)
    x = design(d["step"][keep].astype(np.float64), d["scalar"][keep].astype(np.float64))
    return Dataset(name, x, fail_j.astype(np.int64), observed.sum(axis=1).astype(np.int64),
                   d["episode"][keep], causes, d["step"][keep].astype(np.float64),
                   len(d["ep_success"]), int(d["ep_success"].sum()))


@dataclass(frozen=True, eq=False)
class Fitted:
    raw: HazardModel
    stepwise: HazardModel
    prefix: HazardModel
    banded: HazardModel  # the shipped one (`fit_banded_prefix_platt`)
    calib_fit: Dataset
    held_out: Dataset


def fit_all(train: Dataset, calib: Dataset, l2: float = 1.0) -> Fitted:
    """Hazard on train; stepwise, prefix-level and banded prefix-level calibrations on the
    even calib episodes."""
    rows, y, off = person_period(train.x, train.fail_j, train.n_obs)
    raw = fit_hazard(rows, y, off, l2)
    even = calib.episode % 2 == 0
    fit_part, held = calib.subset(even, f"{calib.name}-fit"), calib.subset(~even,
                                                                        f"{calib.name}-held")
    if fit_part.rows == 0 or held.rows == 0:
        raise ConfigError("calib", calib.episodes, "needs episodes of both parities (>= 2)")
    z = raw.raw_logits(fit_part.x)
    rows_c, y_c, off_c = person_period(fit_part.x, fit_part.fail_j, fit_part.n_obs)
    a_s, b_s = fit_platt(_row_logits(raw, rows_c, off_c), y_c)
    a_p, b_p = fit_prefix_platt(z, fit_part.fail_j, fit_part.n_obs, KS)
    a_d, b_d, d = fit_banded_prefix_platt(z, fit_part.fail_j, fit_part.n_obs, KS, (a_p, b_p))
    return Fitted(raw, raw.with_calibration(a_s, b_s), raw.with_calibration(a_p, b_p),
                  raw.with_calibration(a_d, b_d, d), fit_part, held)


def _row_logits(model: HazardModel, rows: F64, offset: np.ndarray) -> F64:
    """Uncalibrated logits of person-period rows at their offsets."""
    z: F64 = ((rows - model.mean) / model.std) @ model.weights + model.base[offset]
    return z


def evaluate(model: HazardModel, data: Dataset) -> tuple[dict[int, Metrics], Metrics]:
    """Prefix-level metrics per k and the stepwise metrics on person-period rows."""
    hazard = model.hazard(data.x)
    risk = cumulative_risk(hazard)
    rows, y, off = person_period(data.x, data.fail_j, data.n_obs)
    z = model.calibrate(_row_logits(model, rows, off), off)
    step = 0.5 * (1.0 + np.tanh(0.5 * z))
    return prefix_metrics(risk, data.fail_j, data.n_obs), stepwise_metrics(step, y)


def prefix_pairs(model: HazardModel, data: Dataset, k: int) -> tuple[F64, np.ndarray]:
    """(R_t(k), failure-within-k) of ``data`` under ``model`` (for reliability plots)."""
    risk = cumulative_risk(model.hazard(data.x))
    return prefix_outcomes(risk, data.fail_j, data.n_obs, k)
