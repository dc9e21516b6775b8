"""A noisy sensor of the agents' state, and the controller's filter of its readings.

**The sensor** (the world's side) reads a human's whole state (knowledge,
motivation, capacity at each location) when that state changes and every
``period`` time units. A reading is each true value plus Gaussian noise of
standard deviation ``sigma``, rounded to a multiple of ``resolution`` (0: not
rounded), clipped to [0, max_cost] as every state report is. It
arrives ``delay`` time units later, or, with probability ``drop``, never. The
sensor draws from its own generator, seeded from the run's seed, so the
world's outcome draws are the same with or without it.

**The filter** (the controller's side) keeps, per component, an estimate:
the mean of the readings since the last detected change (the nominal value
counts as one). A reading further from the estimate than ``Z`` times the
prediction's standard deviation is a change: the estimate restarts from it.
The planner uses the estimates, and a replan is due when an estimate has
moved from the value the current plan was made with by more than ``Z``
standard errors of the estimate, and never by less than one ``sigma`` (the
hysteresis): jitter alone does not replan, a persistent shift does. With
``sigma`` 0 and no delay or drops the filter's estimate is the latest
reading, the true state, and every change replans as perfect sensing does.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from hrcplan.scenario import AgentState, StateModel
from hrcplan.sensing import SensorModel
from hrcplan.timeline import Change

Z = 4.0
"""How many standard deviations make a change (or a replan): 4, not 3, because
one reading tests every component of every agent at once."""

Key = tuple[str, str | None]
"""A component, and for capacity its location."""


def keys(locations: Sequence[str]) -> tuple[Key, ...]:
    return (("knowledge", None), ("motivation", None),
            *(("capacity", loc) for loc in locations))


def component_value(state: AgentState, component: str, location: str | None) -> float:
    """One component of a state (capacity at ``location``; None: its default)."""
    if component == "knowledge":
        return state.knowledge
    if component == "motivation":
        return state.motivation
    return state.capacity_at(location) if location else state.capacity_default


def value_of(state: AgentState, key: Key) -> float:
    return component_value(state, *key)


@dataclass(frozen=True)
class Reading:
    """What the sensor says about one agent's state, and when the controller hears it."""

    time: float
    agent: str
    values: tuple[tuple[Key, float], ...]

    @classmethod
    def of(cls, agent: str, time: float, changes: Iterable[Change],
           locations: Sequence[str]) -> Reading:
        """A state report as a reading; capacity everywhere is capacity at each location."""
        values: list[tuple[Key, float]] = []
        for change in changes:
            if change.component == "capacity" and change.location is None:
                values += [(("capacity", loc), change.value) for loc in locations]
            else:
                values.append(((change.component, change.location), change.value))
        return cls(time, agent, tuple(values))


class Sensor:
    """The sensor of one run: ``read`` the true state, get a Reading (or None: dropped)."""

    def __init__(self, model: SensorModel, locations: Sequence[str], seed: int,
                 max_cost: float) -> None:
        self.model, self.keys, self.max_cost = model, keys(locations), max_cost
        self.rng = random.Random(f"sensor/{seed}")

    def read(self, time: float, agent: str, state: AgentState) -> Reading | None:
        model = self.model
        values = []
        for key in self.keys:
            value = value_of(state, key)
            if model.sigma > 0:
                value += self.rng.gauss(0.0, model.sigma)
            if model.resolution > 0:
                value = round(value / model.resolution) * model.resolution
            value = min(max(value, 0.0), self.max_cost)
            values.append((key, round(value, 6) + 0.0))
        if model.drop > 0 and self.rng.random() < model.drop:
            return None
        return Reading(time + model.delay, agent, tuple(values))


@dataclass
class _Track:
    estimate: float
    count: int
    planned: float


class ReadingFilter:
    """The controller's estimates of each human's state from a sensor's readings."""

    def __init__(self, nominal: StateModel, humans: Sequence[str], locations: Sequence[str],
                 model: SensorModel) -> None:
        self.nominal, self.model, self.locations = nominal, model, tuple(locations)
        self.tracks = {(h, key): _Track(value_of(nominal.of(h), key), 1,
                                        value_of(nominal.of(h), key))
                       for h in sorted(humans) for key in keys(locations)}

    def add(self, reading: Reading) -> None:
        """Take one reading into the estimates."""
        spread = self.model.spread
        for key, value in reading.values:
            track = self.tracks.get((reading.agent, key))
            if track is None:
                continue
            if abs(value - track.estimate) > Z * spread * math.sqrt(1 + 1 / track.count):
                track.estimate, track.count = value, 1
            else:
                track.estimate = (track.estimate * track.count + value) / (track.count + 1)
                track.count += 1

    def expect(self, agent: str, key: Key, value: float) -> None:
        """An action the controller dispatched set this value (an interaction that
        succeeded): the estimate starts from it, and the plan expected it."""
        track = self.tracks.get((agent, key))
        if track is not None:
            track.estimate, track.count = value, 1
            track.planned = self._value(track)

    def _value(self, track: _Track) -> float:
        top = self.nominal.max_cost
        return round(min(max(track.estimate, 0.0), top), 2) + 0.0

    def state(self) -> StateModel:
        """The state to plan with: the nominal one, each human's by the estimates."""
        model = self.nominal
        for human in sorted({h for h, _ in self.tracks}):
            state = self.nominal.of(human)
            for key in keys(self.locations):
                component, location = key
                state = state.with_component(component, self._value(self.tracks[(human, key)]),
                                             location)
            model = model.with_agent(human, state)
        return model

    def plan_made(self) -> None:
        """The reference of the trigger: the values the current plan was made with."""
        for track in self.tracks.values():
            track.planned = self._value(track)

    def trigger(self) -> str | None:
        """Why the estimates call for a replan (None: they do not)."""
        spread = self.model.spread
        for (human, (component, location)), track in self.tracks.items():
            band = spread * max(Z / math.sqrt(track.count), 1.0)
            value = self._value(track)
            if abs(value - track.planned) > band:
                where = f" at {location}" if location else ""
                return f"sensed: {human} {component}{where} {track.planned:g} -> {value:g}"
        return None
