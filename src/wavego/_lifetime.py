"""Worker processes that end when the process that started them ends.

A `wavego reproduce` (or a collection, a calibration sweep) killed with SIGTERM or SIGKILL
does not run its clean-up, and its ``spawn`` workers would go on: each finishes the episode
it holds and writes it into the run folder — after the user may have restarted the job with
other code, whose resumed folder then holds rows of the old. `die_with_parent`, run first in
every worker, asks the kernel (Linux ``prctl(PR_SET_PDEATHSIG)``) to send the worker SIGTERM
the moment its parent exits, however it exits; elsewhere it does nothing and says so.

Every pool of this package starts its workers through `parent_bound` (the pool's
``initializer`` and ``initargs``), which records the parent's pid at pool creation, so a
worker whose parent died before the request was armed exits at once too.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
from collections.abc import Callable
from typing import Any

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent: int) -> bool:
    """Arm SIGTERM for this process on its parent's exit; True when armed (Linux).

    Exits at once when the parent is no longer ``parent`` (it died before this ran)."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return False
    if os.getppid() != parent:
        os._exit(1)
    return True


def _bound(parent: int, init: Callable[[], None] | None) -> None:
    die_with_parent(parent)
    if init is not None:
        init()


def parent_bound(init: Callable[[], None] | None = None) -> dict[str, Any]:
    """``initializer`` and ``initargs`` for a pool whose workers die with this process,
    then run ``init`` (a picklable module-level function) if given."""
    return {"initializer": _bound, "initargs": (os.getpid(), init)}
