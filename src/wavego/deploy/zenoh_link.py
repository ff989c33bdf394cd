"""A Zenoh session that stays where it is told: loopback unless an endpoint says otherwise.

Zenoh discovers peers by UDP multicast by default. Every session opened here sets
``scouting/multicast/enabled = false`` and ``scouting/gossip/enabled = false`` *before* it
opens, listens only on the endpoint given (the served robot) or on nothing (the deploy
side), and connects only to the endpoint given. The default endpoint is
``tcp/127.0.0.1:7447``; a real robot's address is the user's explicit ``--endpoint``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from wavego.errors import ConfigError, WaveGoError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
_ENDPOINT = re.compile(r"^tcp/(?P<host>[0-9A-Za-z.\-]+|\[[0-9a-fA-F:]+\]):(?P<port>\d{1,5})$")


class PlantUnavailable(WaveGoError, RuntimeError):
    """No robot answered: the sensor streams named did not arrive in time."""


@dataclass(frozen=True)
class ZenohLink:
    """Where the served robot listens and the deploy side connects; the ROS domain id."""

    endpoint: str = DEFAULT_ENDPOINT
    domain: int = 0

    def __post_init__(self) -> None:
        m = _ENDPOINT.match(self.endpoint)
        if m is None or not 0 < int(m["port"]) < 65536:
            raise ConfigError("endpoint", self.endpoint, "must be tcp/HOST:PORT, e.g. "
                              f"{DEFAULT_ENDPOINT}")
        if isinstance(self.domain, bool) or not isinstance(self.domain, int) or not (
                0 <= self.domain <= 232):
            raise ConfigError("domain", self.domain, "must be a ROS domain id in 0..232")

    def config(self, *, listen: bool) -> Any:
        """The session configuration: peer mode, no scouting, this endpoint only."""
        import zenoh

        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("peer"))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        ep = json.dumps([self.endpoint])
        conf.insert_json5("listen/endpoints", ep if listen else "[]")
        conf.insert_json5("connect/endpoints", "[]" if listen else ep)
        return conf

    def open(self, *, listen: bool) -> Any:
        """An open zenoh session (the caller closes it)."""
        try:
            import zenoh
        except ImportError as err:  # pragma: no cover - the extra is not installed
            raise ImportError("the ROS 2 plant needs the ros2 extra: "
                              "pip install -e '.[ros2]'") from err
        try:
            return zenoh.open(self.config(listen=listen))
        except Exception as err:  # zenoh raises its own ZError: name the endpoint
            raise PlantUnavailable(f"zenoh could not {'listen on' if listen else 'connect to'} "
                                   f"{self.endpoint}: {err}") from err
