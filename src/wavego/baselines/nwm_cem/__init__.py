"""NWM + CEM: an action-conditioned latent world model (`nwm`) and cross-entropy-method
planning toward the goal image's latent (`cem`, `predictor`).

It proposes no actions itself: per call the planner searches H-step drive sequences whose
predicted latents approach the goal's. Its measured compute per call is applied as its
simulated latency (``measured_latency``), so a slow planner waits longer in the loop. In the
route setting it plans toward the next route node's image (``route_subgoal``,
`wavego.baselines.subgoal`), the subgoal a topological map gives a goal-image planner.
"""

from wavego.baselines.spec import BaselineSpec

SPEC = BaselineSpec(name="nwm_cem", label="NWM + CEM", order=2,
                    terms=frozenset({"future", "variance"}), measured_latency=True,
                    route_subgoal=True)
