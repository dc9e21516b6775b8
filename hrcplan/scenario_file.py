"""A scenario file's shape (pydantic), read only when a scenario is not in the user
cache (hrcplan.scenario keeps them there)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field, PlainValidator

from hrcplan.costs import COST_MODELS
from hrcplan.inputs import Fact, Name, Shape, Word, between, is_text, non_empty, problem, valid
from hrcplan.reading import MAX_VALUE, Document, cut, listing

AGENT_KINDS = ("robot", "human")


def _agent_kind(value: Any) -> str:
    if not isinstance(value, str) or value not in AGENT_KINDS:
        raise problem(f"{cut(value)} is not an agent type; use robot or human")
    return value


class AgentEntry(Shape):
    """An agent as a scenario file gives it: ``{name: robot, type: robot, at: wp1}``."""

    name: Name
    type: Annotated[str, PlainValidator(_agent_kind)]
    at: Name


class ObjectEntry(Shape):
    """An object as a scenario file gives it; without ``at`` it starts nowhere (held,
    say, as ``init`` tells)."""

    name: Name
    type: Word
    at: Name | None = None


class ScenarioFile(Shape):
    """A scenario file's shape. What its names refer to is checked after: locations by
    ``check_locations``, fact arguments by hrcplan.scenario, predicates and types
    against the domain."""

    name: Name | None = None
    domain: Annotated[str, valid(is_text, "expected the path of a domain directory, e.g. "
                                          "../domains/paper")]
    base_cost: Annotated[float, between(0, MAX_VALUE)] = 1.0
    time_weight: Annotated[float, between(0, MAX_VALUE)] = 0.1
    cost_model: Annotated[str, valid(lambda v: v in COST_MODELS,
                                     f"{{value}}: choose from {', '.join(COST_MODELS)}")] = \
        "linear"
    """How state values become costs (hrcplan.costs)."""
    locations: tuple[Name, ...]
    agents: Annotated[tuple[AgentEntry, ...], non_empty("a scenario needs at least one agent")]
    objects: tuple[ObjectEntry, ...] = ()
    init: tuple[Fact, ...] = ()
    goal: tuple[Fact, ...]
    state: dict[str, Any] = Field(default_factory=dict)
    """Read by ``read_state`` (against the agents and locations), unless an agent-state
    file replaces it."""


def check_locations(doc: Document, shape: ScenarioFile) -> None:
    """Agents and objects are at locations of the scenario."""
    placed = [(("agents", i, "at"), a.at) for i, a in enumerate(shape.agents)]
    placed += [(("objects", i, "at"), o.at) for i, o in enumerate(shape.objects) if o.at]
    for at, location in placed:
        if location not in shape.locations:
            raise doc.fail(at, f"unknown location {location!r}; known: "
                           f"{listing(shape.locations)}")
