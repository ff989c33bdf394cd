"""Assembly: a run's config by name → the configured predictor, selector, risk estimator and
reasoner, and the benchmark's methods as configs (STYLE.md: "assembly lives in one place
below the runner, the calibration pipeline and the fault matrix; the runner only runs").

* `wavego.assembly.config` — `RunConfig` and the names and fallbacks it is validated against;
* `wavego.assembly.build` — the ``make_*`` factories and the risk-artifact lookup;
* `wavego.assembly.methods` — the methods of the paper's tables as `RunConfig` values;
* `wavego.assembly.cache` — one loaded model per path per process.

It sits above every package whose objects it builds (executor, reasoner, sim, predictor,
baselines, risk) and below every package that runs them (eval, faults, calibrate, cli);
tests/test_layering.py holds it there.
"""

from wavego.assembly.build import (
    make_predictor,
    make_reasoner,
    make_risk_estimator,
    make_route,
    make_selector,
    resolved_threshold,
    risk_artifact_for,
)
from wavego.assembly.config import (
    FALLBACK_THRESHOLDS,
    PREDICTORS,
    REASONERS,
    SELECTORS,
    Invalidation,
    RunConfig,
    Setting,
    runner_risk_weights,
)
from wavego.assembly.methods import (
    ABLATIONS,
    EVAL_SUITES,
    MAIN_METHODS,
    METHODS,
    Method,
    availability,
    get_method,
    method_config,
)

__all__ = [
    "ABLATIONS",
    "EVAL_SUITES",
    "FALLBACK_THRESHOLDS",
    "MAIN_METHODS",
    "METHODS",
    "PREDICTORS",
    "REASONERS",
    "SELECTORS",
    "Invalidation",
    "Method",
    "RunConfig",
    "Setting",
    "availability",
    "get_method",
    "make_predictor",
    "make_reasoner",
    "make_risk_estimator",
    "make_route",
    "make_selector",
    "method_config",
    "resolved_threshold",
    "risk_artifact_for",
    "runner_risk_weights",
]
