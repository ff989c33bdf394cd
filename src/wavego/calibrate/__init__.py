"""The pipeline that makes the risk artifact (scripts/make_risk.sh, docs/risk.md):

* `wavego.calibrate.rollout` / `collect` — on-policy episodes of the learned predictor into
  resumable risk-label shards (``wavego risk collect``);
* `wavego.calibrate.fit` — the hazard model fitted on ``train``, calibrated on ``calib``;
* `wavego.calibrate.sweep` — closed-loop threshold sweeps on ``calib`` (it runs the
  closed-loop runner, so this package sits above `wavego.eval`);
* `wavego.calibrate.pipeline` / `report` — ``wavego calibrate``: everything above, the
  artifact and ``calibration.md``.

The model it produces — cues, labels, the hazard model, calibration metrics, budgets and the
artifact the runner loads — is `wavego.risk`, below the assembly that builds a run's risk
estimator from it. Nothing is imported here: each module pulls in the simulator and torch.
"""
