"""Agent state: its values, their changes, and their one shape in every input.

Per agent, knowledge and motivation and a capacity per location, each in
[0, max_cost]; 0 means fine and max_cost certain failure. Wherever state is
given (a scenario's ``state``, an agent-state file, a timeline's event, the
live protocol's ``state`` message) it is ``StateValues``: any of the three
components, capacity one number for everywhere or a map of locations with
``default`` for everywhere.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Annotated, Any

from pydantic import Discriminator, Field, PlainValidator, Tag, TypeAdapter, ValidationInfo

from hrcplan.inputs import (
    MAX_VALUE,
    MIN_MAGNITUDE,
    Document,
    Loc,
    Shape,
    between,
    cut,
    listing,
    number,
)

COMPONENTS = ("knowledge", "motivation", "capacity")
DEFAULT_MAX_COST = 10.0


@dataclass(frozen=True)
class AgentState:
    """How likely an agent is to fail: 0 = fine, max_cost = certain failure.

    ``capacity`` holds per-location values that override ``capacity_default``.
    """

    knowledge: float = 0.0
    motivation: float = 0.0
    capacity_default: float = 0.0
    capacity: tuple[tuple[str, float], ...] = ()

    def capacity_at(self, location: str) -> float:
        return dict(self.capacity).get(location, self.capacity_default)

    def capacities(self, locations: Iterable[str]) -> list[tuple[str, float]]:
        return [(loc, self.capacity_at(loc)) for loc in locations]

    def cost_at(self, location: str) -> float:
        """The agent-state part of the cost of an action at ``location``."""
        return self.knowledge + self.motivation + self.capacity_at(location)

    def with_component(self, component: str, value: float, location: str | None) -> AgentState:
        """A copy with one component changed (capacity at one location, or everywhere)."""
        if component not in COMPONENTS:
            raise ValueError(f"unknown state component {component!r}")
        if component == "knowledge":
            return replace(self, knowledge=value)
        if component == "motivation":
            return replace(self, motivation=value)
        if location is None:
            return replace(self, capacity_default=value, capacity=())
        overrides = dict(self.capacity)
        overrides[location] = value
        return replace(self, capacity=tuple(sorted(overrides.items())))


@dataclass(frozen=True)
class StateModel:
    """The agent state of every agent; agents not listed are at 0 everywhere."""

    agents: tuple[tuple[str, AgentState], ...] = ()
    max_cost: float = DEFAULT_MAX_COST

    def of(self, agent: str) -> AgentState:
        return dict(self.agents).get(agent, AgentState())

    def with_agent(self, agent: str, state: AgentState) -> StateModel:
        merged = dict(self.agents)
        merged[agent] = state
        return replace(self, agents=tuple(sorted(merged.items())))


@dataclass(frozen=True)
class Change:
    """Set ``component`` to ``value``; for capacity, at ``location`` (None: everywhere)."""

    component: str
    value: float
    location: str | None = None

    def __post_init__(self) -> None:
        if self.component not in COMPONENTS:
            raise ValueError(f"unknown state component {self.component!r}")
        if self.location is not None and self.component != "capacity":
            raise ValueError("only capacity is per location")

    def apply(self, state: AgentState) -> AgentState:
        return state.with_component(self.component, self.value, self.location)

    def describe(self) -> str:
        where = f" at {self.location}" if self.location else ""
        return f"{self.component}{where} = {self.value:g}"


def _level(value: Any, info: ValidationInfo) -> float:
    return number(value, 0, (info.context or {}).get("max_cost", MAX_VALUE))


Level = Annotated[float, PlainValidator(_level)]
"""A state component's value, in [0, max_cost] (max_cost: the validation's context)."""
Capacity = Annotated[
    Annotated[Level, Tag("everywhere")] | Annotated[dict[str, Level], Tag("per location")],
    Discriminator(lambda v: "per location" if isinstance(v, dict) else "everywhere")]
"""One number for everywhere, or a number per location, ``default`` for the others."""


class StateValues(Shape):
    """Some of an agent's state components, as an input gives them."""

    knowledge: Level | None = None
    motivation: Level | None = None
    capacity: Capacity | None = None

    def levels(self) -> Iterator[tuple[Loc, str | None, float]]:
        """Each value given: where it is, its location (None: everywhere) and the value;
        capacity's default before the per-location values, as it resets them."""
        for component in ("knowledge", "motivation"):
            value = getattr(self, component)
            if value is not None:
                yield (component,), None, value
        if isinstance(self.capacity, dict):
            if "default" in self.capacity:
                yield ("capacity", "default"), None, self.capacity["default"]
            for loc, value in self.capacity.items():
                if loc != "default":
                    yield ("capacity", loc), loc, value
        elif self.capacity is not None:
            yield ("capacity",), None, self.capacity

    def changes(self) -> tuple[Change, ...]:
        """The values as changes of an agent's state, in the order they apply."""
        return tuple(Change(str(at[0]), value, location)
                     for at, location, value in self.levels())

    def unknown_location(self, locations: Sequence[str]) -> tuple[Loc, str] | None:
        """Where a capacity names a location not in ``locations``, and the message."""
        for at, location, _ in self.levels():
            if location is not None and location not in locations:
                return at, f"unknown location {cut(location)}; known: {listing(locations)}"
        return None

    @classmethod
    def of(cls, changes: Iterable[Change]) -> StateValues:
        """The values that make ``changes`` (already checked: they are not validated)."""
        values: dict[str, Any] = {}
        capacity: dict[str, float] = {}
        for change in changes:
            if change.component == "capacity":
                capacity[change.location or "default"] = change.value
            else:
                values[change.component] = change.value
        everywhere = list(capacity) == ["default"]
        values["capacity"] = capacity["default"] if everywhere else capacity or None
        return cls.model_construct(None, **values)


_AGENT_VALUES = TypeAdapter(dict[str, StateValues])


class StateFile(Shape):
    """An agent-state file, or a scenario's ``state``; ``agents`` is checked against
    ``max_cost`` by ``read_state``."""

    max_cost: Annotated[float, between(MIN_MAGNITUDE, MAX_VALUE)] = DEFAULT_MAX_COST
    agents: dict[str, Any] = Field(default_factory=dict)


def read_state(doc: Document, at: Loc, agents: Sequence[str],
               locations: Sequence[str]) -> StateModel:
    """The agent state at ``at`` in ``doc``, for a scenario's ``agents`` and
    ``locations``."""
    shape = doc.validate(StateFile, at)
    values = doc.validate(_AGENT_VALUES, (*at, "agents"), {"max_cost": shape.max_cost})
    states = []
    for name, entry in values.items():
        if name not in agents:
            raise doc.fail((*at, "agents", name),
                           f"unknown agent {cut(name)}; known: {listing(sorted(agents))}")
        unknown = entry.unknown_location(locations)
        if unknown:
            raise doc.fail((*at, "agents", name, *unknown[0]), unknown[1])
        state = AgentState()
        for change in entry.changes():
            state = change.apply(state)
        states.append((name, state))
    return StateModel(agents=tuple(sorted(states)), max_cost=shape.max_cost)
