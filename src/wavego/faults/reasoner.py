"""Reasoner injector: a wrapper that makes some task-state updates fail.

It cycles through every failure kind a served VLM reports (`wavego.reasoner.vlm.FailureKind`,
raised as the `VLMFailure` the VLM client raises), then an arbitrary exception and an
untrusted mapping that breaks the task-state schema. The runtime must keep the last valid
state, suspend task progression and record `taskstate_malformed` each time.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from wavego.executor.protocols import Reasoner, ReasonerContext
from wavego.faults.spec import FaultSpec
from wavego.reasoner.vlm import FailureKind, VLMFailure
from wavego.types import TaskState

EXTRA_FAILURES: tuple[str, ...] = ("raises", "schema_mapping")
FAILURES: tuple[str, ...] = (*(k.value for k in FailureKind), *EXTRA_FAILURES)


class FaultyReasoner:
    """Wraps a reasoner; implements `Reasoner`."""

    def __init__(self, inner: Reasoner, spec: FaultSpec, rng: np.random.Generator) -> None:
        self._inner = inner
        self.spec = spec
        self._rng = rng
        self._next = int(rng.integers(len(FAILURES)))
        self.injections = 0
        self.kinds: list[str] = []

    def update(self, context: ReasonerContext) -> TaskState | Mapping[str, object]:
        out = self._inner.update(context)
        if context.observation.t < self.spec.start_s or self._rng.random() >= self.spec.rate:
            return out
        kind = FAILURES[self._next % len(FAILURES)]
        self._next += 1
        self.injections += 1
        self.kinds.append(kind)
        if kind == "raises":
            raise RuntimeError("injected reasoner crash")
        if kind == "schema_mapping":
            bad: dict[str, Any] = dict(context.previous.to_dict())
            bad["progress"] = 1.5  # out of [0, 1]
            return bad
        raise VLMFailure(FailureKind(kind), "injected", kind, f"injected {kind} failure",
                         attempts=1, latency=0.0)
