"""Cross-entropy-method planning over action sequences (the planner of NWM + CEM).

`cem_plan` minimises a batched cost over H-step sequences of A action channels inside box
bounds. A candidate is ``knots`` control points per channel (K × A numbers) mapped to the H
steps by a fixed piecewise-linear interpolation matrix (`interpolation`): fewer dimensions to
search, smooth commands, and — as the interpolation is a convex combination — every step
lies inside the bounds when the knots do. Per iteration: draw ``population`` knot sets from
the diagonal Gaussian (mean μ, std σ), clip them to the bounds, score them, refit μ and σ to
the ``elites`` cheapest (σ floored at ``min_std``). The result is the cheaper of the final
mean and the best candidate seen. All randomness comes from the ``np.random.Generator``
passed in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wavego.baselines.config import CEMConfig
from wavego.errors import ShapeError

CostFn = Callable[[np.ndarray], np.ndarray]  # (P, H, A) candidates -> (P,) costs


@dataclass(frozen=True)
class CEMResult:
    """What the planner found and how it got there."""

    plan: np.ndarray  # (H, A) the chosen sequence
    cost: float  # its cost
    std: np.ndarray  # (H, A) the final sampling std, interpolated to the steps
    elites: np.ndarray  # (E, H, A) the last iteration's elites
    elite_costs: np.ndarray  # (iterations,) mean cost of each iteration's elites
    best_costs: np.ndarray  # (iterations,) best cost seen up to each iteration
    evaluations: int  # candidate sequences scored


def interpolation(horizon: int, knots: int) -> np.ndarray:
    """(H, K) weights: step j is the linear interpolation of the two knots around it."""
    pos = np.linspace(0.0, knots - 1.0, horizon)  # knot coordinate of each step
    lo = np.minimum(np.floor(pos).astype(int), knots - 2)
    frac = pos - lo
    m = np.zeros((horizon, knots))
    m[np.arange(horizon), lo] = 1.0 - frac
    m[np.arange(horizon), lo + 1] = frac
    return m


def cem_plan(cost: CostFn, lo: np.ndarray, hi: np.ndarray, horizon: int, cfg: CEMConfig,
             rng: np.random.Generator, mean: np.ndarray | None = None) -> CEMResult:
    """Minimise ``cost`` over (H, A) sequences in [lo, hi] (module docstring).

    ``mean``: optional (K, A) initial knot mean (default: the bounds' midpoint clipped
    towards 0, i.e. 0 where 0 is admissible).
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if lo.ndim != 1 or lo.shape != hi.shape or bool((lo > hi).any()):
        raise ShapeError("bounds", (lo.shape, hi.shape), "need lo <= hi, both (A,)")
    a, k = lo.shape[0], cfg.knots
    interp = interpolation(horizon, k)  # (H, K)
    mu = np.clip(np.zeros((k, a)) if mean is None else np.asarray(mean, np.float64), lo, hi)
    if mu.shape != (k, a):
        raise ShapeError("mean", mu.shape, f"must be ({k}, {a}) knots")
    width = hi - lo  # a zero-width channel (masked) gets no spread
    sigma = np.where(width > 0, cfg.init_std, 0.0) * np.ones((k, a))
    floor = np.where(width > 0, cfg.min_std, 0.0)
    best, best_cost = interp @ mu, float("inf")
    elite_costs, best_costs = [], []
    elites = np.empty((0, horizon, a))
    for _ in range(cfg.iterations):
        noise = rng.standard_normal((cfg.population, k, a))
        cand = np.clip(mu + sigma * noise, lo, hi)  # (P, K, A)
        seqs = np.einsum("hk,pka->pha", interp, cand)  # (P, H, A)
        costs = np.asarray(cost(seqs), np.float64)
        if costs.shape != (cfg.population,) or not np.isfinite(costs).all():
            raise ShapeError("cost", costs.shape, f"must be ({cfg.population},) finite costs")
        order = np.argsort(costs, kind="stable")[: cfg.elites]
        if costs[order[0]] < best_cost:
            best, best_cost = seqs[order[0]], float(costs[order[0]])
        elite = cand[order]  # (E, K, A)
        s = cfg.smoothing
        mu = (1 - s) * elite.mean(axis=0) + s * mu
        sigma = np.maximum((1 - s) * elite.std(axis=0) + s * sigma, floor)
        elites = seqs[order]
        elite_costs.append(float(costs[order].mean()))
        best_costs.append(best_cost)
    final = (interp @ mu)[None]  # (1, H, A)
    final_cost = float(np.asarray(cost(final), np.float64)[0])
    plan, plan_cost = (final[0], final_cost) if final_cost <= best_cost else (best, best_cost)
    return CEMResult(plan=plan, cost=plan_cost, std=interp @ sigma, elites=elites,
                     elite_costs=np.array(elite_costs), best_costs=np.array(best_costs),
                     evaluations=cfg.iterations * cfg.population + 1)
