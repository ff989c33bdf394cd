"""The VLM API key: held so no repr shows it, scrubbed from anything a server echoes back,
and a warning when it would travel in clear text.

Scrubbing runs on the *whole* text before anything is cut to length: a message truncated
first could end in the middle of the key (``…Bearer sk-AUDIT-SECR``), and that prefix no
longer matches the key. `scrub` removes the key, any run of at least `MIN_PREFIX` of its
leading characters (a server that cut the echo itself), and every ``Bearer <token>``.
"""

from __future__ import annotations

import ipaddress
import re
import warnings
from typing import Any

SECRET = "<secret>"
MIN_PREFIX = 8  # leading characters of the key that count as the key when echoed alone
_BEARER = re.compile(r"(Bearer\s+)\S+", re.IGNORECASE)
_WARNED: set[tuple[str, int]] = set()  # endpoints already warned about (once per process)


class Secret:
    """Holds the API key; its repr and str never show it."""

    __slots__ = ("_value",)

    def __init__(self, value: str) -> None:
        self._value = value

    def reveal(self) -> str:
        return self._value

    def __repr__(self) -> str:
        return SECRET

    __str__ = __repr__


def scrub_text(text: str, key: str | None) -> str:
    """``text`` with the key, its echoed prefixes and every bearer token blanked out."""
    if key:
        text = text.replace(key, SECRET)
        if len(key) > MIN_PREFIX:
            stem = key[:MIN_PREFIX]
            at = text.find(stem)
            while at >= 0:
                n = MIN_PREFIX
                while n < len(key) and at + n < len(text) and text[at + n] == key[n]:
                    n += 1
                text = text[:at] + SECRET + text[at + n:]
                at = text.find(stem, at + len(SECRET))
    return _BEARER.sub(r"\g<1>" + SECRET, text)


def scrub(value: Any, key: str | None) -> Any:
    """``value`` with the key scrubbed: a string directly; a container (a server's JSON put
    in an error) as its scrubbed repr when the repr would show a key or a bearer token."""
    if isinstance(value, str):
        return scrub_text(value, key)
    if value is None or isinstance(value, bool | int | float):
        return value
    text = repr(value)
    clean = scrub_text(text, key)
    return value if clean == text else clean


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 and ``localhost`` (and its subdomains)."""
    name = host.strip("[]").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


class InsecureKeyWarning(UserWarning):
    """An API key is about to be sent over plain http:// to a host that is not loopback."""


def warn_if_plaintext(scheme: str, host: str, port: int) -> bool:
    """Warn (once per endpoint and process) that a key would cross the network unencrypted;
    returns whether this call warned."""
    if scheme != "http" or is_loopback(host) or (host, port) in _WARNED:
        return False
    _WARNED.add((host, port))
    warnings.warn(f"the VLM API key is sent over plain http:// to {host}:{port}, which is not "
                  f"loopback: anyone on the path can read it; use https:// (or a loopback "
                  f"tunnel)", InsecureKeyWarning, stacklevel=3)
    return True
