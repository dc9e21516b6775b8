"""Scenario and agent-state files: YAML in, validated frozen models out.

A scenario names its domain (a directory, relative to the scenario file), the
agents, locations, objects and their locations, other initial facts and the
goal. The agent state gives, per agent, knowledge and motivation and a
capacity per location, each in [0, max_cost]; 0 means fine and max_cost
certain failure.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from hrcplan.errors import InputError

if TYPE_CHECKING:
    from hrcplan.roles import Roles

Atom = tuple[str, ...]
"""A ground fact, e.g. ``("at", "blue", "wp4")``."""

NAME = re.compile(r"^[a-z][a-z0-9_-]*$")
COMPONENTS = ("knowledge", "motivation", "capacity")
DEFAULT_MAX_COST = 10.0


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
        names = [a.name for a in self.agents] + list(self.locations)
        names += [o.name for o in self.objects]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise InputError(
                f"{self.path}: names used twice: {', '.join(duplicates)}; "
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


class Fields:
    """Reads fields out of parsed YAML, naming file and field in every error."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, message: str) -> InputError:
        return InputError(f"{self.path}: {where}: {message}")

    def mapping(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping, got {_kind(value)}")
        return value

    def items(self, value: Any, where: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list, got {_kind(value)}")
        return value

    def name(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not NAME.match(value):
            raise self.fail(
                where,
                f"{value!r} is not a valid PDDL name: use lowercase letters, digits, "
                "'-' and '_', starting with a letter",
            )
        return value

    def number(self, value: Any, where: str, low: float, high: float) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {_kind(value)}")
        if not math.isfinite(value):
            raise self.fail(where, f"expected a finite number, got {value}")
        if not low <= value <= high:
            raise self.fail(where, f"{value} is outside [{low:g}, {high:g}]")
        return float(value)

    def whole(self, value: Any, where: str, low: int, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, f"expected a whole number, got {_kind(value)}")
        if not low <= value <= high:
            raise self.fail(where, f"{value} is outside [{low}, {high}]")
        return value

    def only(self, data: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise self.fail(
                where or "top level",
                f"unknown field {unknown[0]!r}; expected one of: {', '.join(allowed)}",
            )

    def required(self, data: Mapping[str, Any], key: str, where: str) -> Any:
        if key not in data:
            raise self.fail(where or "top level", f"missing field {key!r}")
        return data[key]

    def fact(self, value: Any, where: str) -> Atom:
        if isinstance(value, list):
            parts = value
        elif isinstance(value, str):
            parts = value.strip().removeprefix("(").removesuffix(")").split()
        else:
            raise self.fail(where, f"expected a fact like 'at blue wp5', got {_kind(value)}")
        if not parts:
            raise self.fail(where, "empty fact; write it like 'at blue wp5'")
        return tuple(self.name(p, where) for p in parts)


def _kind(value: Any) -> str:
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"


def read_yaml(path: Path) -> Any:
    """Parse one YAML file, turning every failure into an InputError."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file; check the path") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read: {e}") from None
    return parse_yaml_text(text, path)


def parse_yaml_text(text: str, path: Path) -> Any:
    """Parse YAML read from ``path``, turning every failure into an InputError."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(e, "problem", None) or str(e)
        raise InputError(f"{path}: {where}: not valid YAML: {problem}") from None


def parse_state(data: Any, fields: Fields, where: str, agents: Iterable[str],
                locations: Iterable[str]) -> StateModel:
    """Read an agent-state mapping: ``max_cost`` and ``agents: {name: {...}}``."""
    prefix = f"{where}." if where else ""
    data = fields.mapping(data, where or "top level")
    fields.only(data, ("max_cost", "agents"), where)
    max_cost = DEFAULT_MAX_COST
    if "max_cost" in data:
        max_cost = fields.number(data["max_cost"], f"{prefix}max_cost", 1e-9, float("inf"))
    known_agents, known_locations = set(agents), set(locations)
    states = []
    for name, entry in fields.mapping(data.get("agents", {}), f"{prefix}agents").items():
        at = f"{prefix}agents.{name}"
        if name not in known_agents:
            raise fields.fail(at, f"unknown agent {name!r}; "
                              f"known: {', '.join(sorted(known_agents))}")
        entry = fields.mapping(entry, at)
        fields.only(entry, COMPONENTS, at)
        values = {c: fields.number(entry[c], f"{at}.{c}", 0, max_cost)
                  for c in ("knowledge", "motivation") if c in entry}
        capacity = entry.get("capacity", 0)
        overrides: dict[str, float] = {}
        if isinstance(capacity, dict):
            per_location = dict(capacity)
            default = fields.number(per_location.pop("default", 0), f"{at}.capacity.default",
                                    0, max_cost)
            for loc, value in per_location.items():
                if loc not in known_locations:
                    raise fields.fail(f"{at}.capacity.{loc}", f"unknown location {loc!r}; "
                                      f"known: {', '.join(sorted(known_locations))}")
                overrides[loc] = fields.number(value, f"{at}.capacity.{loc}", 0, max_cost)
        else:
            default = fields.number(capacity, f"{at}.capacity", 0, max_cost)
        states.append((name, AgentState(capacity_default=default,
                                        capacity=tuple(sorted(overrides.items())), **values)))
    return StateModel(agents=tuple(sorted(states)), max_cost=max_cost)


SCENARIO_FIELDS = ("name", "domain", "base_cost", "time_weight", "locations", "agents",
                   "objects", "init", "goal", "state")


def load_scenario(path: Path, state_path: Path | None = None) -> Scenario:
    """Load and check a scenario; ``state_path`` replaces its ``state`` section."""
    f = Fields(path)
    data = f.mapping(read_yaml(path), "top level")
    f.only(data, SCENARIO_FIELDS, "")
    name = f.name(data.get("name", _default_name(path)), "name")
    domain = f.required(data, "domain", "")
    if not isinstance(domain, str):
        raise f.fail("domain", "expected the path of a domain directory, e.g. ../domains/paper")
    if not (path.parent / domain).is_dir():
        raise f.fail("domain", f"{path.parent / domain} is not a directory; give the domain "
                     "directory's path relative to this file, e.g. ../domains/paper")
    locations = tuple(f.name(v, f"locations[{i}]")
                      for i, v in enumerate(f.items(f.required(data, "locations", ""),
                                                    "locations")))
    known = set(locations)

    def location(value: Any, where: str) -> str:
        loc = f.name(value, where)
        if loc not in known:
            raise f.fail(where, f"unknown location {loc!r}; known: {', '.join(locations)}")
        return loc

    agents = []
    for i, entry in enumerate(f.items(f.required(data, "agents", ""), "agents")):
        at = f"agents[{i}]"
        entry = f.mapping(entry, at)
        f.only(entry, ("name", "type", "at"), at)
        kind = f.required(entry, "type", at)
        if not isinstance(kind, str) or kind not in {k.value for k in AgentKind}:
            raise f.fail(f"{at}.type", f"{kind!r} is not an agent type; use robot or human")
        agents.append(Agent(f.name(f.required(entry, "name", at), f"{at}.name"),
                            AgentKind(kind), location(f.required(entry, "at", at), f"{at}.at")))
    if not agents:
        raise f.fail("agents", "a scenario needs at least one agent")
    objects = []
    for i, entry in enumerate(f.items(data.get("objects", []), "objects")):
        at = f"objects[{i}]"
        entry = f.mapping(entry, at)
        f.only(entry, ("name", "type", "at"), at)
        where = location(entry["at"], f"{at}.at") if "at" in entry else None
        objects.append(Thing(f.name(f.required(entry, "name", at), f"{at}.name"),
                             f.name(f.required(entry, "type", at), f"{at}.type"), where))
    init = tuple(f.fact(v, f"init[{i}]") for i, v in enumerate(f.items(data.get("init", []),
                                                                         "init")))
    goal = tuple(f.fact(v, f"goal[{i}]")
                 for i, v in enumerate(f.items(f.required(data, "goal", ""), "goal")))
    agent_names = [a.name for a in agents]
    if state_path is not None:
        state = parse_state(read_yaml(state_path), Fields(state_path), "", agent_names,
                            locations)
    else:
        state = parse_state(data.get("state", {}), f, "state", agent_names, locations)
    scenario = Scenario(
        name=name, path=path, domain_dir=(path.parent / domain),
        agents=tuple(agents), locations=locations, objects=tuple(objects),
        init=init, goal=goal, state=state,
        base_cost=f.number(data.get("base_cost", 1), "base_cost", 0, float("inf")),
        time_weight=f.number(data.get("time_weight", 0.1), "time_weight", 0, float("inf")),
    )
    _check_references(scenario, f)
    return scenario


def _default_name(path: Path) -> str:
    stem = re.sub(r"[^a-z0-9_-]", "-", path.stem.lower())
    return stem if NAME.match(stem) else f"p-{stem}"


def _check_references(scenario: Scenario, f: Fields) -> None:
    """Every argument of a fact must be a declared agent, location or object."""
    known = {a.name for a in scenario.agents} | set(scenario.locations)
    known |= {o.name for o in scenario.objects}
    for section, facts in (("init", scenario.init), ("goal", scenario.goal)):
        for i, fact in enumerate(facts):
            for arg in fact[1:]:
                if arg not in known:
                    raise f.fail(f"{section}[{i}]", f"{arg!r} in ({' '.join(fact)}) is not an "
                                 "agent, location or object of this scenario")
