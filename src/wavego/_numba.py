"""Numba, where it is installed: found without importing it, loops compiled on first use.

Compiled loops in this package (`wavego.executor._kernels`, `wavego.route._icp_kernels`)
each keep a numpy reference that gives the same answer bit for bit, and run that reference
where numba is not installed (it is a dependency; a robot computer running the executor
alone may leave it out). Compilation uses no fastmath (no
reassociation, no fused multiply-adds) and caches on disk next to the source file where that
is writable, so only the first call on a machine compiles (seconds).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import Any

_jit: dict[Callable[..., Any], Callable[..., Any]] = {}  # by the Python function


def available() -> bool:
    """Whether numba is installed (found, not imported: importing it costs about a second)."""
    try:
        return importlib.util.find_spec("numba") is not None
    except ImportError:  # an import hook that refuses it
        return False


def compiled(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` compiled by numba (or loaded from its on-disk cache) on first use, so that
    importing the module that defines it stays cheap."""
    out = _jit.get(fn)
    if out is None:
        import numba

        out = numba.njit(cache=True, nogil=True, fastmath=False)(fn)
        _jit[fn] = out
    return out
