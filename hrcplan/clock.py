"""The clocks the live plan controller can run on, and its ways of dispatching (a module
of its own, so that the command line can offer them without loading the controller)."""

from __future__ import annotations

import time
from enum import Enum


class Clock(str, Enum):
    VIRTUAL = "virtual"
    """Time moves only through the world's messages: runs are deterministic and fast."""
    WALL = "wall"
    """Seconds since the start, scaled; the controller dispatches on its own timers."""


class DispatchMode(str, Enum):
    """When the controller starts a plan's action (hrcplan.dispatch)."""

    LINKS = "links"
    """When its predecessors are done and its earliest consistent time has come."""
    TIME = "time"
    """At its planned time, or once its agent is free (the paper's literal timetable)."""


ON_TIME_S = 0.05
"""Wall time by which a ``done`` may come after an action's planned end and still be on
time: a busy computer wakes up, and a bridge answers, that much late without anyone
being late."""


class WallClock:
    """Time units since the first reading: seconds times ``scale``."""

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = scale
        self.began: float | None = None

    def __call__(self) -> float:
        if self.began is None:
            self.began = time.monotonic()
        return (time.monotonic() - self.began) * self.scale

    def on_time(self) -> float:
        """How much later than planned an action may end and still be on time, in time
        units (ON_TIME_S of wall time)."""
        return ON_TIME_S * self.scale

    def least_margin(self, units: float, seconds: float) -> float:
        """``units`` of time, or ``seconds`` of the wall, whichever is longer, in time units."""
        return max(units, seconds * self.scale)
