"""Where the trained artifacts live by default: the one home of these folder names.

Relative to the working directory (the repository root, where ``checkpoints/`` is tracked).
The runner, the method table, the calibration pipeline and the CLI defaults all read them
here, so renaming a folder is a one-line change. Pure strings, no imports: any layer may use
them.
"""

from __future__ import annotations

CHECKPOINTS = "checkpoints"
PREDICTOR = f"{CHECKPOINTS}/predictor"  # the learned joint world–action predictor
GOAL_HEAD = f"{CHECKPOINTS}/goal_head"  # its terminal-event head (the goal cue)
RISK = f"{CHECKPOINTS}/risk"  # the calibrated conditional-risk model (`wavego calibrate`)
ROUTES = "cache/routes"  # recorded prior traversals (route memory), made on demand (git-ignored)


def method_checkpoint(name: str) -> str:
    """The checkpoint folder of a baseline method: ``checkpoints/<name>``."""
    return f"{CHECKPOINTS}/{name}"
