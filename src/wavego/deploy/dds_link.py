"""A CycloneDDS domain that stays where it is told: loopback unless ``--iface`` says otherwise.

DDS discovers peers by UDP multicast by default (SPDP on 239.255.0.1). Every domain
created here gets an explicit XML configuration string *before* its first participant
exists, so the environment (``CYCLONEDDS_URI``) is never read:

- on ``lo`` (the default): the loopback interface only, ``AllowMulticast`` false, and
  127.0.0.1 as the only discovery peer (unicast SPDP to the participant-index ports), so
  nothing is sent to any other address, multicast included;
- on another interface (a robot, named explicitly by the user with ``--iface``): that
  interface only, with multicast discovery on it, as the Unitree SDK configures itself, and
  any ``peers`` given.

`DdsNode` is one participant with typed writers and listener-driven readers.
"""

from __future__ import annotations

import contextlib
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from wavego.errors import ConfigError

LOOPBACK = "lo"
_IFACE = re.compile(r"^[A-Za-z0-9_.:\-]{1,15}$")
_ADDR = re.compile(r"^[0-9]{1,3}(\.[0-9]{1,3}){3}$")
_MAX_PARTICIPANTS = 9  # participant indices 0..9 on one host: ports a peer list can reach


@dataclass(frozen=True)
class DdsLink:
    """The network interface, the DDS domain id and (off loopback) extra unicast peers."""

    iface: str = LOOPBACK
    domain: int = 0
    peers: tuple[str, ...] = ()
    trace: str | None = None  # a file for CycloneDDS's configuration trace (tests read it)

    def __post_init__(self) -> None:
        if not isinstance(self.iface, str) or not _IFACE.match(self.iface):
            raise ConfigError("iface", self.iface, "must be a network interface name, e.g. lo")
        if isinstance(self.domain, bool) or not isinstance(self.domain, int) or not (
                0 <= self.domain <= 230):
            raise ConfigError("domain", self.domain, "must be a DDS domain id in 0..230")
        for peer in self.peers:
            if not _ADDR.match(peer):
                raise ConfigError("peers", peer, "must be IPv4 addresses")
        if self.iface == LOOPBACK and any(p != "127.0.0.1" for p in self.peers):
            raise ConfigError("peers", self.peers, "on lo the only peer is 127.0.0.1")
        if self.trace is not None and any(c in self.trace for c in "<>&\"'"):
            raise ConfigError("trace", self.trace, "must be a plain file path")

    @property
    def loopback(self) -> bool:
        return self.iface == LOOPBACK

    def xml(self) -> str:
        """The CycloneDDS configuration of this link (see the module doc)."""
        peers = ("127.0.0.1",) if self.loopback else self.peers
        peer_xml = "".join(f'<Peer Address="{p}"/>' for p in peers)
        multicast = "false" if self.loopback else "true"
        trace = (f"<Tracing><Verbosity>config</Verbosity><OutputFile>{self.trace}"
                 "</OutputFile></Tracing>") if self.trace else ""
        return ('<?xml version="1.0" encoding="UTF-8" ?><CycloneDDS><Domain Id="any">'
                f'<General><Interfaces><NetworkInterface name="{self.iface}"/></Interfaces>'
                f"<AllowMulticast>{multicast}</AllowMulticast></General>"
                "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
                f"<MaxAutoParticipantIndex>{_MAX_PARTICIPANTS}</MaxAutoParticipantIndex>"
                f"<Peers>{peer_xml}</Peers></Discovery>{trace}</Domain></CycloneDDS>")


_DOMAINS: dict[int, tuple[str, Any]] = {}  # one configured Domain per id in a process
_DOMAINS_LOCK = threading.Lock()


def _domain(link: DdsLink) -> None:
    """Create the domain with ``link``'s configuration once per process (before any
    participant of that id exists, so no default configuration is ever used)."""
    from cyclonedds.domain import Domain

    xml = link.xml()
    with _DOMAINS_LOCK:
        held = _DOMAINS.get(link.domain)
        if held is not None:
            if held[0] != xml:
                raise ConfigError("domain", link.domain, "is already configured in this "
                                  "process with another interface or peer list")
            return
        _DOMAINS[link.domain] = (xml, Domain(link.domain, xml))


class DdsNode:
    """One DomainParticipant on ``link``; writers and readers live as long as it does."""

    def __init__(self, link: DdsLink) -> None:
        try:
            from cyclonedds.domain import DomainParticipant
        except ImportError as err:  # pragma: no cover - the extra is not installed
            raise ImportError("the Unitree plant needs the unitree extra: "
                              "pip install -e '.[unitree]'") from err
        from wavego.deploy.zenoh_link import PlantUnavailable

        self.link = link
        try:
            _domain(link)
            self.participant = DomainParticipant(link.domain)
        except ConfigError:
            raise
        except Exception as err:  # DDSException: name the interface
            raise PlantUnavailable(f"CycloneDDS could not start on interface {link.iface!r} "
                                   f"(domain {link.domain}): {err}") from err
        self._topics: dict[str, Any] = {}
        self._keep: list[Any] = []
        self._closed = False

    def _topic(self, name: str, kind: type) -> Any:
        from cyclonedds.topic import Topic

        if name not in self._topics:
            self._topics[name] = Topic(self.participant, name, kind)
        return self._topics[name]

    def writer(self, name: str, kind: type) -> Callable[[Any], None]:
        """A function that writes a sample of ``kind`` on topic ``name`` (reliable, keep
        last 4: it matches a reader of either reliability)."""
        from cyclonedds.pub import DataWriter

        w = DataWriter(self.participant, self._topic(name, kind), _qos(writer=True))
        self._keep.append(w)
        return w.write

    def reader(self, name: str, kind: type, on_msg: Callable[[Any], None],
               on_bad: Callable[[str], None]) -> None:
        """Call ``on_msg`` with each sample on ``name`` (on CycloneDDS's thread); a sample
        that does not decode or whose handler raises is counted through ``on_bad``.
        Best effort, keep last 4: it matches a writer of either reliability."""
        from cyclonedds.core import Listener
        from cyclonedds.internal import InvalidSample
        from cyclonedds.sub import DataReader

        def available(reader: Any) -> None:
            try:
                samples = reader.take(N=64)
            except Exception as err:  # a sample that does not decode
                on_bad(f"{name}: {err!r}"[:200])
                return
            for s in samples:
                if isinstance(s, InvalidSample):  # an instance-state change (writer gone)
                    continue
                try:
                    on_msg(s)
                except Exception as err:  # a bad value is counted, never raised into DDS
                    on_bad(f"{name}: {err!r}"[:200])

        r = DataReader(self.participant, self._topic(name, kind), _qos(writer=False),
                       Listener(on_data_available=available))  # type: ignore[no-untyped-call]
        self._keep.append(r)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._keep.clear()
        self._topics.clear()
        with contextlib.suppress(Exception):
            self.participant.__del__()  # deletes the participant and everything under it


def _qos(*, writer: bool) -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    if writer:
        return Qos(Policy.Reliability.Reliable(duration(milliseconds=10)),
                   Policy.History.KeepLast(4))
    return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(4))
