"""Bounded JSON parsing of untrusted text: every file and network answer the package reads.

`json.loads` can fail on hostile text with more than `json.JSONDecodeError`: deep nesting
(100,000 ``[``) raises `RecursionError`, an integer of more than 4,300 digits raises a bare
`ValueError`, and a huge document takes memory in proportion. `loads` checks the size and the
nesting depth *before* parsing, refuses integers of more than `MAX_INT_DIGITS` digits while
parsing, and turns every failure into `JsonError` (a `ValueError` carrying the reason), which
each reader maps to its own typed error naming the file, line or field.

Limits: `MAX_DEPTH` levels of ``[``/``{`` (the package's own files nest at most 5 deep),
``max_chars`` characters when the caller gives a bound. ``strict`` also refuses the
non-standard constants NaN/Infinity and duplicate keys (a served model's answer).
"""

from __future__ import annotations

import json
import re
from typing import Any

MAX_DEPTH = 64
MAX_INT_DIGITS = 100  # a seed is 19 digits; nothing the package reads needs more

# a string (through its closing quote, or to the end when unterminated) or one bracket: the
# scan consumes each character once, so it is linear in the text however the quotes fall
_TOKEN = re.compile(r'"(?:[^"\\]+|\\.)*"?|[\[\]{}]', re.DOTALL)
_OPEN = frozenset("[{")


class JsonError(ValueError):
    """Text that is not one acceptable JSON document; ``str()`` says why."""


def check_depth(text: str, limit: int = MAX_DEPTH) -> None:
    """`JsonError` when ``[``/``{`` outside strings nest more than ``limit`` levels deep (the
    scan stops there)."""
    if text.count("[") + text.count("{") <= limit:  # cannot nest deeper than it opens
        return
    depth = 0
    for match in _TOKEN.finditer(text):
        token = match.group()
        if token in _OPEN:
            depth += 1
            if depth > limit:
                raise JsonError(f"nested more than {limit} levels deep")
        elif token in ("]", "}"):
            depth -= 1


def _int(digits: str) -> int:
    count = len(digits.lstrip("-"))
    if count > MAX_INT_DIGITS:
        raise JsonError(f"an integer of {count} digits (at most {MAX_INT_DIGITS})")
    return int(digits)


def _reject_constant(name: str) -> Any:
    raise JsonError(f"non-standard JSON constant {name}")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise JsonError(f"duplicate key {key!r}")
        out[key] = value
    return out


def loads(text: str | bytes, *, strict: bool = False, max_depth: int = MAX_DEPTH,
          max_chars: int | None = None) -> Any:
    """The one JSON document in ``text`` (bytes must be UTF-8); `JsonError` otherwise."""
    if isinstance(text, bytes | bytearray):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as e:
            raise JsonError(f"not UTF-8: {e.reason} at byte {e.start}") from None
    if max_chars is not None and len(text) > max_chars:
        raise JsonError(f"{len(text)} characters, more than the {max_chars} allowed")
    check_depth(text, max_depth)
    try:
        if strict:
            return json.loads(text, parse_int=_int, parse_constant=_reject_constant,
                              object_pairs_hook=_unique_keys)
        return json.loads(text, parse_int=_int)
    except JsonError:
        raise
    except RecursionError:  # unreachable after the depth check; kept as a last guard
        raise JsonError("nested too deeply") from None
    except ValueError as e:  # JSONDecodeError, or an int the interpreter will not convert
        raise JsonError(f"malformed JSON: {e}") from None
