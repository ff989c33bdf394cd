"""The controller thread's OS scheduling: a real-time policy while the loop runs.

Under Linux's normal policy (``SCHED_OTHER``) a thread woken by its timer waits for a core
behind every other runnable thread: on a 2-core computer running the served simulator, the
predictor and the middleware, the 50 Hz tick then starts milliseconds late. Under
``SCHED_FIFO`` it preempts them at once. `realtime` gives the calling thread that policy for
the length of a ``with`` block (what `run_ticks` does with its ``rt_priority``; 50 is
ros2_control's default) and restores the old one after. Threads started from inside inherit
the policy, so `normal_policy` (every `Worker`'s initializer) puts a worker back under the
normal one: the predictor and the reasoner never compete with the tick.

Without the permission (no ``CAP_SYS_NICE`` or ``RLIMIT_RTPRIO``) or off Linux nothing
changes and the `Grant` says why; the loop runs as before.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from wavego.errors import ConfigError

PRIORITY_RANGE = (1, 99)  # SCHED_FIFO priorities on Linux


@dataclass(frozen=True)
class Grant:
    """Whether the real-time policy was asked for and given, and if not, why."""

    requested: int | None  # SCHED_FIFO priority asked for; None: not asked
    granted: bool
    reason: str = ""  # why not ("" when granted)


NOT_REQUESTED = Grant(None, False, "not requested")


def check_priority(priority: object) -> int:
    """``priority`` if it is a SCHED_FIFO priority, else a ConfigError naming it."""
    low, high = PRIORITY_RANGE
    if isinstance(priority, bool) or not isinstance(priority, int) or not (
            low <= priority <= high):
        raise ConfigError("rt_priority", priority, f"must be an integer in [{low}, {high}]")
    return priority


@contextmanager
def realtime(priority: int | None) -> Iterator[Grant]:
    """The calling thread under ``SCHED_FIFO`` at ``priority`` inside the block (when the OS
    allows it), its old policy after; ``priority=None`` changes nothing."""
    if priority is None:
        yield NOT_REQUESTED
        return
    prio = check_priority(priority)
    if not hasattr(os, "sched_setscheduler"):
        yield Grant(prio, False, "this platform has no sched_setscheduler")
        return
    old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except OSError as err:  # EPERM without CAP_SYS_NICE / RLIMIT_RTPRIO
        yield Grant(prio, False, f"SCHED_FIFO refused: {err.strerror or err}")
        return
    try:
        yield Grant(prio, True)
    finally:
        os.sched_setscheduler(0, old_policy, old_param)


def normal_policy() -> None:
    """Put the calling thread under the normal policy if it inherited another (a worker
    started by a real-time tick thread)."""
    if hasattr(os, "sched_getscheduler") and os.sched_getscheduler(0) != os.SCHED_OTHER:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
