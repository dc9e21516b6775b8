"""Agent state: its values and their changes.

Per agent, knowledge and motivation and a capacity per location, each in
[0, max_cost]; 0 means fine and max_cost certain failure. Wherever state is
given (a scenario's ``state``, an agent-state file, a timeline's event, the
live protocol's ``state`` message) its one shape is hrcplan.inputs'
``StateValues``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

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
