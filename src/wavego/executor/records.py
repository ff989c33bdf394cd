"""What one audit record says (eq:audit-record), and how the runtime stamps it.

The runtime decides *what* happened (a dispatch, a refusal, a cancel: `RecordSpec`); this
module turns that into the frozen `ExecutionRecord` the audit sink writes, with the predicted
action and latent of the step, the risk the selector saw and the observation's summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from wavego.executor.audit import ExecutionRecord, ObsSummary
from wavego.executor.gate import GateOutcome
from wavego.executor.selectors import Selection
from wavego.robot_spec import Mode
from wavego.types import (
    F64,
    ZERO_DRIVE,
    Command,
    CommandKind,
    Drive,
    Observation,
    Prediction,
    Subgoal,
    VetoCode,
)


@dataclass
class RecordSpec:
    """What one audit record says, before it is stamped with ids and the observation."""

    kind: CommandKind
    rejected: bool
    veto: VetoCode
    command: Command | None = None
    prediction: Prediction | None = None
    selection: Selection | None = None
    offset: int = 0
    gate: GateOutcome = field(default_factory=GateOutcome)
    posture: float | None = None
    mode: Mode | None = None
    note: str = ""


def drive_of(row: F64) -> Drive:
    """One predicted action row as a plain (vx, vy, wz) tuple."""
    return (float(row[0]), float(row[1]), float(row[2]))


def build_record(spec: RecordSpec, obs: Observation, seq: int, selector: str,
                 subgoal: Subgoal) -> ExecutionRecord:
    """The audit record of ``spec`` at ``obs`` (``selector``: the runtime's selector name,
    used when the record has no selection; ``subgoal``: the task state's u now)."""
    pred, sel, j = spec.prediction, spec.selection, spec.offset
    cmd = spec.command
    mode = spec.mode if spec.mode is not None else (cmd.mode if cmd else None)
    posture = spec.posture if spec.posture is not None else (cmd.posture if cmd else None)
    return ExecutionRecord(
        seq=seq,
        t=obs.t,
        rejected=spec.rejected,
        kind=spec.kind,
        command_id=cmd.command_id if cmd is not None else -1,
        prediction_id=pred.prediction_id if pred is not None else -1,
        offset=j,
        obs=ObsSummary.of(obs),
        z_hat=None if pred is None else tuple(float(v) for v in pred.latent[j]),
        a_hat=None if pred is None else drive_of(pred.action[j]),
        a_exec=cmd.drive if cmd is not None else ZERO_DRIVE,
        posture=posture,
        mode_target=mode.value if mode is not None else None,
        r_hat=None if sel is None else float(sel.step_risk[j]),
        prefix_risk=None if sel is None else float(sel.prefix_risk[j]),
        k_selected=sel.k if sel is not None else 0,
        selector=sel.selector if sel is not None else selector,
        authorized=not spec.rejected,
        gate=spec.gate,
        veto=spec.veto,
        note=spec.note,
        task_subgoal=subgoal.value,
    )
