"""The FutureNav-style auxiliary world model: a policy trained with a future-latent loss.

The action-only control's model with the auxiliary future-latent layer: ``wavego train
--method futurenav`` adds the joint model's L_future (ẑ_{t+j} against the EMA target
encoder's latents of the true future frames) and the variance hinge to the action and mode
terms, so the shared encoders are shaped by predicting the future. At inference the
auxiliary layer does not run — no rollout — and the predictor is a `PolicyPredictor`: the
action-only cues, disagreement 0, latent held.
"""

from wavego.baselines.spec import BaselineSpec

SPEC = BaselineSpec(name="futurenav", label="FutureNav-style auxiliary WM", order=3,
                    terms=frozenset({"action", "mode", "future", "variance"}))
