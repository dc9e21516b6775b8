"""Linux's prctl(2) for the processes hrcplan starts: children that die with their
parent, and a subreaper that collects what planners leave behind. A module of its
own, so that the command line sets them up without loading the planners."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable

LINUX = sys.platform.startswith("linux")
_adopting = False
"""This process is a subreaper (become_subreaper): its new children are leftovers."""
PR_SET_PDEATHSIG = 1
PR_SET_CHILD_SUBREAPER = 36


def prctl(option: int, value: int) -> None:
    """Linux's prctl(2), where it exists; elsewhere nothing."""
    call = available()
    if call is not None:
        call(option, value, 0, 0, 0)


@functools.cache
def available() -> Callable[..., int] | None:
    """The prctl function (None: not on this system)."""
    # Looked up once, in the parent: a planner's process calls it between fork and exec.
    if not LINUX:
        return None
    import ctypes

    try:
        function: Callable[..., int] = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    return function


def become_subreaper() -> None:
    """Have processes that planners leave behind in sessions of their own become this
    process's children rather than init's, so that run_process can end them (Linux).
    For processes hrcplan owns (the command, sweep workers), not for a library's host,
    which would collect their remains, and whose own children (another thread's, a
    Dask worker's) must be left alone."""
    global _adopting
    prctl(PR_SET_CHILD_SUBREAPER, 1)
    _adopting = available() is not None


def adopting() -> bool:
    """Whether this process collects what its planners leave behind (a subreaper)."""
    return _adopting


