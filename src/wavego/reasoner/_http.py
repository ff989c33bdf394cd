"""One HTTP exchange with an OpenAI-compatible server, standard library only (http.client).

A fresh connection per request (``Connection: close``): no pooled socket can carry a stale
state from a failed attempt into the next one. Every failure is mapped to a `TransportError`
with a kind and whether a retry may help; its message never holds request headers (the API
key travels only in the ``Authorization`` header) nor URL credentials.

The timeout of `request` is a hard bound on the whole exchange: connect, send, the status
line and headers, and the body. Every read of the response goes through `_DeadlineReader`,
which shrinks the socket timeout to what is left before each ``recv``, so a server sending
its headers one byte at a time cannot stretch the exchange (a socket timeout alone bounds
each read, not their sum). Name resolution is not bounded (give a numeric host to rule it
out). Bodies are parsed by `wavego._json.loads`: nesting depth and integer size are bounded
before the parser runs.
"""

from __future__ import annotations

import http.client
import io
import socket
import time
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from wavego import _json
from wavego.errors import ConfigError

RETRYABLE_STATUS = frozenset({408, 409, 425, 429, 500, 502, 503, 504})


@dataclass(frozen=True)
class Endpoint:
    """A parsed base URL such as ``http://127.0.0.1:8000/v1`` (no credentials kept)."""

    scheme: str
    host: str
    port: int
    prefix: str  # path prefix without a trailing slash, e.g. "/v1"

    @staticmethod
    def parse(url: str) -> Endpoint:
        if not isinstance(url, str) or not url:
            raise ConfigError("base_url", url, "must be a non-empty http(s) URL")
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ConfigError("base_url", redact_url(url), "must be an http:// or https:// URL")
        if parts.username or parts.password:
            raise ConfigError("base_url", redact_url(url),
                              "must not carry credentials; use the API-key variable")
        if parts.query or parts.fragment:
            raise ConfigError("base_url", redact_url(url), "must not have a query or fragment")
        try:
            port = parts.port or (443 if parts.scheme == "https" else 80)
        except ValueError:
            raise ConfigError("base_url", redact_url(url), "has an invalid port") from None
        return Endpoint(parts.scheme, parts.hostname, port, parts.path.rstrip("/"))

    def url(self, path: str) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}://{host}:{self.port}{self.prefix}{path}"


def redact_url(url: object) -> str:
    """``url`` as text with any ``user:password@`` and query string removed."""
    text = str(url)
    try:
        parts = urlsplit(text)
    except ValueError:
        return "<unparsable url>"
    host = parts.hostname or ""
    netloc = host if parts.port is None else f"{host}:{parts.port}"
    return f"{parts.scheme}://{netloc}{parts.path}" if parts.scheme else "<not a url>"


class TransportError(Exception):
    """The exchange failed before a complete HTTP response was read."""

    def __init__(self, kind: str, detail: str, *, retryable: bool) -> None:
        self.kind = kind  # connection | timeout | truncated | too_large | protocol
        self.detail = detail
        self.retryable = retryable
        super().__init__(f"{kind}: {detail}")


@dataclass(frozen=True)
class Reply:
    status: int
    body: bytes

    def json(self) -> Any:
        """The body parsed as strict JSON (no NaN/Infinity, no duplicate keys, bounded
        nesting and integers); raises ValueError (`wavego._json.JsonError`)."""
        return strict_json(self.body)


def strict_json(text: str | bytes) -> Any:
    """Parse one JSON document: no NaN/Infinity, no duplicate keys, nothing around it, at
    most `wavego._json.MAX_DEPTH` levels deep; raises `wavego._json.JsonError`."""
    return _json.loads(text, strict=True)


def _tighten(sock: socket.socket, until: float) -> None:
    """Shrink the socket timeout to what is left of the exchange; `TimeoutError` once none
    is left (what a socket read past its timeout raises; `request` maps it)."""
    left = until - time.monotonic()
    if left <= 0:
        raise TimeoutError("the exchange ran out of time")
    sock.settimeout(left)


class _DeadlineReader(io.RawIOBase):
    """The response side of a socket, every ``recv`` bounded by what is left of the exchange
    (the socket file http.client would read, re-timed before each read)."""

    def __init__(self, sock: socket.socket, until: float) -> None:
        super().__init__()
        self._sock = sock
        self._raw = sock.makefile("rb", buffering=0)  # holds a reference: survives conn.close
        self._until = until

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int | None:
        _tighten(self._sock, self._until)
        return self._raw.readinto(buffer)

    def close(self) -> None:
        self._raw.close()
        super().close()


def _response_class(until: float) -> type[http.client.HTTPResponse]:
    class _Response(http.client.HTTPResponse):
        def __init__(self, sock: socket.socket, debuglevel: int = 0, method: str | None = None,
                     url: str | None = None) -> None:
            super().__init__(sock, debuglevel, method, url)
            self.fp.close()  # http.client's own socket file: replaced by the bounded one
            self.fp = io.BufferedReader(_DeadlineReader(sock, until))

    return _Response


def _read_body(resp: http.client.HTTPResponse, max_bytes: int) -> bytes:
    declared = resp.getheader("Content-Length")
    if declared is not None and declared.isdigit() and int(declared) > max_bytes:
        raise TransportError("too_large", f"Content-Length {declared} > {max_bytes} bytes",
                             retryable=False)
    chunks: list[bytes] = []
    total = 0
    while True:
        # one socket read at a time (a dribbling server cannot stretch the exchange past its
        # timeout: each read is bounded by what is left, `_DeadlineReader`)
        piece = resp.read1(65536)
        if not piece:
            break
        total += len(piece)
        if total > max_bytes:
            raise TransportError("too_large", f"body exceeds {max_bytes} bytes", retryable=False)
        chunks.append(piece)
    if declared is not None and declared.isdigit() and total < int(declared):
        raise TransportError("truncated", f"body ended after {total} of {declared} bytes",
                             retryable=False)
    return b"".join(chunks)


def request(endpoint: Endpoint, method: str, path: str, body: bytes | None,
            headers: dict[str, str], timeout: float, max_bytes: int) -> Reply:
    """One request; ``timeout`` (seconds) bounds the whole exchange: connect, send, the
    status line and headers, and every read of the body, together."""
    until = time.monotonic() + timeout
    cls = http.client.HTTPSConnection if endpoint.scheme == "https" else http.client.HTTPConnection
    conn = cls(endpoint.host, endpoint.port, timeout=timeout)
    conn.response_class = _response_class(until)
    where = endpoint.url(path)
    try:
        conn.connect()
        if conn.sock is None:  # connect() always sets it; keeps the type checker honest
            raise TransportError("connection", f"cannot reach {where}", retryable=True)
        _tighten(conn.sock, until)  # the send gets what the connect left
        conn.request(method, endpoint.prefix + path, body=body, headers=headers)
        resp = conn.getresponse()
        return Reply(resp.status, _read_body(resp, max_bytes))
    except TransportError:
        raise
    except TimeoutError:
        raise TransportError("timeout", f"no answer from {where} within {timeout:.3f} s",
                             retryable=True) from None
    except http.client.IncompleteRead as err:
        raise TransportError("truncated", f"body ended after {len(err.partial)} bytes",
                             retryable=False) from None
    except http.client.RemoteDisconnected:
        raise TransportError("connection", f"{where} closed the connection without answering",
                             retryable=True) from None
    except http.client.HTTPException as err:
        raise TransportError("protocol", f"{type(err).__name__} from {where}",
                             retryable=False) from None
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise TransportError("connection", f"cannot reach {where}: {reason}",
                             retryable=True) from None
    finally:
        conn.close()
