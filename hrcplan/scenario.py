"""Scenario files: YAML in, checked against ``ScenarioFile``, a frozen ``Scenario`` out.

A scenario names its domain (a directory, relative to the scenario file), the
agents, locations, objects and their locations, other initial facts, the goal
and the agents' state (see hrcplan.state; an agent-state file may replace it).
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import Field, PlainValidator

from hrcplan.errors import InputError
from hrcplan.examples import Kind, locate, names, shipped
from hrcplan.inputs import MAX_ALIASES as MAX_ALIASES
from hrcplan.inputs import MAX_INPUT_BYTES as MAX_INPUT_BYTES
from hrcplan.inputs import (
    MAX_NAME,
    MAX_VALUE,
    NAME,
    RESERVED,
    Document,
    Fact,
    Name,
    Shape,
    Word,
    between,
    is_text,
    non_empty,
    problem,
    read_document,
    valid,
)
from hrcplan.inputs import Atom as Atom
from hrcplan.inputs import cut as cut
from hrcplan.inputs import listing as listing
from hrcplan.state import COMPONENTS as COMPONENTS
from hrcplan.state import AgentState as AgentState
from hrcplan.state import StateModel as StateModel
from hrcplan.state import read_state

if TYPE_CHECKING:
    from hrcplan.roles import Roles


class AgentKind(str, Enum):
    ROBOT = "robot"
    HUMAN = "human"


@dataclass(frozen=True)
class Agent:
    name: str
    kind: AgentKind
    location: str


@dataclass(frozen=True)
class Thing:
    """An object of the task (a box, a part, a tool) and where it starts."""

    name: str
    type: str
    location: str | None


@dataclass(frozen=True)
class Scenario:
    """A collaborative task: who and what is where, and what must become true."""

    name: str
    path: Path
    domain_dir: Path
    agents: tuple[Agent, ...]
    locations: tuple[str, ...]
    objects: tuple[Thing, ...]
    init: tuple[Atom, ...]
    goal: tuple[Atom, ...]
    state: StateModel = field(default_factory=StateModel)
    base_cost: float = 1.0
    time_weight: float = 0.1

    def __post_init__(self) -> None:
        names = Counter([a.name for a in self.agents] + list(self.locations)
                        + [o.name for o in self.objects])
        duplicates = sorted(n for n, count in names.items() if count > 1)
        if duplicates:
            raise InputError(
                f"{self.path}: names used twice: {listing(duplicates)}; "
                "every agent, location and object needs its own name"
            )

    def initial_facts(self, roles: Roles) -> frozenset[Atom]:
        """The world at time 0: where agents and objects are (in the domain's ``roles``),
        plus ``init``."""
        facts = {(roles.agent_at, a.name, a.location) for a in self.agents}
        facts |= {(roles.object_at, o.name, o.location) for o in self.objects if o.location}
        return frozenset(facts | set(self.init))

    def with_state(self, state: StateModel) -> Scenario:
        return replace(self, state=state)


def _agent_kind(value: Any) -> AgentKind:
    if not isinstance(value, str) or value not in {k.value for k in AgentKind}:
        raise problem(f"{cut(value)} is not an agent type; use robot or human")
    return AgentKind(value)


class AgentEntry(Shape):
    """An agent as a scenario file gives it: ``{name: robot, type: robot, at: wp1}``."""

    name: Name
    type: Annotated[AgentKind, PlainValidator(_agent_kind)]
    at: Name


class ObjectEntry(Shape):
    """An object as a scenario file gives it; without ``at`` it starts nowhere (held,
    say, as ``init`` tells)."""

    name: Name
    type: Word
    at: Name | None = None


class ScenarioFile(Shape):
    """A scenario file's shape. What its names refer to is checked after: locations and
    fact arguments here (``load_scenario``), predicates and types against the domain."""

    name: Name | None = None
    domain: Annotated[str, valid(is_text, "expected the path of a domain directory, e.g. "
                                          "../domains/paper")]
    base_cost: Annotated[float, between(0, MAX_VALUE)] = 1.0
    time_weight: Annotated[float, between(0, MAX_VALUE)] = 0.1
    locations: tuple[Name, ...]
    agents: Annotated[tuple[AgentEntry, ...], non_empty("a scenario needs at least one agent")]
    objects: tuple[ObjectEntry, ...] = ()
    init: tuple[Fact, ...] = ()
    goal: tuple[Fact, ...]
    state: dict[str, Any] = Field(default_factory=dict)
    """Read by ``read_state`` (against the agents and locations), unless an agent-state
    file replaces it."""


def load_scenario(path: str | Path, state_path: Path | None = None) -> Scenario:
    """Load and check a scenario (a path, or a shipped scenario's name); ``state_path``
    replaces its ``state`` section."""
    path = locate(path, Kind.SCENARIO)
    doc = read_document(path)
    shape = doc.validate(ScenarioFile)
    domain_dir = _domain_dir(doc, shape.domain)
    _check_locations(doc, shape)
    agents = tuple(Agent(a.name, a.type, a.at) for a in shape.agents)
    names = [a.name for a in agents]
    if state_path is not None:
        state = read_state(read_document(state_path), (), names, shape.locations)
    else:
        state = read_state(doc, ("state",), names, shape.locations) \
            if "state" in doc.data else StateModel()
    scenario = Scenario(
        name=shape.name or _default_name(path), path=path, domain_dir=domain_dir,
        agents=agents, locations=shape.locations,
        objects=tuple(Thing(o.name, o.type, o.at) for o in shape.objects),
        init=shape.init, goal=shape.goal, state=state,
        base_cost=shape.base_cost, time_weight=shape.time_weight)
    _check_references(scenario, doc)
    return scenario


def _check_locations(doc: Document, shape: ScenarioFile) -> None:
    """Agents and objects are at locations of the scenario."""
    placed = [(("agents", i, "at"), a.at) for i, a in enumerate(shape.agents)]
    placed += [(("objects", i, "at"), o.at) for i, o in enumerate(shape.objects) if o.at]
    for at, location in placed:
        if location not in shape.locations:
            raise doc.fail(at, f"unknown location {location!r}; known: "
                           f"{listing(shape.locations)}")

def _domain_dir(doc: Document, domain: str) -> Path:
    """The domain directory a scenario's ``domain`` names: a path relative to the
    scenario's file, or a shipped domain's name."""
    found = doc.path.parent / domain
    if not found.is_dir():
        found = shipped(Path(domain), Kind.DOMAIN) or found
    if not found.is_dir():
        raise doc.fail(("domain",), f"{found} is not a directory; give the domain directory's "
                       "path relative to this file, e.g. ../domains/paper, or name a shipped "
                       f"domain: {names(Kind.DOMAIN)}")
    return found


def _default_name(path: Path) -> str:
    stem = re.sub(r"[^a-z0-9_-]", "-", path.stem.lower())
    stem = stem[:MAX_NAME - 2]
    return stem if NAME.fullmatch(stem) and stem not in RESERVED else f"p-{stem}"


def _check_references(scenario: Scenario, doc: Document) -> None:
    """Every argument of a fact must be a declared agent, location or object."""
    known = {a.name for a in scenario.agents} | set(scenario.locations)
    known |= {o.name for o in scenario.objects}
    for section, facts in (("init", scenario.init), ("goal", scenario.goal)):
        for i, fact in enumerate(facts):
            for arg in fact[1:]:
                if arg not in known:
                    raise doc.fail((section, i), f"{arg!r} in ({' '.join(fact)}) is not an "
                                   "agent, location or object of this scenario")
