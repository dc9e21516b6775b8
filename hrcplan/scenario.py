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
import reprlib
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from hrcplan.errors import InputError
from hrcplan.examples import Kind, locate, names, shipped

if TYPE_CHECKING:
    from hrcplan.roles import Roles

Atom = tuple[str, ...]
"""A ground fact, e.g. ``("at", "blue", "wp4")``."""

NAME = re.compile(r"[a-z][a-z0-9_-]*")
"""A PDDL name as hrcplan accepts it; always matched whole (``fullmatch``)."""
MAX_NAME = 64
"""Longest name: LPG overflows its buffers on long tokens."""
RESERVED = frozenset((
    "define", "domain", "problem", "and", "or", "not", "imply", "exists", "forall", "when",
    "either", "object", "number", "at", "over", "all", "start", "end", "increase",
    "decrease", "assign", "scale-up", "scale-down", "minimize", "maximize", "total-time",
    "total-cost", "duration", "preference", "is-violated", "always", "sometime", "within",
    "at-most-once", "sometime-after", "sometime-before", "always-within", "hold-during",
    "hold-after", "strips", "typing", "negative-preconditions", "disjunctive-preconditions",
    "equality", "existential-preconditions", "universal-preconditions",
    "quantified-preconditions", "conditional-effects", "fluents", "numeric-fluents",
    "object-fluents", "adl", "durative-actions", "duration-inequalities",
    "continuous-effects", "derived-predicates", "timed-initial-literals", "preferences",
    "constraints", "action-costs",
))
"""PDDL keywords and requirement words: planners and VAL read them as syntax, not names."""
COMPONENTS = ("knowledge", "motivation", "capacity")
DEFAULT_MAX_COST = 10.0
MAX_VALUE = 1e6
"""Largest number an input may hold: VAL reads whole numbers as 32-bit integers and
Fast Downward sums whole action costs in 32 bits, so values stay far below 2**31."""
MIN_MAGNITUDE = 1e-12
"""Smallest non-zero number: planners read a limited number of digits (LPG crashes on
long numbers), and finer values change no plan."""
MAX_INPUT_BYTES = 4 * 1024 * 1024
MAX_ALIASES = 100
"""YAML aliases per file: each may stand for a whole tree (an 'alias bomb')."""
ECHO_CHARS = 80
"""Values quoted in an error message are cut to about this many characters."""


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


class Fields:
    """Reads fields out of parsed YAML, naming file and field in every error."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, message: str) -> InputError:
        if len(where) > ECHO_CHARS:  # a field path may hold a key of any length
            where = where[:ECHO_CHARS - 3] + "..."
        return InputError(f"{self.path}: {where}: {message}")

    def mapping(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            # At the top level the value is the whole file: never echo it (a file
            # given in the wrong place may hold anything).
            got = f"{type(value).__name__}; is this the right file?" \
                if where == "top level" else _kind(value)
            raise self.fail(where, f"expected a mapping (fields as 'key: value'), got {got}")
        return value

    def items(self, value: Any, where: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list, got {_kind(value)}")
        return value

    def name(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not NAME.fullmatch(value) or len(value) > MAX_NAME:
            raise self.fail(
                where,
                f"{cut(value)} is not a valid PDDL name: use lowercase letters, digits, "
                f"'-' and '_', starting with a letter, at most {MAX_NAME} characters",
            )
        if value in RESERVED:
            raise self.fail(where, f"{value!r} is a PDDL keyword; choose another name")
        return value

    def word(self, value: Any, where: str) -> str:
        """A name of the domain's vocabulary (a predicate, type or action), checked
        against the domain later: keywords such as ``at`` may be among them."""
        if not isinstance(value, str) or not NAME.fullmatch(value) or len(value) > MAX_NAME:
            raise self.fail(where, f"{cut(value)} is not a valid PDDL name")
        return value

    def number(self, value: Any, where: str, low: float, high: float) -> float:
        """A number in [low, high]; high is at most MAX_VALUE, and a value other than 0
        is at least MIN_MAGNITUDE."""
        high = min(high, MAX_VALUE)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {_kind(value)}")
        # A huge int overflows float(): compare it as it is.
        if not isinstance(value, int) and not math.isfinite(value):
            raise self.fail(where, f"expected a finite number, got {value}")
        if not low <= value <= high:
            raise self.fail(where, f"{cut(value)} is outside [{low:g}, {high:g}]")
        if value != 0 and abs(value) < MIN_MAGNITUDE:
            raise self.fail(where, f"{value!r} is too small: give 0 or at least "
                            f"{MIN_MAGNITUDE:g}")
        return float(value)

    def whole(self, value: Any, where: str, low: int, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, f"expected a whole number, got {_kind(value)}")
        if not low <= value <= high:
            raise self.fail(where, f"{cut(value)} is outside [{low}, {high}]")
        return value

    def only(self, data: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise self.fail(
                where or "top level",
                f"unknown field {cut(unknown[0])}; expected one of: {', '.join(allowed)}",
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
        return (self.word(parts[0], where), *(self.name(p, where) for p in parts[1:]))


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = ECHO_CHARS - 20
_REPR.maxlist = _REPR.maxdict = _REPR.maxtuple = _REPR.maxset = 4
_REPR.maxlevel = 2


def cut(value: Any) -> str:
    """``repr(value)``, cut to about ECHO_CHARS characters, cheaply for huge values."""
    text = _REPR.repr(value)
    return text if len(text) <= ECHO_CHARS else text[:ECHO_CHARS - 3] + "..."


def listing(names: Iterable[str], most: int = 10) -> str:
    """Names for a message, at most ``most`` of them."""
    names = list(names)
    shown = ", ".join(names[:most])
    return shown + (f", ... ({len(names) - most} more)" if len(names) > most else "")


def _kind(value: Any) -> str:
    return "nothing" if value is None else f"{type(value).__name__} {cut(value)}"


class _Loader(yaml.SafeLoader):
    """Safe YAML with limits: a bounded number of aliases, text keys only, no key twice."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise yaml.composer.ComposerError(
                    None, None, f"more than {MAX_ALIASES} aliases (*name); write the values "
                    "out", self.peek_event().start_mark)  # type: ignore[no-untyped-call]
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        first: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, str):
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {cut(key)} is not text; quote it",
                    key_node.start_mark)
            if key in first:
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {cut(key)} is given twice (first on line "
                    f"{first[key] + 1}); keep one", key_node.start_mark)
            first[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except ValueError as e:  # a value PyYAML cannot convert: its line is named
            digits = isinstance(node.value, str) and node.value.isdigit()
            problem = (f"a number of {len(node.value)} digits, beyond any field's range"
                       if digits and len(node.value) > 100 else
                       f"{cut(node.value)} cannot be read ({e})")
            raise yaml.constructor.ConstructorError(None, None, problem,
                                                    node.start_mark) from None


# YAML 1.1, which PyYAML reads, has no float without a dot or with an unsigned exponent
# ("1e2", "1.0e2" are text there); YAML 1.2 and people write them, so they are numbers here.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def read_text(path: Path, what: str = "file") -> str:
    """A UTF-8 input file of at most MAX_INPUT_BYTES, or an InputError saying why not."""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_INPUT_BYTES + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file; check the path") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None
    if len(raw) > MAX_INPUT_BYTES:
        raise InputError(f"{path}: larger than {MAX_INPUT_BYTES // 2**20} MiB; is this the "
                         f"right {what}?")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: byte {e.start + 1} is not UTF-8 text; save the {what} "
                         "as UTF-8") from None


def read_yaml(path: Path) -> Any:
    """Parse one YAML file, turning every failure into an InputError."""
    return parse_yaml_text(read_text(path), path)


def parse_yaml_text(text: str, path: Path) -> Any:
    """Parse YAML read from ``path``, turning every failure into an InputError."""
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.reader.ReaderError as e:  # a character YAML does not allow, such as NUL
        line = text.count("\n", 0, e.position) + 1
        column = e.position - (text.rfind("\n", 0, e.position) + 1) + 1
        raise InputError(f"{path}: line {line}, column {column}: not valid YAML: the "
                         f"character #x{e.character:04x} cannot be in YAML; remove it"
                         ) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(e, "problem", None) or "cannot parse"
        raise InputError(f"{path}: {where}: not valid YAML: {problem}") from None
    except ValueError as e:  # one that construct_object does not see: none is known
        raise InputError(f"{path}: not usable YAML: {cut(str(e))}") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to read") from None


def parse_state(data: Any, fields: Fields, where: str, agents: Iterable[str],
                locations: Iterable[str]) -> StateModel:
    """Read an agent-state mapping: ``max_cost`` and ``agents: {name: {...}}``."""
    prefix = f"{where}." if where else ""
    data = fields.mapping(data, where or "top level")
    fields.only(data, ("max_cost", "agents"), where)
    max_cost = DEFAULT_MAX_COST
    if "max_cost" in data:
        max_cost = fields.number(data["max_cost"], f"{prefix}max_cost", MIN_MAGNITUDE,
                                 MAX_VALUE)
    known_agents, known_locations = set(agents), set(locations)
    states = []
    for name, entry in fields.mapping(data.get("agents", {}), f"{prefix}agents").items():
        at = f"{prefix}agents.{name}"
        if name not in known_agents:
            raise fields.fail(at, f"unknown agent {cut(name)}; "
                              f"known: {listing(sorted(known_agents))}")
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
                    raise fields.fail(f"{at}.capacity.{loc}", f"unknown location {cut(loc)}; "
                                      f"known: {listing(sorted(known_locations))}")
                overrides[loc] = fields.number(value, f"{at}.capacity.{loc}", 0, max_cost)
        else:
            default = fields.number(capacity, f"{at}.capacity", 0, max_cost)
        states.append((name, AgentState(capacity_default=default,
                                        capacity=tuple(sorted(overrides.items())), **values)))
    return StateModel(agents=tuple(sorted(states)), max_cost=max_cost)


SCENARIO_FIELDS = ("name", "domain", "base_cost", "time_weight", "locations", "agents",
                   "objects", "init", "goal", "state")


def load_scenario(path: Path, state_path: Path | None = None) -> Scenario:
    """Load and check a scenario (a path, or a shipped scenario's name); ``state_path``
    replaces its ``state`` section."""
    path = locate(path, Kind.SCENARIO)
    f = Fields(path)
    data = f.mapping(read_yaml(path), "top level")
    f.only(data, SCENARIO_FIELDS, "")
    name = f.name(data.get("name", _default_name(path)), "name")
    domain_dir = _domain_dir(path, f.required(data, "domain", ""), f)
    locations = tuple(f.name(v, f"locations[{i}]")
                      for i, v in enumerate(f.items(f.required(data, "locations", ""),
                                                    "locations")))
    known = set(locations)

    def location(value: Any, where: str) -> str:
        loc = f.name(value, where)
        if loc not in known:
            raise f.fail(where, f"unknown location {loc!r}; known: {listing(locations)}")
        return loc

    agents = []
    for i, entry in enumerate(f.items(f.required(data, "agents", ""), "agents")):
        at = f"agents[{i}]"
        entry = f.mapping(entry, at)
        f.only(entry, ("name", "type", "at"), at)
        kind = f.required(entry, "type", at)
        if not isinstance(kind, str) or kind not in {k.value for k in AgentKind}:
            raise f.fail(f"{at}.type", f"{cut(kind)} is not an agent type; use robot or human")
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
                             f.word(f.required(entry, "type", at), f"{at}.type"), where))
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
        name=name, path=path, domain_dir=domain_dir,
        agents=tuple(agents), locations=locations, objects=tuple(objects),
        init=init, goal=goal, state=state,
        base_cost=f.number(data.get("base_cost", 1), "base_cost", 0, MAX_VALUE),
        time_weight=f.number(data.get("time_weight", 0.1), "time_weight", 0, MAX_VALUE),
    )
    _check_references(scenario, f)
    return scenario


def _domain_dir(path: Path, domain: Any, f: Fields) -> Path:
    """The domain directory a scenario's ``domain`` names: a path relative to the
    scenario's file, or a shipped domain's name."""
    if not isinstance(domain, str):
        raise f.fail("domain", "expected the path of a domain directory, e.g. ../domains/paper")
    found = path.parent / domain
    if not found.is_dir():
        found = shipped(Path(domain), Kind.DOMAIN) or found
    if not found.is_dir():
        raise f.fail("domain", f"{found} is not a directory; give the domain directory's "
                     "path relative to this file, e.g. ../domains/paper, or name a shipped "
                     f"domain: {names(Kind.DOMAIN)}")
    return found


def _default_name(path: Path) -> str:
    stem = re.sub(r"[^a-z0-9_-]", "-", path.stem.lower())
    stem = stem[:MAX_NAME - 2]
    return stem if NAME.fullmatch(stem) and stem not in RESERVED else f"p-{stem}"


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
