"""The teach run: recording a prior traversal of an episode's scene as its route memory.

The route itself and localisation on it (`wavego.route`) need numpy alone, so they run on a
robot computer; recording one needs the simulator and the noisy expert, so it lives here,
above `wavego.sim` and below `wavego.predictor` (whose training data carries the route).
`RouteCache` makes routes on demand and keeps them.
"""

from wavego.teach.cache import RouteCache, RouteCacheWarning
from wavego.teach.record import record_route

__all__ = ["RouteCache", "RouteCacheWarning", "record_route"]
