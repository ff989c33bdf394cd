"""The action-only control: the joint predictor's encoders and an action head, nothing else.

Trained on the action NLL and mode cross-entropy of eq:loss alone (no future-latent,
inverse-dynamics, consistency or cue terms) by ``wavego train --method action_only``; it
predicts no latent, so its rollouts carry only the cues a policy has (`PolicyPredictor`).

This file is the method's registration, read without torch; ``model.py`` builds, runs and
trains it (docs/baselines.md, "Adding a method", uses this folder as the worked example).
"""

from wavego.baselines.spec import BaselineSpec

SPEC = BaselineSpec(name="action_only", label="Action-only control", order=1,
                    terms=frozenset({"action", "mode"}))
