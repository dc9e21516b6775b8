"""The clocks the live plan controller can run on (a module of its own, so that the
command line can offer them without loading the controller)."""

from __future__ import annotations

from enum import Enum


class Clock(str, Enum):
    VIRTUAL = "virtual"
    """Time moves only through the world's messages: runs are deterministic and fast."""
    WALL = "wall"
    """Seconds since the start, scaled; the controller dispatches on its own timers."""
