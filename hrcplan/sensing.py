"""How the controller learns the agents' state: the modes, and the noisy sensor's model.

Kept apart, and light, so that the command line can offer them without
importing the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum


class Sensing(str, Enum):
    """How the controller learns the agents' state (the manual: docs/controller.md)."""

    PERFECT = "perfect"
    """The true state, the paper's assumption (the model on)."""
    NONE = "none"
    """The nominal state always (the baseline, ``--no-model``)."""
    ESTIMATED = "estimated"
    """A belief from the outcomes of the dispatched actions (hrcplan.estimator)."""
    NOISY = "noisy"
    """The true state through a sensor (hrcplan.sensor)."""


@dataclass(frozen=True)
class SensorModel:
    """The noise model; the defaults are the manual's "default sensor" (docs/controller.md)."""

    sigma: float = 1.0
    resolution: float = 1.0
    delay: float = 5.0
    drop: float = 0.1
    period: float = 10.0

    def __post_init__(self) -> None:
        for name in ("sigma", "resolution", "delay", "period"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"sensor {name} must be a number, 0 or more")
        if not 0.0 <= self.drop < 1.0:
            raise ValueError("sensor drop is a probability, in [0, 1)")

    @property
    def spread(self) -> float:
        """The standard deviation of one reading's error: noise and rounding; 0 for a
        noise-free sensor (rounding then only rounds, and whole values stay exact)."""
        if self.sigma == 0:
            return 0.0
        return math.sqrt(self.sigma ** 2 + self.resolution ** 2 / 12)

    def describe(self) -> str:
        return (f"sigma {self.sigma:g}, resolution {self.resolution:g}, delay "
                f"{self.delay:g}, drop {self.drop:g}, period {self.period:g}")


def sensing_of(model: bool, sensing: str | None) -> Sensing:
    """The sensing named, or else perfect with the model and none without."""
    if sensing is not None:
        return Sensing(sensing)
    return Sensing.PERFECT if model else Sensing.NONE
