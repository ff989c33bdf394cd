"""The discrete-time hazard model r̂_{t+j} = P(F_{t+j} = 1 | cues_t, survival to j − 1).

A logistic model on cue features (`design`): a baseline log-odds per offset j (one-hot, the
offset cue) plus a linear effect of the standardised cue features, fitted by penalised
maximum likelihood on person-period rows (`person_period`: one row per replanning time and
offset while the prefix survives). Calibration keeps the hazard form, so R_t(k) stays
monotone in k: r̃ = σ(a · logit r̂ + b + d_j), with (a, b) fitted either on person-period
rows (stepwise, `fit_platt`) or on the prefix-level outcomes for k ∈ 𝒦 (`fit_prefix_platt`),
d_j = 0; or (a, b, d) on the prefix-level outcomes with one shift d per band of offsets
between consecutive k of 𝒦 (`fit_banded_prefix_platt`: j ≤ 4, 5..8, 9..16; the first band's
shift is b itself). A shift per band moves R_t(8) without moving R_t(4) — a single (a, b) has
to trade the two off — and every r̃ stays in (0, 1), so R_t(k) stays monotone in k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from wavego.errors import ShapeError
from wavego.risk.cues import SCALAR_CUES, STEP_CUES
from wavego.types import F64, HORIZON

_S = {n: i for i, n in enumerate(STEP_CUES)}
_C = {n: i for i, n in enumerate(SCALAR_CUES)}
LATE_FROM = 8  # offsets from which a stall can be observed (FailureConfig.stall_window)
GAP_SCALE = 0.25  # m: proximity feature exp(−gap / scale)

# features that also get a column of their own at the first stall-observable offset
FIRST_WINDOW: tuple[str, ...] = ("slow", "unprogress", "path", "progress", "speed",
                                 "proximity_min", "disagreement", "entropy")

FEATURES: tuple[str, ...] = (
    "disagreement", "disagreement_max", "entropy", "entropy_max",
    "proximity", "proximity_min", "contact", "proximity_late",
    "path", "slow", "slow_late",
    "dynamic", "dynamic_known",
    "event", "mismatch", "mode_unc_max",
    "lidar_age", "rgbd_age", "speed", "still_late",
    # progress toward the next node (route memory); 0 where c_t names none (node_known 0)
    "progress", "unprogress", "unprogress_late", "node_known",
    # the same plan features at the first offset a stall can be seen (j = LATE_FROM) only:
    # that stall is judged on the whole window 1..LATE_FROM from the replanning time, a later
    # one on a window that slid past progress already made, so the two get their own effects
    *(f"{n}_first" for n in FIRST_WINDOW),
)
PROGRESS_RATE = 0.1  # m/s: planned progress rate below which "unprogress" nears 1


def design(step: np.ndarray, scalar: np.ndarray) -> F64:
    """Cue features (R, H, len(FEATURES)) from step cues (R, H, len(STEP_CUES)) and scalars
    (R, len(SCALAR_CUES)). A feature's column never moves: new ones are appended, so a model
    fitted on an earlier list reads the same values from the first columns."""
    if step.ndim != 3 or step.shape[1:] != (HORIZON, len(STEP_CUES)):
        raise ShapeError("step", step.shape, f"must be (R, {HORIZON}, {len(STEP_CUES)})")
    if scalar.shape != (step.shape[0], len(SCALAR_CUES)):
        raise ShapeError("scalar", scalar.shape, f"must be ({step.shape[0]}, "
                         f"{len(SCALAR_CUES)})")
    r, h = step.shape[:2]
    j = np.arange(1, h + 1, dtype=np.float64)[None, :]  # (1, H)
    late = (j >= LATE_FROM).astype(np.float64)
    dis = np.log1p(np.maximum(step[..., _S["disagreement"]], 0.0) * 100.0)
    ent = step[..., _S["entropy"]]
    gap = step[..., _S["gap"]]
    prox = np.exp(-np.maximum(gap, 0.0) / GAP_SCALE)
    prox_min = np.maximum.accumulate(prox, axis=1)
    contact = (np.minimum.accumulate(gap, axis=1) < 0.05).astype(np.float64)
    path = step[..., _S["path"]]
    mean_speed = path / (0.1 * j)
    slow = np.exp(-mean_speed / 0.1)
    speed = np.broadcast_to(scalar[:, _C["speed"]][:, None], (r, h))
    cols = [
        dis, np.maximum.accumulate(dis, axis=1), ent, np.maximum.accumulate(ent, axis=1),
        prox, prox_min, contact, prox_min * late,
        np.minimum(path, 3.0), slow, slow * late,
        *(np.broadcast_to(scalar[:, _C[n]][:, None], (r, h)) for n in ("dynamic",
                                                                          "dynamic_known")),
        step[..., _S["event"]],
        np.broadcast_to(scalar[:, _C["mismatch"]][:, None], (r, h)),
        np.maximum.accumulate(step[..., _S["mode_unc"]], axis=1),
        *(np.broadcast_to(np.minimum(scalar[:, _C[n]], 1.0)[:, None], (r, h)) for n in
          ("lidar_age", "rgbd_age")),
        np.minimum(speed, 2.0), np.exp(-speed / 0.05) * late,
        *_progress(step[..., _S["progress"]], scalar[:, _C["node_known"]], j, late),
    ]
    first = (j == LATE_FROM).astype(np.float64)
    cols += [cols[FEATURES.index(n)] * first for n in FIRST_WINDOW]  # the base column
    out: F64 = np.stack(cols, axis=-1).astype(np.float64)
    return out


def _progress(progress: np.ndarray, known: np.ndarray, j: np.ndarray, late: np.ndarray
              ) -> list[np.ndarray]:
    """progress (clipped), unprogress = exp(−rate / PROGRESS_RATE) for the mean planned
    progress rate toward the node (1 at zero or negative progress), its late part, known:
    all 0 where no next node is known."""
    k = np.broadcast_to(known[:, None], progress.shape)
    rate = np.maximum(progress, 0.0) / (0.1 * j)
    un = np.exp(-rate / PROGRESS_RATE) * k
    return [np.clip(progress, -1.0, 3.0) * k, un, un * late, k]


def person_period(x: F64, fail_j: np.ndarray, n_obs: np.ndarray) -> tuple[F64, np.ndarray,
                                                                          np.ndarray]:
    """Rows (N, F) at risk, their labels (N,) and offsets j−1 (N,): offset j of record r is
    at risk when observed and no failure happened before j; stop after the first failure."""
    h = x.shape[1]
    j = np.arange(1, h + 1)[None, :]
    last = np.where(fail_j > 0, fail_j, n_obs)[:, None]  # (R, 1)
    at_risk = j <= np.minimum(last, n_obs[:, None])
    y = (j == fail_j[:, None]) & at_risk
    rows, cols = np.nonzero(at_risk)
    return x[rows, cols], y[rows, cols].astype(np.float64), cols


def _sigmoid(z: F64) -> F64:
    out: F64 = 0.5 * (1.0 + np.tanh(0.5 * z))
    return out


def _softplus(z: F64) -> F64:
    out: F64 = np.logaddexp(0.0, z)
    return out


@dataclass(frozen=True, eq=False)
class HazardModel:
    """Fitted hazard: base (H,) log-odds per offset, weights on standardised features, and
    the calibration (a, b) applied to the logits."""

    base: F64  # (H,)
    weights: F64  # (F,)
    mean: F64  # (F,)
    std: F64  # (F,)
    calib_a: float = 1.0
    calib_b: float = 0.0
    calib_offsets: F64 | None = None  # (H,) d_j added to the calibrated logits; None: 0

    def __post_init__(self) -> None:
        h = self.base.shape[0]
        if self.calib_offsets is not None:
            d = np.asarray(self.calib_offsets, np.float64)
            if d.shape != (h,) or not bool(np.isfinite(d).all()):
                raise ShapeError("calib_offsets", d.shape, f"must be ({h},) finite numbers")
            object.__setattr__(self, "calib_offsets", d)

    def raw_logits(self, x: F64) -> F64:
        """Uncalibrated hazard logits, x (..., H, F) -> (..., H)."""
        z: F64 = ((x - self.mean) / self.std) @ self.weights + self.base
        return z

    def calibrate(self, z: F64, offset: np.ndarray | None = None) -> F64:
        """Calibrated logits of raw logits ``z``: (..., H) along the offsets, or at the
        offsets j − 1 given in ``offset`` (person-period rows, same shape as ``z``)."""
        out: F64 = self.calib_a * z + self.calib_b
        if self.calib_offsets is not None:
            out = out + (self.calib_offsets if offset is None else self.calib_offsets[offset])
        return out

    def logits(self, x: F64) -> F64:
        return self.calibrate(self.raw_logits(x))

    def hazard(self, x: F64) -> F64:
        """r̂ (..., H) in (0, 1)."""
        return _sigmoid(self.logits(x))

    def with_calibration(self, a: float, b: float,
                         offsets: F64 | None = None) -> HazardModel:
        return HazardModel(self.base, self.weights, self.mean, self.std, float(a), float(b),
                           None if offsets is None else np.asarray(offsets, np.float64))


def fit_hazard(x: F64, y: np.ndarray, offset: np.ndarray, l2: float = 1.0,
               horizon: int = HORIZON) -> HazardModel:
    """Penalised maximum likelihood on person-period rows (x (N, F), y (N,), offset j−1)."""
    n, f = x.shape
    mean = x.mean(axis=0)
    std = x.std(axis=0)
    std = np.where(std > 1e-8, std, 1.0)
    xs = (x - mean) / std
    onehot = np.zeros((n, horizon))
    onehot[np.arange(n), offset] = 1.0
    rate = (y.sum() + 0.5) / (n + 1.0)
    theta0 = np.concatenate([np.full(horizon, math.log(rate / (1 - rate))), np.zeros(f)])

    def objective(theta: F64) -> tuple[float, F64]:
        base, w = theta[:horizon], theta[horizon:]
        z = xs @ w + base[offset]
        nll = float((_softplus(z) - y * z).sum())
        g = _sigmoid(z) - y
        grad = np.concatenate([onehot.T @ g, xs.T @ g + l2 * w])
        return nll + 0.5 * l2 * float(w @ w) + 0.5e-3 * float(base @ base), grad + np.concatenate(
            [1e-3 * base, np.zeros(f)])

    res = minimize(objective, theta0, jac=True, method="L-BFGS-B",
                   options={"maxiter": 500})
    theta = np.asarray(res.x)
    return HazardModel(theta[:horizon], theta[horizon:], mean, std)


def fit_platt(z: F64, y: np.ndarray) -> tuple[float, float]:
    """Stepwise calibration: (a, b) maximising the person-period likelihood of σ(a z + b)."""

    def objective(p: F64) -> tuple[float, F64]:
        u = p[0] * z + p[1]
        g = _sigmoid(u) - y
        return float((_softplus(u) - y * u).sum()), np.array([float(g @ z), float(g.sum())])

    res = minimize(objective, np.array([1.0, 0.0]), jac=True, method="L-BFGS-B")
    return float(res.x[0]), float(res.x[1])


def prefix_log_loss(z: F64, fail_j: np.ndarray, n_obs: np.ndarray, ks: tuple[int, ...],
                    a: float, b: float, offsets: F64 | None = None) -> float:
    """Mean binary log loss of R_t(k) from σ(a z + b + d) against failure-within-k, over k
    (``offsets``: d_j (H,), default 0)."""
    from wavego.risk.labels import failed_within

    u = a * z + b if offsets is None else a * z + b + offsets
    log_surv = -np.cumsum(_softplus(u), axis=1)  # (R, H) log Π(1 − r)
    total, count = 0.0, 0
    for k in ks:
        y, known = failed_within(fail_j, n_obs, k)
        ls = log_surv[known, k - 1]
        yk = y[known]
        log_fail = np.log(-np.expm1(np.minimum(ls, -1e-12)))
        total += float(-(yk * log_fail + (1 - yk) * ls).sum())
        count += int(known.sum())
    return total / max(count, 1)


def fit_prefix_platt(z: F64, fail_j: np.ndarray, n_obs: np.ndarray,
                     ks: tuple[int, ...]) -> tuple[float, float]:
    """Prefix-level calibration: (a, b) minimising the log loss of R_t(k) over k ∈ ``ks``."""
    res = minimize(lambda p: prefix_log_loss(z, fail_j, n_obs, ks, float(p[0]), float(p[1])),
                   np.array([1.0, 0.0]), method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 400})
    return float(res.x[0]), float(res.x[1])


def band_offsets(shifts: F64, ks: tuple[int, ...], horizon: int = HORIZON) -> F64:
    """d_j (H,): 0 for j <= ks[0], ``shifts[i − 1]`` for ks[i − 1] < j <= ks[i] (and the last
    shift beyond ks[-1]); ``shifts`` has len(ks) − 1 entries."""
    if len(shifts) != len(ks) - 1:
        raise ShapeError("shifts", len(shifts), f"must be {len(ks) - 1} (one per band after "
                         "the first)")
    d = np.zeros(horizon, np.float64)
    for i in range(1, len(ks)):
        d[ks[i - 1]:] = float(shifts[i - 1])
    return d


def fit_banded_prefix_platt(z: F64, fail_j: np.ndarray, n_obs: np.ndarray,
                            ks: tuple[int, ...], start: tuple[float, float] | None = None
                            ) -> tuple[float, float, F64]:
    """Prefix-level calibration with a shift per band of offsets: (a, b, d (H,)) minimising
    the log loss of R_t(k) over k ∈ ``ks`` (`band_offsets`), started at the plain fit
    (``start``: its (a, b) when already fitted, else `fit_prefix_platt` here)."""
    a0, b0 = start if start is not None else fit_prefix_platt(z, fail_j, n_obs, ks)
    h = z.shape[1]

    def loss(p: F64) -> float:
        return prefix_log_loss(z, fail_j, n_obs, ks, float(p[0]), float(p[1]),
                               band_offsets(p[2:], ks, h))

    res = minimize(loss, np.array([a0, b0, *([0.0] * (len(ks) - 1))]), method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 1200})
    return float(res.x[0]), float(res.x[1]), band_offsets(res.x[2:], ks, h)
