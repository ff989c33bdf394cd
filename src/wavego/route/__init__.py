"""Route memory: a prior traversal of each episode as the paper's "next subgoal".

How image-goal navigation is deployed in the field (ViNT/NoMaD topological maps, visual
teach-and-repeat): a teach run leaves a chain of nodes (image, pose in its odometry frame,
required mode; the goal image last), and the robot localises on it from its own drifting
odometry. `Route` and `RouteTracker` need numpy only; recording (`wavego.teach.record`) and
the cache (`wavego.teach.cache`) need the simulator and are imported from their modules.
"""

from wavego.route.memory import DEFAULT_ROUTE, Route, RouteConfig, RouteNode, RouteStats

__all__ = ["DEFAULT_ROUTE", "Route", "RouteConfig", "RouteNode", "RouteStats"]
